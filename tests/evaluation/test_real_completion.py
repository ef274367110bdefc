"""benchmarks/real_completion.py: the ICP alignment and the summary, known answers."""

from __future__ import annotations

import numpy as np
import trimesh

from benchmarks.real_completion import icp_onto, summarize
from fgcore.geometry.sampling import sample_surface


def test_icp_undoes_a_small_known_shift_of_the_observed_points():
    box = trimesh.creation.box((0.08, 0.05, 0.12))
    pts = sample_surface(box, 3000, 0)[0]
    shifted = pts + np.array([0.004, -0.003, 0.002])
    T = icp_onto(shifted, box)
    assert np.allclose(T[:3, :3], np.eye(3), atol=1e-3)
    assert np.allclose(T[:3, 3], [-0.004, 0.003, -0.002], atol=5e-4)
    assert np.allclose(icp_onto(pts, box), np.eye(4), atol=1e-3)  # already on it: identity


def test_summary_medians_and_means_per_category_and_over_all():
    rows = [{"category": c, "chamfer_mm": x, "iou": 0.5, "residual_median_mm": 1.0, "residual_p90_mm": 2.0, "pose_error_cm": 0.3}
            for c, x in (("mug", 1.0), ("mug", 3.0), ("bowl", 10.0))]
    s = summarize(rows)
    assert s["mug"]["objects"] == 2 and s["mug"]["chamfer_mm_median"] == 2.0 and s["bowl"]["chamfer_mm_mean"] == 10.0
    assert s["all"]["objects"] == 3 and s["all"]["chamfer_mm_median"] == 3.0 and "chamfer_icp_mm_median" not in s["all"]
