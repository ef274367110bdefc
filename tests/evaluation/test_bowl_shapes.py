"""benchmarks.bowl_shapes: the fill level and depth ratio of known shapes."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from benchmarks.bowl_shapes import FILLED, bowl_profile, by_fill, summary
from fgcore.dataset import procedural


def test_empty_bowl_meets_its_cavity_bottom():
    g = procedural.build_bowl(procedural.sample_bowl_params(np.random.default_rng(3)))
    fill, ratio = bowl_profile(g.mesh)
    lo, height = g.mesh.bounds[0, 2], g.mesh.extents[2]
    assert fill == pytest.approx((g.keypoints["cavity_bottom"][2] - lo) / height, abs=0.05)  # the inner bottom
    assert fill < FILLED  # an empty bowl is not counted as filled
    assert ratio == pytest.approx(height / max(g.mesh.extents[:2]), rel=0.02)


def test_solid_and_half_filled_cylinders():
    """A solid cylinder is full (1.0); a cup whose cavity starts halfway up reads 0.5."""
    solid = trimesh.creation.cylinder(radius=0.05, height=0.04)
    assert bowl_profile(solid) == pytest.approx((1.0, 0.4), abs=1e-3)
    cup = trimesh.creation.cylinder(radius=0.05, height=0.1)
    hole = trimesh.creation.cylinder(radius=0.04, height=0.06)
    hole.apply_translation([0, 0, 0.03])  # from z = 0 (halfway) to 0.06, above the top at 0.05
    cup = cup.difference(hole)
    assert bowl_profile(cup)[0] == pytest.approx(0.5, abs=0.01)


def test_up_axis_and_summary():
    m = procedural.build_bowl(procedural.sample_bowl_params(np.random.default_rng(1))).mesh
    y_up = m.copy().apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0]))  # +z -> +y
    assert bowl_profile(y_up, up=1) == pytest.approx(bowl_profile(m), abs=1e-6)
    s = summary([(0.1, 0.3), (0.9, 0.4), (0.2, 0.5)])
    assert s["n"] == 3 and s["filled"] == 1 and s["depth_ratio_min"] == 0.3


def test_by_fill_splits_rows_and_skips_unscored_views():
    rows = [{"object": "a", "coverage": 0.1, "n_pred": 10, "sim_success": 0.5},
            {"object": "b", "coverage": 0.5, "n_pred": 30, "sim_success": None},
            {"object": "c", "coverage": 0.3, "n_pred": 50, "sim_success": 1.0},
            {"object": "bottle", "coverage": 0.9, "n_pred": 99, "sim_success": 1.0}]
    out = by_fill(rows, {"a": 0.9, "b": 0.1, "c": 0.2})
    assert out["filled"] == {"objects": 1, "coverage": 0.1, "grasps_per_view": 10.0, "sim_omni": 0.5}
    assert out["empty"] == {"objects": 2, "coverage": pytest.approx(0.4), "grasps_per_view": 40.0, "sim_omni": 1.0}
