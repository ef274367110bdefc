"""Canonicalisation: rotate a mesh so its up axis is +z (and its front +x), centre its bbox.

The canonical object frame (docs/DESIGN.md): metres, z up, origin at the axis-aligned
bounding-box centre, the category's front (a mug's handle) along +x where known. Axes are
named ``"x"``, ``"y"``, ``"z"`` with an optional sign (``"-y"``); ``detect_handle_axis`` finds a
mug's handle direction and ``detect_up_axis`` the up axis when the data does not say.
"""

from __future__ import annotations

import numpy as np
import trimesh

from fgcore.errors import FuncGraspError
from fgcore.geometry.sampling import sample_surface
from fgcore.transforms import apply, make_transform

_AXES = {"x": 0, "y": 1, "z": 2}


def axis_vector(name: str, key: str = "up_axis") -> np.ndarray:
    """Unit (3,) vector for an axis name like ``"y"``, ``"+z"`` or ``"-x"``.

    An unknown name raises a one-line ``FuncGraspError`` naming ``key`` and the value.
    """
    s = str(name).strip().lower()
    sign = -1.0 if s.startswith("-") else 1.0
    s = s.lstrip("+-")
    if s not in _AXES:
        raise FuncGraspError(f"{key}: unknown axis {name!r} (use x, y, z with an optional sign, e.g. -y)")
    v = np.zeros(3)
    v[_AXES[s]] = sign
    return v


def rotation_to_canonical(up_axis: str, front_axis: str | None = None) -> np.ndarray:
    """(3, 3) rotation R with R @ up = +z and R @ front = +x.

    Without ``front_axis`` the front is the first of +x, +y, +z (source frame) that is not
    parallel to the up axis, so for ``up_axis="z"`` R is the identity and for ``"y"`` (ShapeNet)
    R maps +y to +z keeping +x.
    """
    up = axis_vector(up_axis, "up_axis")
    if front_axis is None:
        front = next(e for e in np.eye(3) if abs(e @ up) < 0.5)
    else:
        front = axis_vector(front_axis, "front_axis")
        if abs(front @ up) > 0.5:
            raise FuncGraspError(f"front_axis: {front_axis!r} is parallel to up_axis {up_axis!r}")
    return np.stack([front, np.cross(up, front), up])


def canonicalize(
    mesh: trimesh.Trimesh, up_axis: str, front_axis: str | None = None
) -> tuple[trimesh.Trimesh, np.ndarray]:
    """Map a mesh into the canonical frame.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        Source mesh, already metric (vertices in metres).
    up_axis : str
        The source axis that points up (``"x"``, ``"y"``, ``"z"``, optionally signed).
    front_axis : str or None
        The source axis that should become +x (a mug's handle side), or None (see
        ``rotation_to_canonical``).

    Returns
    -------
    mesh_canon : trimesh.Trimesh
        A new mesh, z up, bbox centre at the origin.
    T_canon_src : (4, 4) float64
        Rigid transform with ``mesh_canon.vertices == apply(T_canon_src, mesh.vertices)``.
    """
    R = rotation_to_canonical(up_axis, front_axis)
    rotated = np.asarray(mesh.vertices, dtype=np.float64) @ R.T
    lo, hi = rotated.min(axis=0), rotated.max(axis=0)
    T = make_transform(R, -(lo + hi) / 2.0)
    out = trimesh.Trimesh(apply(T, mesh.vertices), np.asarray(mesh.faces).copy(), process=False)
    return out, T


def detect_handle_axis(mesh: trimesh.Trimesh, up_axis: str) -> str:
    """Guess the signed horizontal source axis pointing from a mug's body to its handle.

    The body axis is taken from the bbox centre of the vertices in the lowest 15% of the
    height (handles rarely reach the base); the handle is on the horizontal axis direction
    along which the mesh reaches furthest from that body axis.

    Returns
    -------
    str
        e.g. ``"y"`` or ``"-x"``.
    """
    up = axis_vector(up_axis, "up_axis")
    v = np.asarray(mesh.vertices, dtype=np.float64)
    h = v @ up
    low = v[h <= h.min() + 0.15 * (h.max() - h.min())]
    best, name = -np.inf, "x"
    for ax, i in _AXES.items():
        if abs(up[i]) > 0.5:
            continue
        centre = (low[:, i].min() + low[:, i].max()) / 2
        for sign, reach in (("", v[:, i].max() - centre), ("-", centre - v[:, i].min())):
            if reach > best + 1e-12:
                best, name = reach, sign + ax
    return name



def cavity_depth(mesh: trimesh.Trimesh, axis: int, sign: float, n: int = 15) -> float:
    """Mean depth (share of the extent along ``axis``, source frame) that an n x n grid of rays
    cast down ``-sign * axis`` from 1 cm outside the bbox, through the central 30 % of the
    cross-section, travels before hitting the mesh (rays that miss are left out): large on the
    open side of a mug or bowl (into its cavity), about 0 on a closed side."""
    lo, hi = mesh.bounds
    c, ext = (lo + hi) / 2, hi - lo
    others = [j for j in range(3) if j != axis]
    g = np.linspace(-0.15, 0.15, n)
    u, v = np.meshgrid(g * ext[others[0]], g * ext[others[1]])
    o = np.zeros((u.size, 3))
    o[:, others[0]], o[:, others[1]] = c[others[0]] + u.ravel(), c[others[1]] + v.ravel()
    o[:, axis] = start = hi[axis] + 0.01 if sign > 0 else lo[axis] - 0.01
    d = np.zeros(3)
    d[axis] = -sign
    locs, idx, _ = mesh.ray.intersects_location(o, np.tile(d, (len(o), 1)), multiple_hits=False)
    return float(np.mean(np.abs(locs[:, axis] - start) - 0.01) / ext[axis]) if len(idx) else 0.0


def flat_base(mesh: trimesh.Trimesh, axis: int, sign: float, tol: float = 0.003, min_cos: float = 0.95) -> float:
    """How flat the object's bottom is if ``sign * axis`` (source frame) points up: the area of
    the faces that face down (normal . -sign*axis > ``min_cos``) within ``tol`` (m) of the lowest
    point along that axis, as a share of the bbox cross-section across it. On the shared ACRONYM
    mugs and bowls a flat foot gives 0.1-0.6 and a round bottom ~0.01, a side's near-flat facets
    0.2-0.3 (``docs/dataset.md``)."""
    h = sign * mesh.triangles_center[:, axis]
    down = sign * mesh.face_normals[:, axis] < -min_cos
    ext = mesh.extents[[j for j in range(3) if j != axis]]
    return float(mesh.area_faces[down & (h < h.min() + tol)].sum() / max(ext[0] * ext[1], 1e-12))


def symmetry_axis(mesh: trimesh.Trimesh, n: int = 20000) -> tuple[int, np.ndarray]:
    """The source axis index (0, 1, 2) about which the mesh's silhouette is most rotationally
    uniform (median absolute deviation of the largest radius over 36 angular bins, relative to
    its median), and the (n, 3) surface samples used."""
    pts, _ = sample_surface(mesh, n, 0)
    scores = {}
    for i in range(3):
        q = pts[:, [j for j in range(3) if j != i]]
        d = q - (q.max(0) + q.min(0)) / 2
        r = np.linalg.norm(d, axis=1)
        b = ((np.arctan2(d[:, 1], d[:, 0]) + np.pi) / (2 * np.pi) * 36).astype(int) % 36
        rmax = np.array([r[b == k].max() if (b == k).any() else 0.0 for k in range(36)])
        scores[i] = float(np.median(np.abs(rmax - np.median(rmax))) / max(np.median(rmax), 1e-12))
    return min(scores, key=scores.get), pts


def detect_up_axis(mesh: trimesh.Trimesh, open_top: bool) -> str:
    """The signed source axis (``"z"``, ``"-y"``, ...) that points up, found from the shape
    (registry ``up_axis: auto``).

    ``open_top`` (the registry's): an open object (mug, bowl) opens upwards and stands on its
    foot: up is the signed axis with the largest ``cavity_depth`` (central rays travel deep into
    the opening) + ``flat_base`` (a flat bottom on the other side); the flat base keeps a nearly
    full mug upright whose handle side lets rays travel further than its shallow top. A closed
    one (bottle) stands on its symmetry axis (``symmetry_axis``) with its narrow end (the neck:
    fewer surface points in the top fifth) up. Measured on real meshes in docs/dataset.md.
    """
    if open_top:
        _, i, s = max((cavity_depth(mesh, i, s) + flat_base(mesh, i, s), i, s) for i in range(3) for s in (1.0, -1.0))
        return ("" if s > 0 else "-") + "xyz"[i]
    i, pts = symmetry_axis(mesh)
    h = pts[:, i]
    span = h.max() - h.min()
    top, bottom = (h > h.max() - 0.2 * span).sum(), (h < h.min() + 0.2 * span).sum()
    return ("" if top < bottom else "-") + "xyz"[i]


def canonicalize_as(mesh: trimesh.Trimesh, spec, up_axis: str | None = None) -> tuple[trimesh.Trimesh, np.ndarray, str, str | None]:
    """Canonicalise a metric source mesh the way its registry category says.

    ``spec``: a ``fgcore.categories.Category``; ``up_axis``: the source up axis (default the
    registry's; ``auto`` is found from the shape with ``detect_up_axis``); a ``front: handle``
    category has its handle found (``detect_handle_axis``) and turned to +x.
    Returns (canonical mesh, T_canon_src (4, 4), the up axis used, the front axis used or None).
    """
    up = spec.up_axis if up_axis is None else up_axis
    if up == "auto":
        up = detect_up_axis(mesh, spec.open_top)
    front = detect_handle_axis(mesh, up) if spec.front == "handle" else None
    canon, T = canonicalize(mesh, up, front)
    return canon, T, up, front
