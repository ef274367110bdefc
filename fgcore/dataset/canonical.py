"""Canonicalisation: rotate a mesh so its up axis is +z (and its front +x), centre its bbox.

The canonical object frame (docs/DESIGN.md): metres, z up, origin at the axis-aligned
bounding-box centre, the category's front (a mug's handle) along +x where known. Axes are
named ``"x"``, ``"y"``, ``"z"`` with an optional sign (``"-y"``); ``detect_handle_axis`` finds a
mug's handle direction when the data does not say.
"""

from __future__ import annotations

import numpy as np
import trimesh

from fgcore.errors import FuncGraspError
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
