"""Table I over DVC experiments from flat exp_show rows (hand-made, known values)."""

from __future__ import annotations

import pytest

from fgcore.errors import FuncGraspError
from fgcore.evaluation.experiments import changed_params, experiments_markdown, unflatten


def flat(prefix: str, tree: dict, out: dict) -> dict:
    for k, v in tree.items():
        if isinstance(v, dict):
            flat(f"{prefix}{k}.", v, out)
        else:
            out[prefix + k] = v
    return out


def metrics(omni: float, best: float, n: float) -> dict:
    cat = {"omni": {"value": omni, "lo": omni - 0.1, "hi": omni + 0.1, "n": 4}, "best": {"value": best, "lo": 0.1, "hi": 0.9, "n": 4},
           "grasps_per_object": n, "objects": 4, "scored_grasps": 160}
    return {"executed": {"mug": cat, "avg": {"omni": omni, "best": best, "grasps_per_object": n}}}


def row(name: str, omni: float, params: dict, file_prefix: bool = False) -> dict:
    r = {"Experiment": name, "rev": name[:7], "Created": "Dec 12, 2026"}
    pre = "artifacts/evaluate/metrics.json:" if file_prefix else ""
    for method, tree in {"funcgrasp": metrics(omni, 0.5, 700), "antipodal_cloud": metrics(0.66, 0.75, 32)}.items():
        flat(pre + method + ".", tree, r)
    return r | params


def test_unflatten_round_trips_and_strips_the_file_prefix():
    for prefix in (False, True):
        r = row("A1", 0.777, {}, file_prefix=prefix)
        assert unflatten(r, "funcgrasp") == metrics(0.777, 0.5, 700)
    assert unflatten(row("A1", 0.7, {}), "fixed_transfer") == {}


def test_markdown_has_a_row_per_experiment_with_intervals_and_changed_params():
    rows = [row("workspace", 0.706, {"transfer.sim_filter": True, "transfer.pre_fit": True}),
            row("A3-no-filter", 0.658, {"transfer.sim_filter": False, "transfer.pre_fit": True}),
            row("A2-no-prefit", 0.629, {"transfer.sim_filter": True, "transfer.pre_fit": False}, file_prefix=True)]
    md = experiments_markdown(rows, ("mug",))
    assert "FuncGrasp (ours) (A3-no-filter) | 65.8% [56, 76] (700)" in md
    assert "FuncGrasp (ours) (A2-no-prefit) | 62.9% [53, 73] (700)" in md
    assert "Antipodal sampler on the partial cloud (workspace) | 66.0%" in md
    assert "| A3-no-filter | `transfer.sim_filter=false` |" in md
    assert "| workspace | (baseline) |" in md
    diff = changed_params(rows, rows[0])
    assert diff == {"workspace": {}, "A3-no-filter": {"transfer.sim_filter": False}, "A2-no-prefit": {"transfer.pre_fit": False}}
    assert md.index("### Executed") < md.index("### What each")
    # commit rows (exp_show typ "baseline", no experiment name) are not experiments: left out
    commit = row("x", 0.5, {"transfer.sim_filter": True}) | {"Experiment": None, "rev": "main", "typ": "baseline"}
    exp = row("A9", 0.6, {"transfer.sim_filter": True}) | {"typ": "branch_commit"}
    md2 = experiments_markdown([rows[0] | {"Experiment": None, "rev": "workspace", "typ": "baseline"}, commit, exp], ("mug",))
    assert "(main)" not in md2 and "(A9) | 60.0%" in md2 and "(workspace) | 70.6%" in md2
    dense = row("dense", 0.7, {"transfer.sim_filter": True, "transfer.pre_fit": True, "transfer.infer.n_points": 10000.0})
    assert "`transfer.infer.n_points=10000`" in experiments_markdown([rows[0], dense], ("mug",))
    # a top-level value (the gripper) is a changed parameter too
    hand = [row("workspace", 0.7, {"params.yaml:gripper": "franka_panda"}), row("robotiq", 0.4, {"params.yaml:gripper": "robotiq_2f85"})]
    assert "| robotiq | `gripper=robotiq_2f85` |" in experiments_markdown(hand, ("mug",))


def test_the_average_gets_its_interval_from_the_categories_as_evaluate_computes_it():
    """dvc exp show drops list metrics (the avg's omni_ci95): it is recomputed from the categories."""
    from fgcore.evaluation.experiments import with_avg_intervals

    tree = {"executed": {"mug": {"omni": {"value": 0.8, "lo": 0.6, "hi": 1.0, "n": 4}, "best": {"value": 1.0, "lo": 0.5, "hi": 1.0, "n": 4}},
                         "bowl": {"omni": {"value": 0.6, "lo": 0.5, "hi": 0.7, "n": 4}, "best": {"value": 0.5, "lo": 0.2, "hi": 0.8, "n": 4}},
                         "avg": {"omni": 0.7, "best": 0.75, "grasps_per_object": 10.0}}}
    avg = with_avg_intervals(tree)["executed"]["avg"]
    half = (0.2 ** 2 + 0.1 ** 2) ** 0.5 / 2  # root-sum-square of the half-widths over two categories
    assert avg["omni_ci95"] == pytest.approx([0.7 - half, 0.7 + half])
    assert avg["best_ci95"][1] == pytest.approx(min(1.0, 0.75 + (0.25 ** 2 + 0.3 ** 2) ** 0.5 / 2))
    md = experiments_markdown([row("workspace", 0.706, {})], ("mug",))
    assert "nan" not in md and "70.6% [61, 81] (700)" in md  # one category: the avg's interval is the category's


def test_a_running_experiment_without_metrics_is_left_out():
    running = {"Experiment": "no-verify", "rev": "641e4de", "State": "Running", "funcgrasp.executed.avg.omni": "!",
               "funcgrasp.executed.mug.omni.value": "!"}
    md = experiments_markdown([row("workspace", 0.7, {}), running], ("mug",))
    assert "no-verify" not in md and "(workspace) | 70.0%" in md


def test_no_metrics_or_unknown_baseline_is_a_clear_error():
    with pytest.raises(FuncGraspError, match="no experiment has"):
        experiments_markdown([{"Experiment": "workspace"}], ("mug",))
    with pytest.raises(FuncGraspError, match="no experiment named 'nope'"):
        experiments_markdown([row("workspace", 0.7, {})], ("mug",), baseline_name="nope")


def test_real_set_table_per_experiment_with_dashes_for_what_was_not_measured():
    real = {"val": {"label_precision": 0.906, "coverage_mean": 0.417, "best_grasp_hit_rate": 0.833, "grasps_per_view": 745.8,
                    "antipodal_label_precision": 0.874},
            "tune": {"label_precision": 0.955, "coverage_mean": 0.421, "best_grasp_hit_rate": 0.9, "grasps_per_view": 809.0,
                     "sim_omni": 0.811, "sim_best": 0.778, "antipodal_label_precision": 0.9}, "available": True}
    rows = [flat("real.", real, row("workspace", 0.7, {})), row("no-real", 0.6, {"augment.source": "shapenet"})]
    md = experiments_markdown(rows, ("mug",))
    assert "| workspace | 90.6 % | 41.7 % | 83.3 % | 746 | - | - | 87.4 % | - |" in md
    assert "| workspace | 95.5 % | 42.1 % | 90.0 % | 809 | 81.1 % | 77.8 % | 90.0 % | - |" in md
    assert md.index("Validation half") < md.index("Tuning half") < md.index("### What each")
    assert "no-real |" not in md.split("### What each")[0]  # an experiment without real figures has no real row
    assert "| no-real | `augment.source=shapenet` |" in md
    assert "### Real shapes" not in experiments_markdown([row("workspace", 0.7, {})], ("mug",))
