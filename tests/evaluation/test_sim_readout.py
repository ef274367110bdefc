"""benchmarks.sim_readout: grasp features with known answers; the readout on synthetic rows."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
import sklearn.ensemble  # noqa: F401  (loads its OpenMP runtime, so threadpool_limits below reaches it)
from threadpoolctl import threadpool_limits

from benchmarks.sim_readout import CATEGORIES, SIM_FEATURES, best_width_rule, grasp_geometry, load, readout
from fgcore.sim.world import REASONS


def test_grasp_geometry_of_a_box_has_known_answers():
    box = trimesh.creation.box(extents=(0.2, 0.05, 0.05))  # long axis x, centre of mass at the origin
    T = np.tile(np.eye(4), (2, 1, 1))
    T[:, 2, 3] = -0.1  # grasp centre (0.1 along +z) at the origin
    T[1, :3, :3] = trimesh.transformations.rotation_matrix(np.pi / 2, [0, 0, 1])[:3, :3]  # fingers along y
    g = grasp_geometry(box, T, contact_depth=0.1)
    np.testing.assert_allclose(g["sd_centre"], [0.025, 0.025], atol=1e-9)  # inside, 2.5 cm from the nearest face
    np.testing.assert_allclose(np.c_[g["com_x"], g["com_y"], g["com_z"]], [[0, 0, 0.1], [0, 0, 0.1]], atol=1e-9)
    np.testing.assert_allclose(g["cos_closing_long"], [1.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(g["cos_approach_long"], [0.0, 0.0], atol=1e-9)
    T[0, :3, 3] = [0.05, 0.0, -0.1]  # moved 5 cm along the gripper's x: the centre of mass at -5 cm in its frame
    assert grasp_geometry(box, T, contact_depth=0.1)["com_x"][0] == pytest.approx(-0.05)


def _rows(objects: list[str], rng) -> dict:
    """Synthetic rows: FleX holds exactly the held grasps that close below 5 cm; geometry is noise."""
    n = 150
    k = len(objects) * n
    rows = {f: rng.random(k) for f in SIM_FEATURES}
    rows["width"] = rng.uniform(0.0, 0.08, k)
    rows["width"][::50] = np.nan  # never closed
    rows["sim"] = np.isfinite(rows["width"]) & (rng.random(k) < 0.9)
    rows.update({f"reason_{r}": np.zeros(k) for r in REASONS})
    rows["reason_success"] = rows["sim"].astype(float)
    for f in ("com_x", "com_y", "com_z", "sd_centre", "cos_closing_long", "cos_approach_long", "extent_0", "extent_1", "extent_2", "mass"):
        rows[f] = rng.random(k)
    rows.update({f"category_{c}": np.zeros(k) for c in CATEGORIES})
    rows["category_mug"][:] = 1.0
    rows["flex"] = rows["sim"] & (np.nan_to_num(rows["width"], nan=1.0) < 0.05)
    rows["object"] = np.repeat(objects, n)
    rows["category"] = np.full(k, "mug")
    return rows


def test_the_readout_finds_a_known_rule_and_nothing_in_noise():
    rng = np.random.default_rng(0)
    tune = _rows([f"Mug_t{i}" for i in range(6)], rng)
    val = _rows([f"Mug_v{i}" for i in range(3)], rng)
    w, table = best_width_rule(tune)
    assert w == pytest.approx(0.05) and table[float(np.inf)] < table[w]
    with threadpool_limits(1):  # tiny fits: OpenMP threads only contend (4 min instead of 15 s beside other work)
        r = readout(tune, val, iterations=20)
        again = readout(tune, val, iterations=20)
    assert r["width_rule"]["val"]["overall"]["kappa"] == pytest.approx(1.0)
    assert r["readout"]["sim"]["val"]["overall"]["kappa"] > 0.95
    assert r["readout"]["sim"]["tune_grouped_cv"]["overall"]["kappa"] > 0.95
    assert abs(r["readout"]["geometry"]["val"]["overall"]["kappa"]) < 0.25  # noise features: near chance
    assert r["readout"]["sim"]["val_permutation_importance"][0][0] in ("width", "reason_success")
    assert r["simulator_verdict"]["val"]["overall"]["kappa"] < 0.9  # the unread verdict holds the wide grasps too
    assert r == again  # deterministic


def test_load_rejects_an_empty_folder_and_a_foreign_object(tmp_path):
    with pytest.raises(SystemExit, match="no <object>.npz"):
        load(tmp_path, [])
    np.savez(tmp_path / "Mug_zzzzzzzz.npz", index=np.zeros(1, int))
    with pytest.raises(SystemExit, match="Mug_zzzzzzzz.*not an object of this part"):
        load(tmp_path, [])
