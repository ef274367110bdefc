"""benchmarks/real_failure_features.py: the features and the AUCs on known answers."""

from __future__ import annotations

import numpy as np
import trimesh

from benchmarks.real_failure_features import auc, grasp_features, within_object_auc
from fgcore import gripper


def _side_grasp(height: float, width: float = 0.05) -> np.ndarray:
    """A grasp approaching along +y (hand frame z), closing along x, its contacts at z = ``height``."""
    R = np.column_stack([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])  # hand x, y, z in the object frame
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = np.array([0.0, 0.0, height]) - gripper.active().contact_depth * R[:, 2]
    return T


def test_torque_arm_is_the_lever_of_gravity_about_the_closing_axis():
    box = trimesh.creation.box([0.04, 0.04, 0.2])  # centre of mass at the origin
    T = np.stack([_side_grasp(0.0), _side_grasp(0.05), _side_grasp(-0.08)])
    f = grasp_features(box, T, np.full(3, 0.05), np.array([0.0, 0.0, -1.0]))
    # closing along x, gravity along -z: the lever is the contacts' offset along y from the centre (0 here);
    np.testing.assert_allclose(f["torque_arm"], 0.0, atol=1e-12)
    np.testing.assert_allclose(f["axis_offset"], [0.0, 0.05, 0.08], atol=1e-12)
    # tilted gravity (along -y): now the height offset turns the object about the closing axis
    f2 = grasp_features(box, T, np.full(3, 0.05), np.array([0.0, -1.0, 0.0]))
    np.testing.assert_allclose(f2["torque_arm"], [0.0, 0.05, 0.08], atol=1e-12)
    assert (f["points_in_hand"] > 0).all() and (f["depth_in_fingers"] > 0).all()


def test_auc_known_answers():
    y = np.array([True, True, False, False])
    assert auc(y, np.array([0.9, 0.8, 0.1, 0.2])) == 1.0 and auc(y, np.array([0.1, 0.2, 0.9, 0.8])) == 0.0
    assert auc(y, np.ones(4)) == 0.5 and auc(np.ones(3, bool), np.arange(3.0)) is None
    obj = np.array(["a", "a", "b", "b", "b", "b"])
    y2 = np.array([True, False, True, True, False, False])
    s = np.array([1.0, 0.0, 0.0, 0.0, 1.0, 1.0])  # separates object a, inverts object b
    assert within_object_auc(y2, s, obj) == (1.0 * 1 + 0.0 * 2) / 3


def test_best_grasp_rules_known_answers():
    from benchmarks.real_failure_features import best_grasp_rules

    views = [{"top_success": np.array([False, True, True]), "top_torque_arm": np.array([0.03, 0.01, 0.02]), "n_verified_robust": 2},
             {"top_success": np.array([True, False, False]), "top_torque_arm": np.array([0.02, 0.03, 0.01]), "n_verified_robust": 0}]
    r = best_grasp_rules(views)
    assert r["rank0"] == 0.5  # view 1's rank 0 fails, view 2's holds
    assert r["lowest_torque_of_robust"] == 1.0  # view 1: rank 1 among the two robust; view 2: none robust -> rank 0
    assert r["lowest_torque_of_top"] == 0.5 and r["any_of_top_holds"] == 1.0
