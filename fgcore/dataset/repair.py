"""Repair or reject a mesh, recording what was done and why.

``repair(mesh)`` returns a ``Repaired`` with the fixed mesh (or None), the list of actions
taken (``"merged_vertices"``, ``"dropped_degenerate_faces:3"``, ``"kept_largest_of_2_components"``,
``"fixed_winding"``, ``"filled_holes"``, ``"inverted"``) and, when rejected, one reason:
``"empty"``, ``"nan_vertices"``, ``"not_watertight"``, ``"not_a_volume"``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import trimesh

REASONS = ("empty", "nan_vertices", "not_watertight", "not_a_volume")
"""Every rejection reason ``repair`` can give."""


@dataclasses.dataclass
class Repaired:
    """The outcome of ``repair``."""

    mesh: trimesh.Trimesh | None
    """The repaired watertight mesh, or None when rejected."""
    actions: list[str]
    """What was changed, in order (empty when the mesh was already clean)."""
    rejection: str | None
    """Why the mesh was rejected (one of ``REASONS``), or None."""


def repair(mesh: trimesh.Trimesh, keep_largest: bool = True) -> Repaired:
    """Clean a mesh into a watertight, consistently wound, outward-facing volume.

    Steps: reject empty meshes and non-finite vertices; merge duplicate vertices; drop
    degenerate and duplicate faces and unreferenced vertices; keep the largest connected
    component (by face count) when there are several; fix winding and normals; fill holes;
    reject when still not watertight, or when the enclosed volume is not positive.
    The input is not modified.
    """
    actions: list[str] = []
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.int64)
    if len(v) == 0 or len(f) == 0:
        return Repaired(None, actions, "empty")
    if not np.isfinite(v).all():
        return Repaired(None, actions, "nan_vertices")
    m = trimesh.Trimesh(v.copy(), f.copy(), process=False)
    n_v = len(m.vertices)
    m.merge_vertices()
    if len(m.vertices) < n_v:
        actions.append("merged_vertices")
    keep = m.nondegenerate_faces() & _unique_faces(m.faces)
    if not keep.all():
        actions.append(f"dropped_degenerate_faces:{int((~keep).sum())}")
        m.update_faces(keep)
    m.remove_unreferenced_vertices()
    if len(m.faces) == 0:
        return Repaired(None, actions, "empty")
    if keep_largest:
        parts = m.split(only_watertight=False)
        if len(parts) > 1:
            actions.append(f"kept_largest_of_{len(parts)}_components")
            m = max(parts, key=lambda p: (len(p.faces), p.area))
    if not m.is_winding_consistent:
        trimesh.repair.fix_winding(m)
        actions.append("fixed_winding")
    if not m.is_watertight:
        trimesh.repair.fill_holes(m)
        if m.is_watertight:
            actions.append("filled_holes")
            trimesh.repair.fix_winding(m)
    if not m.is_watertight:
        return Repaired(None, actions, "not_watertight")
    if m.volume < 0:
        m.invert()
        actions.append("inverted")
    if not (m.is_volume and m.volume > 0):
        return Repaired(None, actions, "not_a_volume")
    return Repaired(m, actions, None)


def _unique_faces(faces: np.ndarray) -> np.ndarray:
    """(F,) bool: True for the first occurrence of each face (as an unordered vertex set)."""
    key = np.sort(faces, axis=1)
    _, first = np.unique(key, axis=0, return_index=True)
    mask = np.zeros(len(faces), dtype=bool)
    mask[first] = True
    return mask
