"""benchmarks.bowl_shapes: the fill level and depth ratio of known procedural bowls."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from benchmarks.bowl_shapes import bowl_profile, summary
from fgcore.dataset import procedural


def test_fill_level_and_depth_ratio_of_known_bowls():
    p = procedural.sample_bowl_params(np.random.default_rng(3))
    empty = procedural.build_bowl({**p, "fill": 0.0})
    full = procedural.build_bowl({**p, "fill": 0.8})
    f_empty, r_empty = bowl_profile(empty.mesh)
    f_full, r_full = bowl_profile(full.mesh)
    lo = empty.mesh.bounds[0, 2]
    height = empty.mesh.extents[2]
    assert f_empty == pytest.approx((empty.keypoints["cavity_bottom"][2] - lo) / height, abs=0.05)  # the inner bottom
    assert f_full == pytest.approx((full.keypoints["cavity_bottom"][2] - lo) / height, abs=0.05)  # the contents' top
    assert f_empty < 0.3 < 0.6 < f_full
    assert r_empty == pytest.approx(r_full) == pytest.approx(height / max(empty.mesh.extents[:2]), rel=0.02)


def test_up_axis_and_summary():
    m = procedural.build_bowl({**procedural.sample_bowl_params(np.random.default_rng(1)), "fill": 0.0}).mesh
    y_up = m.copy().apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0]))  # +z -> +y
    assert bowl_profile(y_up, up=1) == pytest.approx(bowl_profile(m), abs=1e-6)
    s = summary([(0.1, 0.3), (0.9, 0.4), (0.2, 0.5)])
    assert s["n"] == 3 and s["filled"] == 1 and s["depth_ratio_min"] == 0.3
