"""Dense grasps from a fitted NSGF (paper Sec. III-C, "Inference").

5k points sampled uniformly on the surface -> one batched forward pass -> keep q > 0 ->
geometry-aware width -> poses from the gripper model -> drop poses whose gripper (box model
surface points at the pre-grasp opening) enters the object's occupancy or goes below the table
plane, or whose boxes contain object surface points (thin walls) -> drop grasps whose closing
axis leaves the friction cone at a contact (``contact_cone_deg``, the mesh's normals) -> rank by
the shape-aware confidence (mean over the two contacts) -> a ``grasps/v1`` table.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np
import pyarrow as pa
import torch
import trimesh

from fgcore import gripper
from fgcore.config import check
from fgcore.geometry.sampling import sample_surface
from fgcore.grasps import make_grasps_table
from fgcore.nsgf.model import NSGF, run_field
from fgcore.nsgf.surface import closest_fn, contact_angles
from fgcore.nsgf.targets import check_mesh, object_scale
from fgcore.nsgf.width import refine_width

PointFn = Callable[[torch.Tensor], torch.Tensor]


REAIM_SETS = ("off_cone", "object", "table")
"""The rejections ``InferConfig.reaim`` may name."""


@dataclass(frozen=True)
class InferConfig:
    """NSGF inference settings."""

    n_points: int = 5000
    """Surface points queried (paper: 5k)."""
    width_step: float = 0.001
    """Scan step of the width search (m)."""
    width_bisect: int = 8
    """Bisection steps of the width search."""
    width_from_completion: bool = True
    """Geometry-aware width (search along b on the occupancy); False keeps the coarse width
    clamped to the gripper (ablation A1)."""
    pregrasp_margin: float = 0.01
    """The collision check uses the opening width + margin (the approach pose, as the simulator's
    ``sim.pre_open_margin``), clamped to the maximum (m)."""
    collision_spacing: float = 0.008
    """Spacing of the gripper box surface points (m)."""
    collision_level: float = 0.4
    """A gripper point collides where occupancy exceeds this (below 0.5: a safety margin of
    about a third of a voxel for grid fields)."""
    table_clearance: float = 0.0
    """Gripper points must stay this far above the table plane (m)."""
    surface_points: int = 4096
    """Object surface points tested against the gripper's boxes (``gripper.points_in_hand``): the
    occupancy test of box points misses walls thinner than their spacing (bowls, mug rims); 0 = off."""
    penetration_tolerance: float = 0.002
    """Surface points may enter the boxes this deep (m); negative: the boxes are grown by that
    much, so the hand must clear the surface points by it. The simulator's start test lets the
    hand 1 mm into the object's convex parts, which reach beyond the mesh by up to 4.0 / 6.8 mm on
    a mug / bowl (p95 2.4 / 4.9 mm; ``benchmarks.decomposition_bulge``, docs/evaluation.md), so on a cavity a hand has to clear the true
    wall by ~2 mm to start free (``transfer.infer`` uses -0.002)."""
    observed_points: int = 4096
    """When the caller gives the observed depth points (``infer_grasps(observed=...)``: the view's
    partial cloud in the estimated frame), at most this many of them (a seeded sample) are tested
    against the boxes as surface points too: they lie on the true surface whatever the pose and
    completion errors, so a hand around one starts in collision when executed. On Table I's scored
    grasps (executed) 19 of 45 with an observed point in the open hand held against 1,203 of 1,324
    without, and all four failing bowl best grasps had one; 0 = off (the paper)."""
    collision_rolls_deg: tuple[float, ...] = ()
    """A grasp whose hand collides (object or table) is tried again rolled about its closing axis by
    these angles (deg, in order, each from the predicted pose; the contacts stay where they are)
    and kept at the first roll that is free; () = drop colliding grasps, as the paper does."""
    contact_cone_deg: float = 45.0
    """Drop grasps whose closing axis is more than this from the surface normal at either contact
    (deg; ``nsgf.surface.contact_angles`` on the mesh inferred on): outside the friction cone
    they slip. 45 = atan(1.0), the simulator's friction (``sim.friction``); 90 = off."""
    reaim: tuple[str, ...] = ()
    """Rejected grasps tried again with their closing axis along the inward normal of their queried
    point (``reaim_along_normal``: the left contact stays, the approach is turned perpendicular to
    the new axis, the width searched again on the occupancy), then checked for collisions (with the
    roll search) and the friction cone as any grasp, and kept if they pass. Which rejections:
    ``off_cone`` (collision-free but outside the cone), ``object`` (colliding with the object after
    the roll search), ``table`` (reaching below the table plane after the roll search). () =
    dropped, as the paper does (it has no cone test)."""

    def validate(self) -> None:
        check(self.n_points >= 1, "n_points", "must be >= 1")
        check(0 < self.width_step <= gripper.MAX_WIDTH / 2, "width_step", f"must be in (0, {gripper.MAX_WIDTH / 2}]")
        check(self.width_bisect >= 0, "width_bisect", "must be >= 0")
        check(self.pregrasp_margin >= 0, "pregrasp_margin", "must be >= 0")
        check(self.collision_spacing > 0, "collision_spacing", "must be > 0")
        check(0 < self.collision_level < 1, "collision_level", "must be in (0, 1)")
        check(self.surface_points >= 0, "surface_points", "must be >= 0")
        check(-0.02 <= self.penetration_tolerance <= 0.01, "penetration_tolerance", "must be in [-0.02, 0.01] m")
        check(self.observed_points >= 0, "observed_points", "must be >= 0")
        check(0 < self.contact_cone_deg <= 90, "contact_cone_deg", "must be in (0, 90]")
        check_rolls(self.collision_rolls_deg, "collision_rolls_deg")
        bad = [r for r in self.reaim if r not in REAIM_SETS]
        check(not bad and len(set(self.reaim)) == len(self.reaim), "reaim",
              f"expected distinct names from {list(REAIM_SETS)}, got {list(self.reaim)}")


def as_table_plane(table) -> np.ndarray | None:
    """A table given as a height z (the plane z = const, up = +z) or as a (4,) plane [n, d]
    (``fgcore.transforms.table_plane``) -> (4,) float64 [n, d] with unit n, or None."""
    if table is None:
        return None
    t = np.asarray(table, np.float64).reshape(-1)
    if t.size == 1:
        return np.array([0.0, 0.0, 1.0, float(t[0])])
    if t.size != 4 or not np.isfinite(t).all() or np.linalg.norm(t[:3]) < 1e-9:
        raise ValueError(f"table plane must be a height or [nx, ny, nz, d], got {table!r}")
    return t / np.linalg.norm(t[:3])


TABLE_BAND = 1e-5
"""Half-width (m, grown by 1e-5 per metre of the pose's distance from the origin) of the band
around the table threshold inside which ``gripper_collisions`` tests every gripper point in float32
instead of deciding from the box corners in float64 (their rounding differs by < 1e-6 m)."""


def box_corners_with_sides(spec: gripper.GripperSpec | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The 24 corners of ``gripper.box_model(0)`` (palm, left, right finger) and their finger side:
    (24, 3) gripper-frame points, (24,) side (0, -1, +1), moved as ``box_points_with_sides``' points
    (``corner + side * w / 2 * e_x`` at opening w)."""
    out = []
    for lo, hi in gripper.box_model(0.0, spec):
        out.append(np.array([[(lo, hi)[i][0], (lo, hi)[j][1], (lo, hi)[k][2]] for i in (0, 1) for j in (0, 1) for k in (0, 1)]))
    return np.concatenate(out), np.repeat([0.0, -1.0, 1.0], 8)


def table_margin(T_obj_gripper: np.ndarray, half: np.ndarray, plane: np.ndarray) -> np.ndarray:
    """(N,) float64 min over the box model's corners of n . p - d for (N, 4, 4) poses at (N,) half
    openings (m) against a plane [n, d]: the box points are a grid that includes the corners, and a
    linear function's minimum over a box is at a corner, so this is the minimum over every gripper
    point of ``box_points_with_sides`` (exactly, up to float rounding)."""
    c, side = box_corners_with_sides()
    T = np.asarray(T_obj_gripper, np.float64).reshape(-1, 4, 4)
    u = np.einsum("nij,i->nj", T[:, :3, :3], plane[:3])  # R^T n: the plane normal in each gripper frame
    v = u @ c.T + (side[None, :] * (np.asarray(half, np.float64).reshape(-1, 1) * u[:, :1]))
    return v.min(axis=1) + T[:, :3, 3] @ plane[:3] - plane[3]


def hand_points(R: torch.Tensor, t: torch.Tensor, half: torch.Tensor, P0: torch.Tensor, S: torch.Tensor) -> tuple[torch.Tensor, ...]:
    """Box-model points of k grasps: R (k, 3, 3), t (k, 3), half (k,) opening / 2, P0 (M, 3) points
    at opening 0 with sides S (M,) -> x, y, z (k, M) float32 coordinates in the poses' frame.

    Element by element (no matrix product), so a grasp's points, and so its verdicts, are the
    same bits whichever other grasps share its batch (a batched einsum rounds differently with
    the batch's size)."""
    lx = P0[None, :, 0] + S[None, :] * half[:, None]
    ly, lz = P0[None, :, 1], P0[None, :, 2]
    return tuple(R[:, i, 0, None] * lx + R[:, i, 1, None] * ly + R[:, i, 2, None] * lz + t[:, i, None] for i in range(3))


def gripper_collisions(
    T_obj_gripper: np.ndarray, width: np.ndarray, occupancy_fn: PointFn, table, cfg: InferConfig, chunk: int = 256,
    bounds: np.ndarray | None = None, surface: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Fast collision test of the gripper box model against occupancy and the table plane.

    Parameters
    ----------
    T_obj_gripper : (N, 4, 4) poses; width : (N,) closing widths (m); the check uses the
    pre-grasp opening min(width + margin, MAX_WIDTH).
    table : the table in the object frame (``as_table_plane``: a height z, a (4,) plane [n, d],
        or None for no table); a gripper point collides with it where n . p < d + clearance.
        Decided from the 24 box corners (``table_margin``) except within ``TABLE_BAND`` of the
        threshold, where every gripper point is tested.
    bounds : (2, 3) box outside which occupancy is known to be 0 (e.g. the mesh bounds): points
        outside it are not queried (same answer, much faster).
    surface : (P, 3) object surface points; a grasp whose boxes contain one deeper than
        ``cfg.penetration_tolerance`` also hits the object (``gripper.points_in_hand``).

    Returns
    -------
    hit_object, hit_table : (N,) bool (a grasp under the table is not also tested on the object).
    A grasp's box-point and table verdicts depend on that grasp alone, not on the others in the
    call or ``chunk`` (``hand_points``); the surface test is ``gripper.points_in_hand``'s, whose
    batched einsum may round a point exactly on a box face either way.
    """
    T64 = np.asarray(T_obj_gripper, np.float64).reshape(-1, 4, 4)
    T = torch.tensor(T64, dtype=torch.float32)
    w_open = np.minimum(np.asarray(width, np.float64).reshape(-1) + cfg.pregrasp_margin, gripper.MAX_WIDTH)
    p0, side = gripper.box_points_with_sides(cfg.collision_spacing)
    P0 = torch.as_tensor(p0, dtype=torch.float32)
    S = torch.as_tensor(side, dtype=torch.float32)
    half = torch.as_tensor(0.5 * w_open, dtype=torch.float32)
    hit_obj = np.zeros(len(T), bool)
    hit_tab = np.zeros(len(T), bool)
    unsure = np.zeros(len(T), bool)
    plane = as_table_plane(table)
    if plane is not None:
        level = plane[3] + cfg.table_clearance
        m = table_margin(T64, 0.5 * w_open, np.array([*plane[:3], level]))
        band = TABLE_BAND * (1.0 + np.abs(T64[:, :3, 3]).max(axis=1))
        hit_tab, unsure = m < -band, np.abs(m) <= band
        n_tab = torch.as_tensor(plane[:3], dtype=torch.float32)
    lo = hi = None
    if bounds is not None:
        lo, hi = (torch.as_tensor(np.asarray(bounds, np.float64)[i], dtype=torch.float32) for i in (0, 1))
    todo_all = np.nonzero(~hit_tab)[0]
    with torch.no_grad():
        for s in range(0, len(todo_all), chunk):
            rows = todo_all[s : s + chunk]
            r = torch.as_tensor(rows)
            x, y, z = hand_points(T[r, :3, :3], T[r, :3, 3], half[r], P0, S)
            if unsure[rows].any():
                tab = ((x * n_tab[0] + y * n_tab[1] + z * n_tab[2]) < level).any(dim=1).numpy() & unsure[rows]
                hit_tab[rows[tab]] = True
                keep = torch.as_tensor(~tab)
                rows, x, y, z = rows[~tab], x[keep], y[keep], z[keep]
            if not len(rows):
                continue
            near = torch.ones(x.shape, dtype=torch.bool)
            if lo is not None:
                near = (x >= lo[0]) & (x <= hi[0]) & (y >= lo[1]) & (y <= hi[1]) & (z >= lo[2]) & (z <= hi[2])
            gi, pj = torch.nonzero(near, as_tuple=True)
            if len(gi):
                q = torch.stack([x[gi, pj], y[gi, pj], z[gi, pj]], dim=1)
                hit = torch.zeros(len(rows), dtype=torch.bool)
                hit[gi[occupancy_fn(q) > cfg.collision_level]] = True
                hit_obj[rows] = hit.numpy()
    if surface is not None and len(surface):
        free = ~(hit_obj | hit_tab)
        if free.any():
            idx = np.nonzero(free)[0]
            hit_obj[idx] = gripper.points_in_hand(T64[idx], w_open[idx], surface, cfg.penetration_tolerance)
    return hit_obj, hit_tab


def check_rolls(rolls_deg, key: str) -> None:
    """Roll angles (deg) must be non-zero and within (-180, 180] (180: the approach reversed) and
    distinct; otherwise a ConfigError naming ``key``."""
    rolls = [float(r) for r in rolls_deg]
    check(all(-180 < r <= 180 and r != 0 for r in rolls) and len(set(rolls)) == len(rolls), key,
          f"angles must be distinct, non-zero and within (-180, 180] degrees, got {rolls}")


def roll_about_baseline(T_obj_gripper: np.ndarray, angle: float) -> np.ndarray:
    """(N, 4, 4) poses -> the same grasps rolled by ``angle`` (rad) about their closing axis (the
    gripper x axis) through the midpoint of the fingers, so both contact points stay put: the
    approach z becomes cos(angle) z - sin(angle) y (a right-handed rotation about x)."""
    T = np.array(T_obj_gripper, dtype=np.float64, copy=True).reshape(-1, 4, 4)
    c, s = np.cos(angle), np.sin(angle)
    y, z = T[:, :3, 1].copy(), T[:, :3, 2].copy()
    mid = T[:, :3, 3] + gripper.active().contact_depth * z  # the point between the contacts
    T[:, :3, 1], T[:, :3, 2] = c * y + s * z, c * z - s * y
    T[:, :3, 3] = mid - gripper.active().contact_depth * T[:, :3, 2]
    return T


def roll_free(T: np.ndarray, width: np.ndarray, hit: np.ndarray, rolls_deg, collide) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Retry the colliding grasps rolled about their closing axes.

    T : (N, 4, 4) poses, width : (N,), hit : (N,) bool collision verdicts of T; rolls_deg :
    angles tried in order, each from the original pose; collide(T_sub, w_sub) -> (M,) bool.
    Returns (poses with freed grasps rolled, (N,) bool still colliding, (N,) roll used in deg, 0 =
    none).
    """
    T = np.array(T, dtype=np.float64, copy=True)
    hit = np.array(hit, dtype=bool, copy=True)
    used = np.zeros(len(T))
    original = T.copy()
    for deg in rolls_deg:
        idx = np.nonzero(hit)[0]
        if not len(idx):
            break
        T_try = roll_about_baseline(original[idx], np.radians(deg))
        free = ~collide(T_try, width[idx])
        T[idx[free]], hit[idx[free]], used[idx[free]] = T_try[free], False, deg
    return T, hit, used


def reaim_along_normal(p: np.ndarray, approach: np.ndarray, normal: np.ndarray, width: np.ndarray, occupancy_fn: PointFn,
                       cfg: InferConfig, collide, cone_fn) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Re-aim rejected grasps along the surface normal of their left contact.

    p : (M, 3) left contacts (queried surface points, object frame m), approach : (M, 3) their
    predicted approaches, normal : (M, 3) outward unit face normals at p, width : (M,) their widths
    (m; the search takes the surface exit nearest to it). The new closing axis is
    b = -normal (into the object; an antipodal grasp of a locally flat or convex surface), the
    approach is ``approach`` orthogonalised against it (``gripper.grasp_pose``), the width is
    searched along b on the occupancy (``refine_width``; with ``cfg.width_from_completion`` off,
    ablation A1, ``width`` is kept). ``collide(T, w)`` -> (poses, (M,) bool
    colliding) (the inference's collision check with its roll search); ``cone_fn(T, w)`` -> (M,)
    largest contact angle (deg). Returns (M, 4, 4) poses, (M,) widths, (M,) bool kept (width found,
    collision-free, inside ``cfg.contact_cone_deg``). No random draws.
    """
    b = -np.asarray(normal, np.float64).reshape(-1, 3)
    b /= np.maximum(np.linalg.norm(b, axis=1, keepdims=True), 1e-12)
    a = np.asarray(approach, np.float64).reshape(-1, 3)
    # an approach (nearly) along the new axis has no perpendicular part left to keep
    a_perp = a - np.sum(a * b, axis=1, keepdims=True) * b
    usable = np.linalg.norm(a_perp, axis=1) > 0.2 * np.maximum(np.linalg.norm(a, axis=1), 1e-12)
    if cfg.width_from_completion:
        pt = torch.as_tensor(np.asarray(p, np.float32))
        w, found = refine_width(occupancy_fn, pt, torch.as_tensor(b.astype(np.float32)),
                                torch.as_tensor(np.asarray(width, np.float32)),
                                step=cfg.width_step, n_bisect=cfg.width_bisect)
        w, found = w.numpy().astype(np.float64), found.numpy()
    else:  # ablation A1: the network's own (coarse) width, as for every other grasp
        w, found = np.asarray(width, np.float64).copy(), np.ones(len(b), dtype=bool)
    keep = usable & found
    T = gripper.grasp_pose(p, a, b, w)
    idx = np.nonzero(keep)[0]
    if len(idx):
        T_idx, hit = collide(T[idx], w[idx])
        T[idx] = T_idx
        keep[idx[hit]] = False
    idx = np.nonzero(keep)[0]
    if len(idx):
        keep[idx[cone_fn(T[idx], w[idx]) > cfg.contact_cone_deg]] = False
    return T, w, keep


def observed_sample(observed: np.ndarray | None, n: int, rng: np.random.Generator) -> np.ndarray:
    """At most ``n`` of the (P, 3) ``observed`` points (a seeded sample without replacement, in
    their order; all of them when P <= n) -> (min(P, n), 3) float32; (0, 3) when None or n = 0.
    Draws from ``rng`` only when it subsamples."""
    if observed is None or n == 0:
        return np.zeros((0, 3), np.float32)
    pts = np.asarray(observed, np.float64).reshape(-1, 3)
    pts = pts[np.isfinite(pts).all(axis=1)]
    if len(pts) > n:
        pts = pts[np.sort(rng.choice(len(pts), n, replace=False))]
    return pts.astype(np.float32)


def _padded_bounds(mesh: trimesh.Trimesh, pad: float = 0.01) -> np.ndarray:
    """(2, 3) mesh bounds grown by ``pad`` (m): a completed occupancy beyond them is ~0."""
    return np.asarray(mesh.bounds, np.float64) + np.array([[-pad], [pad]])


def _collision_check(T, width, occupancy_fn, table, cfg: InferConfig, bounds, surface):
    """``gripper_collisions`` of (N, 4, 4) poses, then the roll search of ``cfg.collision_rolls_deg``
    -> (poses with freed grasps rolled, (N,) hit object, (N,) hit table, number rolled)."""
    hit_obj, hit_tab = gripper_collisions(T, width, occupancy_fn, table, cfg, bounds=bounds, surface=surface)
    if not cfg.collision_rolls_deg or not (hit_obj | hit_tab).any():
        return T, hit_obj, hit_tab, 0

    def collide(T_sub, w_sub):
        o, t = gripper_collisions(T_sub, w_sub, occupancy_fn, table, cfg, bounds=bounds, surface=surface)
        return o | t

    T, still, used = roll_free(T, width, hit_obj | hit_tab, cfg.collision_rolls_deg, collide)
    return T, hit_obj & still, hit_tab & still, int((used != 0).sum())


def _reaim_rejected(T, wf, ok, off_cone, hit_obj, hit_tab, p, approach, normal, occupancy_fn, table, cfg: InferConfig,
                    mesh, surface, closest) -> np.ndarray:
    """``reaim_along_normal`` for the grasps rejected for a reason in ``cfg.reaim``, in place: the
    (N, 4, 4) poses ``T`` and (N,) widths ``wf`` of those that pass are replaced, ``ok`` set and their
    rejection flags (``off_cone``, ``hit_obj``, ``hit_tab``) cleared. ``p``, ``approach``, ``normal``
    (N, 3): each grasp's queried point, predicted approach and face normal. ``closest``: the mesh's
    ``closest_fn`` or None (built when the cone test is on). Returns (N,) bool, the re-aimed grasps."""
    reaimed = np.zeros(len(T), dtype=bool)
    retry = np.zeros(len(T), dtype=bool)
    if "off_cone" in cfg.reaim:
        retry |= off_cone
    if "object" in cfg.reaim:
        retry |= hit_obj
    if "table" in cfg.reaim:
        retry |= hit_tab
    if not retry.any():
        return reaimed
    idx = np.nonzero(retry)[0]
    bounds = _padded_bounds(mesh)
    if closest is None and cfg.contact_cone_deg < 90:
        closest = closest_fn(mesh)

    def collide(T_sub, w_sub):
        T_sub, o, t, _ = _collision_check(T_sub, w_sub, occupancy_fn, table, cfg, bounds, surface)
        return T_sub, o | t

    def cone(T_sub, w_sub):
        return contact_angles(closest, gripper.contacts(T_sub, w_sub)) if closest is not None else np.zeros(len(T_sub))

    T_new, w_new, fixed = reaim_along_normal(p[idx], approach[idx], normal[idx], wf[idx], occupancy_fn, cfg, collide, cone)
    T[idx[fixed]], wf[idx[fixed]] = T_new[fixed], w_new[fixed]
    ok[idx[fixed]] = reaimed[idx[fixed]] = True
    off_cone[idx[fixed]] = hit_obj[idx[fixed]] = hit_tab[idx[fixed]] = False
    return reaimed


def _ranked_table(T: np.ndarray, width: np.ndarray, logit: np.ndarray, confidence_fn: PointFn, object_id, origin: str,
                  tier: np.ndarray | None = None) -> pa.Table:
    """(N, 4, 4) grasps, (N,) widths and validity logits -> their ``grasps/v1`` table in order of
    the shape-aware confidence (mean of ``confidence_fn`` at both contacts; stable, rank 0 = best);
    with ``tier`` (N,) int, lower tiers first, each in that order (the re-aimed grasps are tier 1)."""
    c = gripper.contacts(T, width)
    conf = 0.5 * (confidence_fn(torch.as_tensor(c[:, 0], dtype=torch.float32)) + confidence_fn(torch.as_tensor(c[:, 1], dtype=torch.float32)))
    conf = conf.detach().numpy().astype(np.float64)
    tier = np.zeros(len(conf), np.int64) if tier is None else np.asarray(tier, np.int64)
    order = np.lexsort((np.arange(len(conf)), -conf, tier))  # stable: ties keep sampling order
    rank = np.empty(len(conf), np.int64)
    rank[order] = np.arange(len(conf))
    return make_grasps_table(T[order], width[order], object_id=object_id, origin=origin, validity=logit[order],
                             confidence=conf[order], rank=rank[order])


def infer_grasps(
    model: NSGF,
    mesh: trimesh.Trimesh,
    feature_fn: PointFn,
    occupancy_fn: PointFn,
    confidence_fn: PointFn,
    cfg: InferConfig,
    rng: np.random.Generator,
    *,
    scale: float | None = None,
    table=None,
    object_id: str | None = None,
    origin: str = "nsgf",
    observed: np.ndarray | None = None,
) -> tuple[pa.Table, dict]:
    """Dense, ranked, collision-free grasps of the NSGF on ``mesh`` (canonical frame, metres).

    ``scale``: bbox diagonal used to normalise points (default: the mesh's);
    ``table``: the table plane in the mesh frame (a height or [n, d], see ``as_table_plane``;
    default: z = the mesh's lowest point); ``observed``: (P, 3) observed surface points in the
    mesh frame (``observed_sample``), tested against the hand as the mesh's surface points are.
    Returns the ``grasps/v1`` table
    (rank 0 = best; ``validity`` = q logit, ``confidence`` = shape-aware confidence) and counts /
    timings (ms) of each step (``ms_collision`` includes the friction-cone test and the re-aiming).
    """
    t0 = time.perf_counter()
    scale = object_scale(mesh) if scale is None else float(scale)
    table = float(mesh.bounds[0, 2]) if table is None else table
    check_mesh(mesh)
    pts, nrm = sample_surface(mesh, cfg.n_points, rng, np.float32)
    p, n = torch.as_tensor(pts), torch.as_tensor(nrm)
    with torch.no_grad():
        out = run_field(model, p, feature_fn(p), scale, normals=n)
    t1 = time.perf_counter()
    keep = out.logit > 0
    if cfg.width_from_completion:
        w, found = refine_width(occupancy_fn, p[keep], out.baseline[keep], out.width[keep], step=cfg.width_step, n_bisect=cfg.width_bisect)
    else:
        w = out.width[keep].clamp(0.0, gripper.MAX_WIDTH)
        found = torch.ones(len(w), dtype=torch.bool)
    t2 = time.perf_counter()
    kp, ka, kb = p[keep].numpy(), out.approach[keep].numpy(), out.baseline[keep].numpy()
    f = found.numpy()
    T = gripper.grasp_pose(kp[f], ka[f], kb[f], w.numpy()[f])
    surface = sample_surface(mesh, cfg.surface_points, rng, np.float32)[0] if cfg.surface_points else None
    seen = observed_sample(observed, cfg.observed_points, rng)
    if len(seen):
        surface = seen if surface is None else np.concatenate([surface, seen.astype(surface.dtype)])
    wf = w.numpy()[f].astype(np.float64)
    T, hit_obj, hit_tab, n_rolled = _collision_check(T, wf, occupancy_fn, table, cfg, _padded_bounds(mesh), surface)
    ok = ~(hit_obj | hit_tab)
    off_cone = np.zeros(len(T), dtype=bool)
    closest = closest_fn(mesh) if cfg.contact_cone_deg < 90 and ok.any() else None
    if closest is not None:
        off_cone[ok] = contact_angles(closest, gripper.contacts(T[ok], wf[ok])) > cfg.contact_cone_deg
    ok &= ~off_cone
    reaimed = _reaim_rejected(T, wf, ok, off_cone, hit_obj, hit_tab, kp[f], ka[f], n.numpy()[keep.numpy()][f], occupancy_fn,
                              table, cfg, mesh, surface, closest)
    t3 = time.perf_counter()
    T, width = T[ok], wf[ok]
    logit = out.logit[keep].numpy()[f][ok].astype(np.float64)
    table = _ranked_table(T, width, logit, confidence_fn, object_id, origin, tier=reaimed[ok].astype(np.int64))
    t4 = time.perf_counter()
    stats = {
        "n_points": int(cfg.n_points),
        "n_valid": int(keep.sum()),
        "n_width_not_found": int((~found).sum()),
        "n_collision_table": int(hit_tab.sum()),
        "n_collision_object": int(hit_obj.sum()),
        "n_rolled": n_rolled,
        "n_off_cone": int(off_cone.sum()),
        "n_reaimed": int(reaimed.sum()),
        "n_grasps": int(len(T)),
        "ms_forward": 1e3 * (t1 - t0),
        "ms_width": 1e3 * (t2 - t1),
        "ms_collision": 1e3 * (t3 - t2),
        "ms_rank": 1e3 * (t4 - t3),
    }
    return table, stats
