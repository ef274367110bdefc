"""benchmarks.sim_motion: our recorded object motion against FleX's, on a synthetic dump."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from benchmarks.sim_motion import FLEX, auc, group_summary, load_rows, mass_correlation
from fgcore.sim.calibrate import CalibrationObject


def _acronym_file(path, flex, closing, shaking, mass):
    with h5py.File(path, "w") as h5:
        h5["grasps/qualities/flex/object_in_gripper"] = flex.astype(np.int64)
        h5[FLEX + "closing_linear"] = closing
        h5[FLEX + "shaking_linear"] = shaking
        h5[FLEX + "closing_angular"] = 0.1 * closing
        h5[FLEX + "shaking_angular"] = 0.1 * shaking
        h5["object/mass"] = mass


def test_rows_follow_the_dump_index_and_the_auc_has_known_answers(tmp_path):
    rng = np.random.default_rng(0)
    flex = rng.random(200) < 0.6
    closing = np.where(flex, 0.01, 0.03) + 0.001 * rng.random(200)
    shaking = np.where(flex, 0.002, 0.15)
    _acronym_file(tmp_path / "Mug_aaaaaaaa_0.01.h5", flex, closing, shaking, 0.02)
    idx = np.sort(rng.choice(200, 50, replace=False))
    sim = np.ones(50, bool)
    sim[:10] = False
    ours_shaking = np.where(flex[idx], 0.004, 0.03)  # separates FleX's labels perfectly
    np.savez(tmp_path / "Mug_aaaaaaaa.npz", index=idx, sim=sim, flex=flex[idx], reason=np.array(["x"] * 50),
             width=np.linspace(0.01, 0.08, 50), tip_margin=np.zeros(50), closing_motion=closing[idx], shaking_motion=ours_shaking)
    obj = CalibrationObject("Mug_aaaaaaaa", "mug", tmp_path / "Mug_aaaaaaaa_0.01.h5")
    r = load_rows(tmp_path, [obj])
    np.testing.assert_array_equal(r["flex"], flex[idx])
    np.testing.assert_allclose(r["flex_closing"], closing[idx])  # FleX's motion of the dumped grasps, in order
    s = group_summary(r)
    assert s["n"] == 50 and s["spearman_closing_ours_vs_flex"] == pytest.approx(1.0)
    assert s["auc_for_flex_failure_among_held"]["shaking"] == 1.0
    assert s["held_and_shaking_below"]["0.01"]["accuracy"] == pytest.approx(float(np.mean((sim & flex[idx]) == flex[idx])))
    assert auc(np.array([0.1, 0.2, np.nan]), np.array([True, True, False])) is None  # one class after dropping nan
    assert auc(np.array([0.3, 0.1, 0.2]), np.array([True, False, False])) == 1.0


def test_mass_correlation_and_bad_dump(tmp_path):
    objs = []
    for k, (mass, rate) in enumerate([(0.01, 0.9), (0.05, 0.6), (0.2, 0.3)]):
        flex = np.arange(100) < rate * 100
        p = tmp_path / f"Bowl_{k:08d}_1.h5"
        _acronym_file(p, flex, np.zeros(100), np.zeros(100), mass)
        objs.append(CalibrationObject(f"Bowl_{k:08d}", "bowl", p))
    m = mass_correlation(objs, "bowl")
    assert m["spearman"] == pytest.approx(-1.0) and m["objects"] == 3
    with pytest.raises(SystemExit, match="no <object>.npz"):
        load_rows(tmp_path, objs)
    np.savez(tmp_path / "Mug_bbbbbbbb.npz", index=np.zeros(1, int))
    with pytest.raises(SystemExit, match="Mug_bbbbbbbb.*not a tuning object"):
        load_rows(tmp_path, objs)
