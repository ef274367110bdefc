"""The panda gripper model: pose construction, contacts, symmetry."""

from __future__ import annotations

import numpy as np
import pytest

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
    # 1 mm short of that face: a miss, but a hit with a negative tolerance (a 2 mm clearance)
    near = np.array([[-0.019, 0.0, 0.085]])
    assert not g.points_in_hand(T, w, near)[0] and g.points_in_hand(T, w, near, tolerance=-0.002)[0]
    assert not g.points_in_hand(T, w, near, tolerance=-0.0005)[0]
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


def _points_in_hand_reference(T, width, points, tolerance):
    """Each grasp's points in its frame, tested against each whole box of ``box_model(w)``."""
    out = []
    for Ti, wi in zip(T, width):
        q = (points - Ti[:3, 3]) @ Ti[:3, :3]
        out.append(any(((q > lo + tolerance) & (q < hi - tolerance)).all(axis=1).any()
                       for lo, hi in gripper.box_model(min(wi, gripper.MAX_WIDTH))))
    return np.array(out)


@pytest.mark.parametrize("tolerance", [0.0, 0.002, -0.001])
def test_points_in_hand_matches_a_box_by_box_test(tolerance):
    """The axis-by-axis test gives the answers of testing every box of every grasp in turn, on
    hands placed around a sphere of points (about half of them hit)."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(3)
    d = rng.normal(size=(3000, 3))
    points = 0.05 * d / np.linalg.norm(d, axis=1, keepdims=True)
    n = 300
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, :3] = Rotation.random(n, random_state=4).as_matrix()
    c = rng.normal(size=(n, 3))
    c *= rng.uniform(0.03, 0.08, (n, 1)) / np.linalg.norm(c, axis=1, keepdims=True)
    T[:, :3, 3] = c - T[:, :3, 2] * 0.1034  # contact midpoint near the sphere
    w = rng.uniform(0.0, 0.09, n)  # beyond the stroke too (clipped)
    fast = gripper.points_in_hand(T, w, points, tolerance, chunk=37)
    ref = _points_in_hand_reference(T, np.clip(w, 0.0, gripper.MAX_WIDTH), points, tolerance)
    assert 0.2 < fast.mean() < 0.95
    np.testing.assert_array_equal(fast, ref)  # float32 there, float64 here: no point lies on a face


def test_presets_are_valid_and_the_default_is_the_franka_hand():
    for spec in gripper.PRESETS.values():
        spec.validate()
    assert gripper.GripperSpec() == gripper.FRANKA_PANDA == gripper.active()
    assert (gripper.MAX_WIDTH, gripper.CONTACT_DEPTH, gripper.FINGERTIP_Z, gripper.HAND_DEPTH) == (0.08, 0.1034, 0.112, 0.066)


def test_module_values_follow_the_active_gripper_and_use_restores():
    r = gripper.ROBOTIQ_2F85
    with gripper.use(r):
        assert gripper.MAX_WIDTH == 0.085 and gripper.FINGERTIP_Z == r.fingertip_z
        np.testing.assert_array_equal(gripper.CONTROL_POINTS, r.control_array)
        p, a, b, w = random_grasps()
        c = gripper.contacts(gripper.grasp_pose(p, a, b, w), w)
        np.testing.assert_allclose(c[:, 0], p, atol=1e-12)  # the round trip holds for any hand
        T = gripper.grasp_pose(p, a, b, w)
        # the hand base sits contact_depth behind the contact centre, along the approach
        centre = c.mean(axis=1)
        np.testing.assert_allclose(np.linalg.norm(centre - T[:, :3, 3], axis=1), r.contact_depth, atol=1e-12)
    assert gripper.active() == gripper.FRANKA_PANDA and gripper.MAX_WIDTH == 0.08
    with pytest.raises(AttributeError):
        gripper.NOT_A_FIELD  # noqa: B018


def test_robotiq_box_model_fingers_and_palm():
    r = gripper.ROBOTIQ_2F85
    palm, left, right = gripper.box_model(0.085, r)
    np.testing.assert_allclose([left[1][0], right[0][0]], [-0.0425, 0.0425])  # inner faces at -+w/2
    assert left[1][2] == right[1][2] == r.fingertip_z and palm[1][2] == r.palm[2]
    assert left[0][2] < r.contact_depth < left[1][2]  # the pads hold the contact centres
    pts = gripper.box_surface_points(0.05, spec=r)
    assert np.isclose(np.abs(pts[pts[:, 2] > r.palm[2] + 1e-6][:, 0]).min(), 0.025)
    # points_in_hand sees the Robotiq's longer fingers, the Franka's do not reach that deep
    T = np.eye(4)[None]
    deep = np.array([[0.03, 0.0, 0.15]])  # between z 0.112 (Franka tip) and 0.16 (Robotiq tip)
    assert gripper.points_in_hand(T, np.array([0.05]), deep, spec=r).tolist() == [True]
    assert gripper.points_in_hand(T, np.array([0.05]), deep).tolist() == [False]


def test_load_gripper_names_mappings_and_errors():
    from fgcore.errors import ConfigError

    assert gripper.load_gripper(None) == gripper.FRANKA_PANDA
    assert gripper.load_gripper("robotiq_2f85") == gripper.ROBOTIQ_2F85
    custom = gripper.load_gripper({"preset": "robotiq_2f85", "force": 50})
    assert custom.force == 50.0 and custom.max_width == 0.085 and custom.name == "robotiq_2f85_custom"
    for bad, key in [("robotiq", "unknown gripper 'robotiq'"), ({"max_widht": 0.1}, "gripper.max_widht"),
                     ({"max_width": -1}, "gripper.max_width"), (3, "preset name")]:
        with pytest.raises(ConfigError, match=key):
            gripper.load_gripper(bad)
    assert gripper.h5_type() == "panda" and gripper.h5_type(gripper.ROBOTIQ_2F85) == "robotiq_2f85"
