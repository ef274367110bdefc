"""Calibration against FleX: the fixed split, the agreement statistics, FleX's self-consistency."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fgcore.errors import FuncGraspError
from fgcore.gripper import ROLL_180
from fgcore.sim.calibrate import (
    DATA_ROOTS, SPLIT_PATH, CalibrationObject, agreement, find_objects, kappa, kappa_interval,
    label_consistency, load_split, make_split, select, wilson,
)


def _objects(n_per_cat: dict[str, int]) -> list[CalibrationObject]:
    return [CalibrationObject(f"{c.title()}_{i:08x}", c, Path(f"/x/{c}{i}.h5")) for c, n in n_per_cat.items() for i in range(n)]


def test_split_rule_is_stratified_disjoint_and_order_free():
    objs = _objects({"mug": 17, "bowl": 16, "bottle": 16})
    split = make_split(objs)
    assert not set(split["tune"]) & set(split["val"])
    assert sorted(split["tune"] + split["val"]) == sorted(o.name for o in objs)
    assert len(split["val"]) >= len(objs) / 3
    for cat, n in (("Mug", 17), ("Bowl", 16), ("Bottle", 16)):
        assert sum(s.startswith(cat) for s in split["val"]) == -(-n // 3)  # ceil(n / 3) per category
    assert make_split(objs[::-1]) == split  # the rule does not depend on the listing order


def test_split_file_is_the_rule_applied_to_the_data():
    split = load_split(SPLIT_PATH)
    assert len(split["val"]) == 18 and len(split["tune"]) == 31
    if not all(Path(r).is_dir() for r in DATA_ROOTS):
        pytest.skip("../shared/data/acronym* absent")
    assert make_split(find_objects()) == split
    assert {o.name for o in select(find_objects(), split, "val")} == set(split["val"])


def test_bad_split_files(tmp_path):
    bad = tmp_path / "split.yaml"
    bad.write_text("tune: [a]\n")
    with pytest.raises(FuncGraspError, match="'tune' and 'val'"):
        load_split(bad)
    bad.write_text("tune: [a]\nval: [a]\n")
    with pytest.raises(FuncGraspError, match="both"):
        load_split(bad)
    with pytest.raises(FuncGraspError, match="cannot read"):
        load_split(tmp_path / "missing.yaml")
    with pytest.raises(FuncGraspError, match="not found"):
        select(_objects({"mug": 2}), {"tune": ["Mug_zzzzzzzz"], "val": []}, "tune")


def test_agreement_known_answers():
    ref = np.array([1, 1, 1, 0, 0, 0, 1, 0], bool)
    r = agreement(ref, ref)
    assert r["accuracy"] == 1.0 and r["kappa"] == pytest.approx(1.0) and r["fp"] == r["fn"] == 0
    r = agreement(np.ones(8, bool), ref)  # always success: accuracy = base rate, kappa 0
    assert r["accuracy"] == pytest.approx(0.5) and r["kappa"] == pytest.approx(0.0) and r["recall"] == 1.0
    assert kappa(~ref, ref) == pytest.approx(-1.0)
    lo, hi = wilson(50, 100)
    assert lo == pytest.approx(0.404, abs=1e-3) and hi == pytest.approx(0.596, abs=1e-3)
    rng = np.random.default_rng(0)
    groups = [(rng.random(200) < 0.7, rng.random(200) < 0.7) for _ in range(6)]  # independent: kappa ~ 0
    lo, hi = kappa_interval(groups)
    assert lo < 0 < hi and hi - lo < 0.3


def test_label_consistency_counts_near_identical_and_rolled_grasps():
    T = np.tile(np.eye(4), (4, 1, 1))
    T[1, 0, 3] = 0.001                 # 1 mm away from grasp 0
    T[2] = T[0] @ ROLL_180             # the same grasp rolled by 180 degrees
    T[3, 0, 3] = 0.5                   # far from all
    r = label_consistency(T, np.array([1, 1, 0, 1], bool), radius=0.005)
    assert r["n_pairs"] == 3           # (0,1), (0,2), (1,2); grasp 3 has no neighbour
    assert r["n_agree"] == 1           # only (0, 1) share a label
