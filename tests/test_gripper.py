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


def test_points_in_hand_known_answers():
    from fgcore import gripper as g

    T = np.eye(4)[None]
    w = np.array([0.04])
    left_finger_centre = np.array([[-0.03, 0.0, 0.085]])  # inside the left finger box at 4 cm opening
    between = np.array([[0.0, 0.0, 0.09]])  # between the fingers
    palm = np.array([[0.05, 0.02, 0.03]])
    assert g.points_in_hand(T, w, left_finger_centre)[0] and g.points_in_hand(T, w, palm)[0]
    assert not g.points_in_hand(T, w, between)[0]
    # 1 mm inside the left finger's inner face (x = -0.02): a hit, but not with a 2 mm tolerance
    graze = np.array([[-0.021, 0.0, 0.085]])
    assert g.points_in_hand(T, w, graze)[0] and not g.points_in_hand(T, w, graze, tolerance=0.002)[0]
    # poses move the boxes: the same point, hand translated 10 cm along x, misses
    T2 = np.eye(4)[None].copy()
    T2[0, 0, 3] = 0.3
    assert not g.points_in_hand(T2, w, palm)[0]
    # a thin wall (points on a 2 mm slab) crossing the right finger at 4 cm opening, batched
    yy, zz = np.meshgrid(np.linspace(-0.03, 0.03, 13), np.linspace(0.07, 0.11, 9))  # above the palm
    wall = np.stack([np.full(yy.size, 0.03), yy.ravel(), zz.ravel()], 1)
    hits = g.points_in_hand(np.repeat(T, 3, 0), np.array([0.04, 0.08, 0.0]), wall, chunk=2)
    assert hits.tolist() == [True, False, False]  # right finger spans x in [w/2, w/2 + 0.02]
    wall_beyond = wall + np.array([0.2, 0.0, 0.0])
    assert not g.points_in_hand(T, w, wall_beyond)[0]
