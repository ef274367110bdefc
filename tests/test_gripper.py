"""The panda gripper model: pose construction, contacts, symmetry."""

from __future__ import annotations

import numpy as np

from fgcore import gripper
from fgcore.transforms import is_rigid


def random_grasps(n=50, seed=0):
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(n, 3)) * 0.05
    a = rng.normal(size=(n, 3))
    b = rng.normal(size=(n, 3))
    w = rng.uniform(0.0, gripper.MAX_WIDTH, n)
    return p, a, b, w


def test_grasp_pose_contacts_round_trip():
    p, a, b, w = random_grasps()
    T = gripper.grasp_pose(p, a, b, w)
    assert is_rigid(T).all()
    c = gripper.contacts(T, w)
    np.testing.assert_allclose(c[:, 0], p, atol=1e-12)
    bu = b / np.linalg.norm(b, axis=1, keepdims=True)
    np.testing.assert_allclose(c[:, 1], p + w[:, None] * bu, atol=1e-12)
    # approach is +z, orthogonal to the baseline (+x), tangential = a x b is +y
    np.testing.assert_allclose(np.einsum("nij,nj->ni", T[:, :3, :3], np.tile([1.0, 0, 0], (len(p), 1))), bu, atol=1e-12)


def test_roll_180_is_same_grasp():
    p, a, b, w = random_grasps()
    T = gripper.grasp_pose(p, a, b, w)
    Tr = T @ gripper.ROLL_180
    np.testing.assert_allclose(gripper.grasp_distance(T, Tr), 0.0, atol=1e-12)
    c, cr = gripper.contacts(T, w), gripper.contacts(Tr, w)
    np.testing.assert_allclose(c[:, ::-1], cr, atol=1e-12)
    assert (gripper.grasp_distance(T, np.roll(T, 1, axis=0)) > 0).all()


def test_box_model_fingers_at_opening():
    pts = gripper.box_surface_points(0.04)
    fingers = pts[pts[:, 2] > gripper.HAND_DEPTH + 1e-6]
    assert np.isclose(np.abs(fingers[:, 0]).min(), 0.02)
    assert fingers[:, 2].max() <= gripper.FINGERTIP_Z + 1e-9


def test_box_points_at_matches_per_grasp_boxes():
    from scipy.spatial.transform import Rotation

    from fgcore.transforms import make_transform

    T = make_transform(Rotation.random(4, random_state=0).as_matrix(), np.random.default_rng(0).normal(size=(4, 3)))
    w = np.array([0.0, 0.02, 0.05, 0.08])
    batched = gripper.box_points_at(T, w, spacing=0.01)
    for i in range(4):
        ref = gripper.box_surface_points(w[i], 0.01) @ T[i, :3, :3].T + T[i, :3, 3]
        np.testing.assert_allclose(np.sort(batched[i], axis=0), np.sort(ref, axis=0), atol=1e-12)
