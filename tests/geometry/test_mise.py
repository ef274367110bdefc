"""MISE against dense marching cubes."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from fgcore.geometry import mise


def _blobs(p):
    c1, c2 = np.array([0.12, 0.0, 0.05]), np.array([-0.15, 0.05, -0.05])
    d = np.minimum(np.linalg.norm(p - c1, axis=1) - 0.2, np.linalg.norm(p - c2, axis=1) - 0.15)
    return 1 / (1 + np.exp(40 * d))  # occupancy-like, 0.5 on the surface


def test_mise_equals_dense_marching_cubes():
    values, n_eval = mise.mise_grid(_blobs, base_res=16, steps=2)
    dense = _blobs(mise._grid_points(64, 0.5).reshape(-1, 3)).reshape(65, 65, 65)
    assert n_eval < 0.5 * dense.size
    m1, m2 = mise.extract_mesh(values), mise.extract_mesh(dense)
    assert len(m1.vertices) == len(m2.vertices)
    d, _ = cKDTree(m2.vertices).query(m1.vertices)
    assert d.max() < 1e-9
    assert m1.is_watertight and m1.volume > 0


def test_sphere_mesh_radius_and_scale():
    f = lambda p: (0.3 - np.linalg.norm(p, axis=1)) * 5 + 0.5  # noqa: E731
    mesh = mise.mise_mesh(f, base_res=8, steps=3, scale=2.0)
    r = np.linalg.norm(mesh.vertices, axis=1)
    assert np.allclose(r, 0.6, atol=2e-3)
    assert abs(mesh.volume - 4 / 3 * np.pi * 0.6 ** 3) / (4 / 3 * np.pi * 0.6 ** 3) < 0.01


def test_empty_level_set_gives_empty_mesh():
    mesh = mise.mise_mesh(lambda p: np.zeros(len(p)))
    assert len(mesh.faces) == 0
