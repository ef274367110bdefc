"""Filled containers: a training augmentation for open-top categories (cups of coffee, bowls of fruit).

Real mugs and bowls are often not empty. Of the 45 real ACRONYM objects of ``acronym_more``, several
"bowls" hold fruit or a flat layer of food and several mugs are filled (a liquid surface, once a
straw), and the completion network, trained on empty procedural containers only, completes them
as thin shells along the contents' top (``benchmarks.real_completion``, 24 Dec 2026: Chamfer-L1
7.6-17.9 mm on seven such bowls against a median of 2.2 mm on the mugs and bottles;
docs/dataset.md). ``fill_cavity`` turns an empty container into a filled one:

1. the mesh's solid is sampled on a voxel grid (open3d ray-parity occupancy at the voxel centres,
   ``geometry.metrics.occupancy_of_mesh``), padded on top for the heap;
2. the cavity is, slice by slice along z, the empty voxels enclosed by the solid (a 2-D hole fill
   of each horizontal slice: the inside of a mug's wall ring is enclosed, the gap between its
   handle and body is not, since the handle loops in a vertical plane);
3. the cavity is filled from its floor up to ``level`` of its depth (floor to rim), and, with
   ``heap`` spheres, balls of contents (radii in metres) sit on that surface at (x, y) inside the
   filled footprint, possibly above the rim;
4. marching cubes of the union (as ``repair.voxel_remesh``): watertight by construction, surfaces
   within about half a voxel of the original.

Frames: the mesh's canonical frame (z up, metres), in and out.
"""

from __future__ import annotations

import numpy as np
import trimesh
from scipy import ndimage

from fgcore.dataset.repair import grid_mesh
from fgcore.geometry.metrics import occupancy_of_mesh


def solid_grid(mesh: trimesh.Trimesh, resolution: int, top_pad: float = 0.0) -> tuple[np.ndarray, np.ndarray, float]:
    """(nx, ny, nz) bool occupancy of ``mesh`` at voxel centres, the (3,) grid corner ``origin``
    (voxel (i, j, k) is centred at ``origin + pitch * ((i, j, k) + 0.5)``) and the pitch
    (``max(extents) / resolution``, m). Two empty voxels border every side, plus ``top_pad``
    metres above the mesh."""
    pitch = float(np.max(mesh.extents)) / resolution
    lo = np.asarray(mesh.bounds[0], np.float64) - 2 * pitch
    hi = np.asarray(mesh.bounds[1], np.float64) + 2 * pitch + np.array([0.0, 0.0, top_pad])
    n = np.ceil((hi - lo) / pitch).astype(int)
    axes = [lo[i] + (np.arange(n[i]) + 0.5) * pitch for i in range(3)]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    return occupancy_of_mesh(mesh, pts).reshape(n), lo, pitch


def cavity(solid: np.ndarray) -> np.ndarray:
    """(nx, ny, nz) bool: the empty voxels of each z slice enclosed by ``solid`` in that slice."""
    out = np.zeros_like(solid)
    for k in range(solid.shape[2]):
        if solid[:, :, k].any():
            out[:, :, k] = ndimage.binary_fill_holes(solid[:, :, k]) & ~solid[:, :, k]
    return out


def add_ball(grid: np.ndarray, origin: np.ndarray, pitch: float, centre: np.ndarray, radius: float) -> None:
    """Set the voxels of ``grid`` whose centres lie within ``radius`` of ``centre`` (m), in place."""
    lo = np.maximum(np.floor((centre - radius - origin) / pitch).astype(int), 0)
    hi = np.minimum(np.ceil((centre + radius - origin) / pitch).astype(int) + 1, grid.shape)
    if np.any(hi <= lo):
        return
    axes = [origin[i] + (np.arange(lo[i], hi[i]) + 0.5) * pitch - centre[i] for i in range(3)]
    d2 = axes[0][:, None, None] ** 2 + axes[1][None, :, None] ** 2 + axes[2][None, None, :] ** 2
    grid[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]] |= d2 <= radius * radius


def fill_cavity(mesh: trimesh.Trimesh, level: float, heap: np.ndarray | None = None, rng: np.random.Generator | None = None,
                resolution: int = 128, max_faces: int = 20000) -> trimesh.Trimesh | None:
    """A watertight copy of the open-top canonical ``mesh`` (z up, m) with its cavity filled to
    ``level`` (0-1) of its depth and, with ``heap`` (K,) sphere radii (m), K balls centred on the
    fill surface at (x, y) drawn from ``rng`` among the filled voxels of its top slice at least a
    radius from the wall (a radius larger than the footprint allows is cut to fit). None when the
    mesh has no cavity (no slice encloses empty space)."""
    if not 0.0 < level <= 1.0:
        raise ValueError(f"fill level must be in (0, 1], got {level}")
    radii = np.zeros(0) if heap is None else np.asarray(heap, np.float64).reshape(-1)
    if len(radii) and rng is None:
        raise ValueError("fill_cavity: a heap needs an rng")
    solid, origin, pitch = solid_grid(mesh, resolution, top_pad=2.0 * float(radii.max(initial=0.0)))
    cav = cavity(solid)
    ks = np.nonzero(cav.any(axis=(0, 1)))[0]
    if not len(ks):
        return None
    top = max(int(ks[0] + round(level * (ks[-1] + 1 - ks[0]))), int(ks[0]) + 1)  # at least one slice
    cav[:, :, top:] = False
    full = solid | cav
    if len(radii):
        room = ndimage.distance_transform_edt(cav[:, :, top - 1]) * pitch  # (nx, ny) distance to the wall (m)
        for r in radii:
            r = min(float(r), float(room.max()))  # a ball fits inside the footprint of the fill
            spots = np.argwhere(room >= r)
            i, j = spots[rng.integers(0, len(spots))]
            centre = origin + pitch * np.array([i + 0.5, j + 0.5, top], np.float64)  # on the fill surface
            add_ball(full, origin, pitch, centre, r)
    return grid_mesh(full, origin, pitch, max_faces)
