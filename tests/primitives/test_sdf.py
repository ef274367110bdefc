"""SDF samples: signs, closed-form distances of a sphere, normalisation, bad meshes."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from fgcore.primitives.sdf import ShapeSkipped, check_mesh, sample_sdf, signed_distance


def test_sphere_signed_distance_matches_closed_form():
    mesh = trimesh.creation.icosphere(subdivisions=4, radius=0.2)
    rng = np.random.default_rng(0)
    pts = rng.uniform(-0.4, 0.4, size=(2000, 3))
    d = signed_distance(mesh, pts)
    np.testing.assert_allclose(d, np.linalg.norm(pts, axis=1) - 0.2, atol=2e-3)


def test_samples_are_normalised_and_signed():
    mesh = trimesh.creation.box(extents=(0.1, 0.2, 0.3))
    s = sample_sdf(mesh, np.random.default_rng(0), n_near=500, n_uniform=500, cube=0.55)
    assert s.points.shape == (1000, 3) and s.sdf.shape == (1000,)
    assert s.points.dtype == np.float32 and s.sdf.dtype == np.float32
    assert s.scale == pytest.approx(np.linalg.norm([0.1, 0.2, 0.3]))
    uni = s.points[500:]
    assert np.abs(uni).max() <= 0.55
    half = np.array([0.1, 0.2, 0.3]) / 2 / s.scale
    inside = (np.abs(uni) < half - 0.01).all(1)
    outside = (np.abs(uni) > half + 0.01).any(1)
    assert (s.sdf[500:][inside] < 0).all() and (s.sdf[500:][outside] > 0).all()


def test_same_seed_same_samples():
    mesh = trimesh.creation.icosphere(subdivisions=2, radius=0.05)
    a = sample_sdf(mesh, np.random.default_rng(3), n_near=300, n_uniform=100)
    b = sample_sdf(mesh, np.random.default_rng(3), n_near=300, n_uniform=100)
    np.testing.assert_array_equal(a.points, b.points)
    np.testing.assert_array_equal(a.sdf, b.sdf)


def test_bad_meshes_are_skipped_with_a_named_error():
    tiny = trimesh.creation.icosphere(subdivisions=1, radius=1e-4)
    with pytest.raises(ShapeSkipped, match="obj_tiny"):
        check_mesh(tiny, "obj_tiny", min_area=1e-5)
    empty = trimesh.Trimesh(vertices=np.zeros((3, 3)), faces=[[0, 1, 2]])
    with pytest.raises(ShapeSkipped, match="too few faces"):
        check_mesh(empty, "obj_empty")
    bad = trimesh.creation.box()
    bad.vertices[0] = np.nan
    with pytest.raises(ShapeSkipped, match="non-finite"):
        check_mesh(bad, "obj_nan")
