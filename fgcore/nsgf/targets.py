"""Per-point NSGF targets from a ``grasps/v1`` label set on a mesh (paper Sec. III-B).

Each labelled grasp is turned into its two finger contacts on the mesh: rays along the closing
line from just outside each finger (at +-(w/2 + margin) from the contact centre) towards the
centre; the first front-facing hit is the contact. A successful grasp gives two *contact
records*: (p = left contact, p' = right contact, a, t) and, rolled 180 degrees about the
approach, (p = right contact, p' = left contact, a, -t), so every point can be the left contact.

A surface point is *valid* when a successful record lies within ``radius``; it takes the nearest
record's approach, tangential and width, and p'_gt = p + w b (the record's grasp translated so
its left contact is p). Points with no successful record nearby are invalid. All arrays are in
the object's metric canonical frame.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from fgcore import gripper
from fgcore.config import check
from fgcore.errors import FuncGraspError
from fgcore.geometry.sampling import sample_surface
from fgcore.lazy import lazy
from fgcore.transforms import is_rigid

torch = lazy("torch")


@dataclass(frozen=True)
class TargetConfig:
    """How targets are built from a label set."""

    n_surface: int = 20000
    """Points sampled uniformly on the surface (the labelled contacts are added to them)."""
    radius: float = 0.005
    """A point is valid if a successful contact record lies within this distance (m)."""
    contact_margin: float = 0.003
    """Contact rays start this far outside each finger's closing position (m)."""

    def validate(self) -> None:
        check(self.n_surface >= 0, "n_surface", "must be >= 0")
        check(self.radius > 0, "radius", "must be > 0")
        check(self.contact_margin >= 0, "contact_margin", "must be >= 0")


@dataclass(frozen=True)
class ContactRecords:
    """Contact records of a label set: two per grasp whose fingers both touch the mesh.

    Arrays (K, ...) float64 unless noted; ``grasp`` (K,) int64 indexes the input grasps and
    ``success`` (K,) bool is that grasp's label.
    """

    p: np.ndarray
    p_prime: np.ndarray
    approach: np.ndarray
    tangential: np.ndarray
    normal: np.ndarray
    width: np.ndarray
    grasp: np.ndarray
    success: np.ndarray

    def subset(self, keep: np.ndarray) -> "ContactRecords":
        """Rows ``keep`` (bool mask or indices) of every array."""
        return ContactRecords(**{f.name: getattr(self, f.name)[keep] for f in dataclasses.fields(self)})

    def __len__(self) -> int:
        return len(self.p)


@dataclass(frozen=True)
class NSGFTargets:
    """Training / evaluation targets, one row per surface point (M rows).

    points (M, 3) surface points p; normals (M, 3) outward unit normals; valid (M,) bool;
    approach, tangential (M, 3) unit (zeros where invalid); antipodal (M, 3) p'_gt;
    width (M,) m; record (M,) int64 index of the record used (-1 if invalid);
    features (M, F) float32 geometric features (None until ``with_features``);
    scale: the object's bbox diagonal (m), x_norm = p / scale.
    """

    points: np.ndarray
    normals: np.ndarray
    valid: np.ndarray
    approach: np.ndarray
    tangential: np.ndarray
    antipodal: np.ndarray
    width: np.ndarray
    record: np.ndarray
    scale: float
    features: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.points)

    def with_features(self, feature_fn) -> "NSGFTargets":
        """Attach ``feature_fn(points (M, 3) Tensor) -> (M, F)`` evaluated at the points."""
        with torch.no_grad():
            f = feature_fn(torch.as_tensor(self.points, dtype=torch.float32))
        f = np.asarray(f.detach().cpu().numpy() if hasattr(f, "detach") else f, dtype=np.float32)
        if f.ndim != 2 or len(f) != len(self):
            raise FuncGraspError(f"feature_fn: expected ({len(self)}, F) features, got {f.shape}")
        if not np.isfinite(f).all():
            raise FuncGraspError("feature_fn: returned non-finite features")
        return dataclasses.replace(self, features=f)

    def subset(self, keep: np.ndarray) -> "NSGFTargets":
        """Rows ``keep`` of every per-point array."""
        out = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            out[f.name] = v[keep] if isinstance(v, np.ndarray) else v
        return NSGFTargets(**out)


def check_labels(T_obj_gripper: np.ndarray, width: np.ndarray, success: np.ndarray, where: str = "labels") -> None:
    """One-line ``FuncGraspError`` for empty, NaN, non-rigid or all-failed label sets."""
    T = np.asarray(T_obj_gripper, dtype=np.float64)
    if T.ndim != 3 or T.shape[1:] != (4, 4) or len(T) == 0:
        raise FuncGraspError(f"{where}: expected (N, 4, 4) grasp poses with N >= 1, got shape {T.shape}")
    w = np.asarray(width, dtype=np.float64)
    if not np.isfinite(T).all():
        raise FuncGraspError(f"{where}: {int((~np.isfinite(T)).any(axis=(1, 2)).sum())} grasp poses contain NaN/inf")
    if w.shape != (len(T),) or not np.isfinite(w).all():
        raise FuncGraspError(f"{where}: widths must be {len(T)} finite numbers")
    bad = ~is_rigid(T, atol=1e-3)
    if bad.any():
        raise FuncGraspError(f"{where}: {int(bad.sum())} grasp poses are not rigid transforms")
    s = np.asarray(success)
    if s.shape != (len(T),):
        raise FuncGraspError(f"{where}: success must have {len(T)} entries")
    if not s.astype(bool).any():
        raise FuncGraspError(f"{where}: no successful grasp in the label set; cannot fit an NSGF")


def check_mesh(mesh: trimesh.Trimesh, where: str = "mesh") -> None:
    """One-line ``FuncGraspError`` for a mesh without surface (no faces or zero area)."""
    if mesh is None or len(getattr(mesh, "faces", [])) == 0 or not np.isfinite(mesh.area) or mesh.area <= 0:
        raise FuncGraspError(f"{where}: mesh has no surface (no faces or zero area)")
    if not np.isfinite(mesh.vertices).all():
        raise FuncGraspError(f"{where}: mesh vertices contain NaN/inf")


def _first_front_hit(mesh: trimesh.Trimesh, origins: np.ndarray, dirs: np.ndarray, max_dist: np.ndarray):
    """First hit of each ray, kept if front-facing and within ``max_dist``: (points (K,3), normals, ok (K,))."""
    tri = mesh.ray.intersects_first(ray_origins=origins, ray_directions=dirs)
    ok = tri >= 0
    pts = np.full_like(origins, np.nan)
    nrm = np.zeros_like(origins)
    if ok.any():
        idx = np.nonzero(ok)[0]
        n = mesh.face_normals[tri[idx]]
        # hit point: intersect the ray with the hit triangle's plane
        v0 = mesh.triangles[tri[idx], 0]
        denom = np.einsum("ij,ij->i", n, dirs[idx])
        front = denom < -1e-9
        d = np.einsum("ij,ij->i", n, v0 - origins[idx]) / np.where(np.abs(denom) > 1e-12, denom, 1e-12)
        good = front & (d >= 0) & (d <= max_dist[idx])
        pts[idx] = origins[idx] + d[:, None] * dirs[idx]
        nrm[idx] = n
        ok[idx] = good
    return pts, nrm, ok


def contact_records(mesh: trimesh.Trimesh, T_obj_gripper: np.ndarray, width: np.ndarray, success: np.ndarray, margin: float = 0.003) -> ContactRecords:
    """Find both finger contacts of every grasp on ``mesh`` -> records (two per touching grasp).

    Parameters
    ----------
    mesh : the object in its metric canonical frame.
    T_obj_gripper : (N, 4, 4) grasp poses; width : (N,) openings (m); success : (N,) labels.
    margin : rays start ``margin`` outside each finger's position at opening ``width``.
    """
    T = np.asarray(T_obj_gripper, dtype=np.float64).reshape(-1, 4, 4)
    w = np.clip(np.asarray(width, dtype=np.float64).reshape(-1), 0.0, gripper.MAX_WIDTH)
    s = np.asarray(success).astype(bool).reshape(-1)
    b, t, a = T[:, :3, 0], T[:, :3, 1], T[:, :3, 2]
    centre = T[:, :3, 3] + gripper.CONTACT_DEPTH * a
    reach = 0.5 * w + margin
    left, nl, okl = _first_front_hit(mesh, centre - reach[:, None] * b, b, reach)
    right, nr, okr = _first_front_hit(mesh, centre + reach[:, None] * b, -b, reach)
    gap = np.linalg.norm(right - left, axis=1)
    ok = okl & okr & (np.nan_to_num(gap, nan=np.inf) <= gripper.MAX_WIDTH + 1e-9) & (np.nan_to_num(gap) > 1e-4)
    i = np.nonzero(ok)[0]
    return ContactRecords(
        p=np.concatenate([left[i], right[i]]),
        p_prime=np.concatenate([right[i], left[i]]),
        approach=np.concatenate([a[i], a[i]]),
        tangential=np.concatenate([t[i], -t[i]]),
        normal=np.concatenate([nl[i], nr[i]]),
        width=np.concatenate([gap[i], gap[i]]),
        grasp=np.concatenate([i, i]).astype(np.int64),
        success=np.concatenate([s[i], s[i]]),
    )


def label_points(points: np.ndarray, normals: np.ndarray, records: ContactRecords, radius: float, scale: float) -> NSGFTargets:
    """Targets at (M, 3) surface points from the *successful* records within ``radius``."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    m = len(points)
    good = records.subset(records.success)
    valid = np.zeros(m, dtype=bool)
    rec = np.full(m, -1, dtype=np.int64)
    if len(good) and m:
        dist, j = cKDTree(good.p).query(points, k=1, distance_upper_bound=radius)
        valid = np.isfinite(dist)
        rec[valid] = np.nonzero(records.success)[0][j[valid]]
    a = np.zeros((m, 3))
    t = np.zeros((m, 3))
    w = np.zeros(m)
    anti = points.copy()
    v = np.nonzero(valid)[0]
    if len(v):
        r = rec[v]
        a[v], t[v], w[v] = records.approach[r], records.tangential[r], records.width[r]
        anti[v] = points[v] + w[v, None] * np.cross(t[v], a[v])
    return NSGFTargets(
        points=points.astype(np.float32),
        normals=np.asarray(normals, dtype=np.float32).reshape(-1, 3),
        valid=valid,
        approach=a.astype(np.float32),
        tangential=t.astype(np.float32),
        antipodal=anti.astype(np.float32),
        width=w.astype(np.float32),
        record=rec,
        scale=float(scale),
    )


def object_scale(mesh: trimesh.Trimesh) -> float:
    """The 7-DoF scale s: the bounding-box diagonal (m)."""
    lo, hi = mesh.bounds
    return float(np.linalg.norm(hi - lo))


def build_targets(
    mesh: trimesh.Trimesh,
    T_obj_gripper: np.ndarray,
    width: np.ndarray,
    success: np.ndarray,
    cfg: TargetConfig,
    rng: np.random.Generator,
    where: str = "labels",
) -> tuple[NSGFTargets, ContactRecords]:
    """Targets on ``cfg.n_surface`` uniform surface points plus every labelled contact.

    Returns the targets and the contact records they were built from. Raises a one-line
    ``FuncGraspError`` for a mesh without surface, NaN / non-rigid poses, or a label set with
    no successful grasp (or none whose fingers both touch the mesh).
    """
    check_mesh(mesh)
    check_labels(T_obj_gripper, width, success, where)
    records = contact_records(mesh, T_obj_gripper, width, success, cfg.contact_margin)
    if not records.success.any():
        raise FuncGraspError(f"{where}: no successful grasp has both finger contacts on the mesh (check the frames / units)")
    pts, nrm = sample_surface(mesh, cfg.n_surface, rng) if cfg.n_surface else (np.zeros((0, 3)), np.zeros((0, 3)))
    points = np.concatenate([pts, records.p])
    normals = np.concatenate([nrm, records.normal])
    return label_points(points, normals, records, cfg.radius, object_scale(mesh)), records
