"""The one surface sampler: points on the surface, unit normals, seeding, area-uniformity."""

from __future__ import annotations

import numpy as np
import trimesh

from fgcore.geometry.sampling import sample_surface


def test_points_lie_on_a_box_with_its_face_normals():
    box = trimesh.creation.box([0.1, 0.2, 0.4])
    pts, nrm = sample_surface(box, 4000, 0)
    assert pts.shape == nrm.shape == (4000, 3) and pts.dtype == nrm.dtype == np.float64
    half = np.array([0.05, 0.1, 0.2])
    on_face = np.isclose(np.abs(pts), half, atol=1e-9)  # each point on one face: |coordinate| = half-extent
    assert on_face.any(axis=1).all()
    np.testing.assert_allclose(np.linalg.norm(nrm, axis=1), 1.0, atol=1e-12)
    axis = np.argmax(np.abs(nrm), axis=1)  # the normal is that face's axis, pointing out
    assert np.all(on_face[np.arange(len(pts)), axis])
    assert np.all(np.sign(nrm[np.arange(len(pts)), axis]) == np.sign(pts[np.arange(len(pts)), axis]))


def test_area_uniform_on_a_box():
    """Faces of area 0.02 / 0.04 / 0.08 m^2 (pairs) get samples in proportion 1 : 2 : 4."""
    box = trimesh.creation.box([0.1, 0.2, 0.4])
    _, nrm = sample_surface(box, 20000, 1)
    share = np.bincount(np.argmax(np.abs(nrm), axis=1), minlength=3) / len(nrm)
    areas = np.array([0.2 * 0.4, 0.1 * 0.4, 0.1 * 0.2])  # faces normal to x, y, z
    np.testing.assert_allclose(share, areas / areas.sum(), atol=0.015)


def test_seeds_and_dtype():
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=0.05)
    a, _ = sample_surface(sphere, 500, 7)
    b, _ = sample_surface(sphere, 500, 7)
    c, _ = sample_surface(sphere, 500, 8)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    g1, n1 = sample_surface(sphere, 500, np.random.default_rng(3), np.float32)
    g2, _ = sample_surface(sphere, 500, np.random.default_rng(3), np.float32)
    assert g1.dtype == n1.dtype == np.float32 and np.array_equal(g1, g2)
