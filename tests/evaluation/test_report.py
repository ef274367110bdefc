"""Table I aggregation on a hand-made verdict table with known answers."""

from __future__ import annotations

import pyarrow as pa
import pytest

from fgcore.evaluation.protocol import EVAL_SCHEMA
from fgcore.evaluation.report import markdown_table, summarize


def rows(method, view, successes, n_valid, category="mug", mode="executed"):
    out = []
    for i, s in enumerate(successes):
        out.append(dict(method=method, mode=mode, category=category, view_id=view, object_id=view, grasp_index=i, rank=i, success=s,
                        reason="success" if s else "dropped_shaking", n_valid=n_valid))
    return out


def table(records):
    return pa.Table.from_pylist(records, schema=EVAL_SCHEMA)


def test_omni_and_best_known_values():
    recs = rows("funcgrasp", "v1", [True, True, False, True], 400) + rows("funcgrasp", "v2", [False, True], 100)
    recs.append(dict(method="funcgrasp", mode="executed", category="mug", view_id="v3", object_id="v3", grasp_index=-1, rank=None,
                     success=False, reason="no_grasp", n_valid=0))
    s = summarize(table(recs), ("mug",))["funcgrasp"]["executed"]
    assert s["mug"]["omni"]["value"] == pytest.approx((0.75 + 0.5 + 0.0) / 3)
    assert s["mug"]["best"]["value"] == pytest.approx(1 / 3)  # v1 best succeeds, v2 fails, v3 has none
    assert s["mug"]["grasps_per_object"] == pytest.approx(500 / 3)
    assert s["avg"]["omni"] == pytest.approx(s["mug"]["omni"]["value"])
    md = markdown_table(summarize(table(recs), ("mug",)), "executed", ("mug",), "t")
    assert "FuncGrasp (ours)" in md and "41.7%" in md


def test_average_interval_is_the_root_sum_square_of_category_half_widths():
    from fgcore.evaluation.stats import Rate, mean_of_category_rates

    avg = mean_of_category_rates([Rate(0.8, 0.7, 0.9, 10), Rate(0.6, 0.5, 0.7, 10), Rate(float("nan"), 0.0, 1.0, 0)])
    assert avg.value == pytest.approx(0.7) and avg.n == 2
    assert avg.hi - avg.value == pytest.approx((0.1**2 + 0.1**2) ** 0.5 / 2)  # narrower than either category's


def test_report_says_whether_the_average_intervals_are_apart():
    good = [True] * 40
    bad = [True] * 10 + [False] * 30
    recs = []
    for cat in ("mug", "bowl"):
        for k in range(6):
            recs += rows("funcgrasp", f"{cat}{k}", good, 900, category=cat) + rows("antipodal_cloud", f"{cat}{k}", bad, 50, category=cat)
    s = summarize(table(recs), ("mug", "bowl"))
    lo, hi = s["funcgrasp"]["executed"]["avg"]["omni_ci95"]
    assert lo <= s["funcgrasp"]["executed"]["avg"]["omni"] <= hi
    md = markdown_table(s, "executed", ("mug", "bowl"), "t")
    assert "above, intervals apart" in md and "Antipodal sampler" in md
    ours = [r for r in recs if r["method"] == "funcgrasp"]
    same = summarize(table(ours + [r | {"method": "antipodal_cloud"} for r in ours]), ("mug", "bowl"))  # identical verdicts
    assert "intervals overlap" in markdown_table(same, "executed", ("mug", "bowl"), "t")


def test_success_chart_draws_a_rate_of_one_from_a_single_object(tmp_path):
    """One scored object with every grasp held (the tiny profile's evaluate): the rate sits on its
    interval's bound; the chart's error bars must stay >= 0 even if the bound were an ulp inside."""
    from fgcore.evaluation.run import _bar_chart

    recs = rows("funcgrasp", "v1", [True] * 10, 40) + rows("antipodal_cloud", "v1", [False] * 3, 3)
    summary = summarize(table(recs), ("mug",))
    mug = summary["funcgrasp"]["executed"]["mug"]["omni"]
    assert mug["value"] == 1.0 and mug["hi"] == 1.0
    assert summary["antipodal_cloud"]["executed"]["mug"]["omni"]["lo"] == 0.0
    mug["hi"] = 0.9999999999999999  # as the Wilson bound came out before it was made exact
    _bar_chart(summary, ("mug",), tmp_path / "success.png")
    assert (tmp_path / "success.png").stat().st_size > 0
