"""benchmarks.sim_mujoco: the MuJoCo probe of the grasp protocol (known answers, determinism)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from benchmarks.sim_mujoco import MjGrasp, MjSettings, engines
from fgcore.gripper import active
from fgcore.sim.config import SimConfig


def _box_world(size=(0.04, 0.04, 0.04), s: MjSettings | None = None) -> MjGrasp:
    box = trimesh.creation.box(size)
    mass = 0.05
    inertia = np.diag(box.moment_inertia) * mass / box.volume
    return MjGrasp([(np.asarray(box.vertices), np.asarray(box.faces))], mass, (0.0, 0.0, 0.0), tuple(inertia), (0, 0, 0, 1),
                   s or MjSettings(), SimConfig())


def _at_depth(dx=0.0, dy=0.0) -> np.ndarray:
    """The hand whose contact depth lies at the box centre (offset by dx, dy), approach +z."""
    T = np.eye(4)
    T[:3, 3] = [dx, dy, -active().contact_depth]
    return T


def test_box_between_the_fingers_holds_and_beside_them_has_no_contact():
    w = _box_world()
    assert w.trial(_at_depth()) == "success"
    assert w.trial(_at_depth(dy=0.1)) == "no_contact"  # 10 cm beside the hand: the fingers close on nothing
    wide = _box_world((0.12, 0.04, 0.04))  # wider than the open hand: the fingers start inside it
    assert wide.trial(_at_depth()) == "initial_collision"


def test_the_held_box_is_squeezed_to_its_width_and_a_margin_grows_it():
    w = _box_world()
    assert w.trial(_at_depth()) == "success"
    opening = w.d.qpos[w.ql] + w.d.qpos[w.qr]
    assert opening == pytest.approx(0.04, abs=0.002)
    m = _box_world(s=MjSettings(margin=0.004))
    assert m.trial(_at_depth()) == "success"  # "touching" counts from the grown box
    assert m.d.qpos[m.ql] + m.d.qpos[m.qr] == pytest.approx(0.048, abs=0.002)


def test_a_verdict_does_not_depend_on_the_trials_before_it():
    w = _box_world()
    T = _at_depth(dx=0.01)
    first = w.trial(T)
    q_first = w.d.qpos.copy()
    w.trial(_at_depth(dy=0.1))
    w.trial(_at_depth(dx=-0.015))
    assert w.trial(T) == first
    np.testing.assert_array_equal(w.d.qpos, q_first)  # every trial starts from a reset state


def test_engine_comparison_has_known_answers():
    rows = [
        {"sim": [True, True, False, False], "pybullet": ["success", "dropped_shaking", "no_contact", "no_contact"],
         "flex": [True, False, True, False]},
        {"sim": [True, False], "pybullet": ["success", "no_contact"], "flex": [True, True]},
    ]
    r = engines(rows)
    assert r["n"] == 6 and r["same_verdict"] == pytest.approx(5 / 6)
    # where both engines agree (5 grasps), FleX agrees with them on 3; the one grasp where they
    # differ, pybullet says failure and FleX too
    assert r["flex_accuracy_where_same"] == pytest.approx(3 / 5)
    assert r["pybullet_right_where_different"] == pytest.approx(1.0)
    assert r["pybullet_vs_flex"]["accuracy"] == pytest.approx(4 / 6)
