"""Multi-resolution iso-surface extraction (Occupancy Networks' MISE) + marching cubes.

A coarse grid of ``(base_res + 1)^3`` points is evaluated first; each refinement step doubles the
resolution, fills the new points by trilinear interpolation of the coarser values, and evaluates
the true function only at the corners of *active* cells (cells whose corners straddle the
threshold, dilated by one cell) so work concentrates near the surface. scikit-image marching cubes
runs on the finest grid. Grids span the cube ``[-half, half]^3`` of the function's frame.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
import trimesh
from scipy import ndimage

from fgcore.lazy import lazy

measure = lazy("skimage.measure")


def _grid_points(res: int, half: float) -> np.ndarray:
    """(res+1, res+1, res+1, 3) corner coordinates of a res^3-cell grid over [-half, half]^3."""
    c = np.linspace(-half, half, res + 1)
    return np.stack(np.meshgrid(c, c, c, indexing="ij"), axis=-1)


def _active_points(values: np.ndarray, threshold: float) -> np.ndarray:
    """(P, P, P) point values -> (P, P, P) bool: corners of cells straddling ``threshold``, dilated."""
    inside = values >= threshold
    cells_min = np.ones(tuple(s - 1 for s in values.shape), bool)
    cells_max = np.zeros_like(cells_min)
    for di in (0, 1):
        for dj in (0, 1):
            for dk in (0, 1):
                sl = inside[di:di + cells_min.shape[0], dj:dj + cells_min.shape[1], dk:dk + cells_min.shape[2]]
                cells_min &= sl
                cells_max |= sl
    active_cells = ndimage.binary_dilation(cells_max & ~cells_min, iterations=1)
    pts = np.zeros(values.shape, bool)
    for di in (0, 1):
        for dj in (0, 1):
            for dk in (0, 1):
                pts[di:di + active_cells.shape[0], dj:dj + active_cells.shape[1], dk:dk + active_cells.shape[2]] |= active_cells
    return pts


def mise_grid(fn: Callable[[np.ndarray], np.ndarray], base_res: int = 16, steps: int = 2,
              threshold: float = 0.5, half: float = 0.5) -> tuple[np.ndarray, int]:
    """Evaluate ``fn`` ((M, 3) points -> (M,) values) on a grid refined near the ``threshold`` set.

    Returns the ((base_res * 2^steps) + 1)^3 float64 value grid and the number of points evaluated.
    """
    res = base_res
    values = np.asarray(fn(_grid_points(res, half).reshape(-1, 3)), float).reshape((res + 1,) * 3)
    n_eval = values.size
    for _ in range(steps):
        res *= 2
        fine = ndimage.zoom(values, (res + 1) / (res // 2 + 1), order=1, grid_mode=False, mode="nearest")
        # zoom with grid_mode=False maps corners to corners, so fine[::2] == values exactly
        fine[::2, ::2, ::2] = values
        active = _active_points(fine, threshold)
        active[::2, ::2, ::2] = False  # already known
        idx = np.nonzero(active)
        if idx[0].size:
            pts = -half + np.stack(idx, axis=1) * (2 * half / res)
            fine[idx] = np.asarray(fn(pts), float)
            n_eval += idx[0].size
        values = fine
    return values, n_eval


def extract_mesh(values: np.ndarray, threshold: float = 0.5, half: float = 0.5,
                 scale: float = 1.0) -> trimesh.Trimesh:
    """Marching cubes of a (P, P, P) corner-value grid over [-half, half]^3 -> mesh scaled by ``scale``.

    Faces are oriented with normals pointing out of the ``>= threshold`` region. An empty level set
    gives an empty mesh.
    """
    if not (values.min() < threshold < values.max()):
        return trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), int))
    spacing = (2 * half / (values.shape[0] - 1),) * 3
    verts, faces, _, _ = measure.marching_cubes(values, level=threshold, spacing=spacing,
                                                gradient_direction="ascent")
    verts = (verts - half) * scale
    return trimesh.Trimesh(verts, faces, process=True)


def mise_mesh(fn: Callable[[np.ndarray], np.ndarray], base_res: int = 16, steps: int = 2,
              threshold: float = 0.5, half: float = 0.5, scale: float = 1.0) -> trimesh.Trimesh:
    """MISE grid of ``fn`` then marching cubes: a mesh of ``{fn = threshold}`` scaled by ``scale``."""
    values, _ = mise_grid(fn, base_res, steps, threshold, half)
    return extract_mesh(values, threshold, half, scale)
