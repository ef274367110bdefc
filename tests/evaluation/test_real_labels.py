"""The label scores of fgcore.evaluation.real (benchmarks/real_labels.py, the evaluate_real stage): known answers on hand-made poses."""

from __future__ import annotations

import numpy as np

from fgcore.evaluation.real import label_scores, pairwise_distance
from fgcore.gripper import grasp_distance


def _poses(n: int, seed: int = 0) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, :3] = Rotation.random(n, random_state=seed).as_matrix()
    T[:, :3, 3] = np.random.default_rng(seed).normal(size=(n, 3)) * 0.1
    return T


def test_pairwise_matches_the_elementwise_metric_and_is_flip_symmetric():
    a, b = _poses(7, 1), _poses(5, 2)
    d = pairwise_distance(a, b, chunk=3)
    assert d.shape == (7, 5)
    for i in range(7):
        np.testing.assert_allclose(d[i], grasp_distance(np.repeat(a[i:i + 1], 5, 0), b))
    flip = a.copy()
    flip[:, :3, :2] *= -1  # the parallel gripper turned 180 degrees about its approach axis
    np.testing.assert_allclose(np.diag(pairwise_distance(a, flip)), 0, atol=1e-12)


def test_precision_and_coverage_known_answers():
    labels = _poses(4, 3)
    moved = labels.copy()
    moved[:2, :3, 3] += [0.05, 0, 0]  # two predictions 5 cm off, two on a label
    s = label_scores(moved, labels, 0.02)
    assert s["precision"] == 0.5 and s["coverage"] == 0.5 and s["best_hit"] is False and s["top10_precision"] == 0.5
    assert label_scores(labels[:0], labels, 0.02)["coverage"] == 0.0
    assert label_scores(labels, labels, 0.02)["precision"] == 1.0


def test_summary_with_simulation_known_answers():
    """Omni is the mean over views of the scored sample's success (a view without grasps counts
    0), best the top grasp's success over views; the antipodal baseline is summarised alike."""
    from fgcore.evaluation.real_summary import markdown, summarize

    def row(cat, n_pred, sim_success, scored, best, precision=0.5):
        r = {"category": cat, "n_pred": n_pred, "precision": precision if n_pred else None, "coverage": 0.2, "best_hit": bool(best),
             "top10_precision": precision, "sim_success": sim_success, "sim_scored": scored, "sim_best": best}
        return r

    rows = []
    for cat, f, a in (("mug", row("mug", 100, 0.5, 40, True), row("mug", 10, 1.0, 10, True)),
                      ("mug", row("mug", 0, None, 0, None), row("mug", 20, 0.25, 20, False))):
        rows.append(f | {"up_error_deg": 1.0, "pose_error_deg": 2.0, "symmetric": False, "flex_success_rate": 0.5, "antipodal": a})
    s = summarize(rows)
    assert s["mug"]["sim_omni"] == 0.25 and s["mug"]["sim_best"] == 0.5 and s["mug"]["views_without_grasps"] == 1
    assert s["mug"]["antipodal"]["sim_omni"] == 0.625 and s["mug"]["antipodal"]["sim_best"] == 0.5
    assert s["mug"]["label_precision"] == 0.5 and s["all"]["sim_omni"] == 0.25
    lo, hi = s["mug"]["sim_omni_ci"]
    assert lo <= 0.25 <= hi
    table = markdown(s)
    assert "| mug | FuncGrasp | 50.0 % | 20.0 % | 100.0 % | 25.0 %" in table and table.count("\n") == 2 + 4
    # --no-baseline-sim: the baseline keeps its label scores, its sim columns read "-"
    bare = [r | {"antipodal": {k: v for k, v in r["antipodal"].items() if not k.startswith("sim_")}} for r in rows]
    s2 = summarize(bare)
    assert "sim_omni" not in s2["mug"]["antipodal"] and s2["mug"]["sim_omni"] == 0.25
    assert "| mug | antipodal sampler | 50.0 % | 20.0 % | 50.0 % | - | - |" in markdown(s2)
