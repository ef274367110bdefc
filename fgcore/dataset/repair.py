"""Repair or reject a mesh, recording what was done and why.

``repair(mesh)`` returns a ``Repaired`` with the fixed mesh (or None), the list of actions
taken (``"merged_vertices"``, ``"dropped_degenerate_faces:3"``, ``"kept_largest_of_2_components"``,
``"fixed_winding"``, ``"filled_holes"``, ``"voxel_remeshed:128"``, ``"inverted"``) and, when rejected, one reason:
``"empty"``, ``"nan_vertices"``, ``"not_watertight"``, ``"not_a_volume"``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import trimesh
from scipy import ndimage

from fgcore.lazy import lazy

measure = lazy("skimage.measure")
o3d = lazy("open3d")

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


def voxel_remesh(mesh: trimesh.Trimesh, resolution: int, max_faces: int = 20000) -> trimesh.Trimesh:
    """A watertight re-mesh of a (possibly open, self-intersecting) mesh by voxel filling.

    The surface is voxelised at pitch ``max(extents) / resolution`` (open3d), one-voxel cracks
    are bridged (dilate, fill enclosed voids, erode back; an open mug cavity stays open), and
    marching cubes (scikit-image) extracts the boundary, which is watertight by construction.
    Detail finer than about one voxel is lost; surfaces move out by about half a voxel. A
    result with more than ``max_faces`` faces is decimated (open3d quadric decimation) when that
    keeps it watertight (0 keeps every face).

    Returns
    -------
    trimesh.Trimesh
        In the input's frame and units; may have several components (see ``repair``).
    """
    pitch = float(np.max(mesh.extents)) / resolution
    o3d_mesh = o3d.geometry.TriangleMesh(
        o3d.utility.Vector3dVector(np.asarray(mesh.vertices, dtype=np.float64)),
        o3d.utility.Vector3iVector(np.asarray(mesh.faces, dtype=np.int32)),
    )
    origin = np.asarray(mesh.bounds[0], dtype=np.float64) - (2 + 1 / 3) * pitch  # faces off voxel borders
    size = np.asarray(mesh.extents) + 4 * pitch
    vg = o3d.geometry.VoxelGrid.create_from_triangle_mesh_within_bounds(o3d_mesh, pitch, origin, origin + size)
    idx = np.array([v.grid_index for v in vg.get_voxels()], dtype=np.int64).reshape(-1, 3)
    shape = np.ceil(size / pitch).astype(int) + 3
    grid = np.zeros(shape, dtype=bool)
    grid[idx[:, 0], idx[:, 1], idx[:, 2]] = True  # voxels the surface passes through
    closed = ndimage.binary_dilation(grid)  # bridge one-voxel cracks before filling
    grid = ndimage.binary_erosion(ndimage.binary_fill_holes(closed)) | grid
    return grid_mesh(grid, np.asarray(vg.origin), pitch, max_faces)


def grid_mesh(grid: np.ndarray, origin: np.ndarray, pitch: float, max_faces: int = 20000) -> trimesh.Trimesh:
    """The watertight boundary of the (nx, ny, nz) bool voxel ``grid`` (voxel (i, j, k) centred at
    ``origin + pitch * ((i, j, k) + 0.5)``, open3d's convention): marching cubes (scikit-image) of
    the grid padded by one empty voxel, outward normals; with more than ``max_faces`` faces
    decimated (open3d quadric decimation) when that keeps it watertight (0 keeps every face)."""
    verts, faces, _, _ = measure.marching_cubes(np.pad(grid, 1).astype(np.float32), 0.5)
    verts = (verts - 1 + 0.5) * pitch + np.asarray(origin)
    out = trimesh.Trimesh(verts, faces[:, ::-1], process=True)
    if max_faces and len(out.faces) > max_faces:
        dec = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(out.vertices),
                                        o3d.utility.Vector3iVector(out.faces.astype(np.int32)))
        dec = dec.simplify_quadric_decimation(int(max_faces))
        small = trimesh.Trimesh(np.asarray(dec.vertices), np.asarray(dec.triangles), process=True)
        if small.is_watertight and small.is_winding_consistent:  # else keep the full-resolution mesh
            out = small
    if out.volume < 0:
        out.invert()
    return out


def _keep_largest(m: trimesh.Trimesh, parts: list, actions: list[str]) -> trimesh.Trimesh:
    """The largest of ``parts`` (most faces, then area; ``m.split()``), recording the action, or ``m``
    itself when it is one connected component."""
    if len(parts) <= 1:
        return m
    actions.append(f"kept_largest_of_{len(parts)}_components")
    return max(parts, key=lambda p: (len(p.faces), p.area))


def repair(mesh: trimesh.Trimesh, keep_largest: bool = True, remesh_resolution: int = 0) -> Repaired:
    """Clean a mesh into a watertight, consistently wound, outward-facing volume.

    Steps: reject empty meshes and non-finite vertices; merge duplicate vertices; drop
    degenerate and duplicate faces and unreferenced vertices; keep the largest connected
    component (by face count) when there are several (after a voxel re-mesh that joins
    intersecting parts, when ``remesh_resolution > 0``); fix winding and normals; fill holes;
    if still open and ``remesh_resolution > 0``, re-mesh by voxel filling (``voxel_remesh``,
    typical for ShapeNet's open, multi-part models); reject when still not watertight, or when
    the enclosed volume is not positive.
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
        if len(parts) > 1 and remesh_resolution > 0:  # e.g. a handle modelled as its own part
            m = voxel_remesh(m, remesh_resolution)
            actions.append(f"voxel_remeshed:{remesh_resolution}")
            parts = m.split(only_watertight=False)
        m = _keep_largest(m, parts, actions)
    if not m.is_winding_consistent:
        trimesh.repair.fix_winding(m)
        actions.append("fixed_winding")
    if not m.is_watertight:
        trimesh.repair.fill_holes(m)
        if m.is_watertight:
            actions.append("filled_holes")
            trimesh.repair.fix_winding(m)
    if not m.is_watertight and remesh_resolution > 0 and not any(a.startswith("voxel") for a in actions):
        m = voxel_remesh(m, remesh_resolution)
        actions.append(f"voxel_remeshed:{remesh_resolution}")
        m = _keep_largest(m, m.split(only_watertight=False), actions)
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
