"""Transforms: inverse, application, rigidity check, camera look-at."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from fgcore import transforms as tf
from fgcore.transforms import apply, invert, is_rigid, look_at, make_transform, rotation_about_z


def test_invert_round_trip():
    R = Rotation.random(10, random_state=0).as_matrix()
    t = np.random.default_rng(0).normal(size=(10, 3))
    T = make_transform(R, t)
    np.testing.assert_allclose(T @ invert(T), np.broadcast_to(np.eye(4), T.shape), atol=1e-12)
    pts = np.random.default_rng(1).normal(size=(7, 3))
    np.testing.assert_allclose(apply(invert(T[0]), apply(T[0], pts)), pts, atol=1e-12)


def test_is_rigid_rejects_bad():
    T = make_transform(rotation_about_z(0.3), [1, 2, 3])
    bad_nan = T.copy()
    bad_nan[0, 0] = np.nan
    bad_scale = T.copy()
    bad_scale[:3, :3] *= 2
    mirror = T.copy()
    mirror[:3, 0] *= -1
    assert is_rigid(np.stack([T, bad_nan, bad_scale, mirror])).tolist() == [True, False, False, False]


def test_look_at_opencv():
    T = look_at([1.0, 0.0, 0.5], [0.0, 0.0, 0.5])
    assert is_rigid(T)
    target_cam = apply(invert(T), np.array([[0.0, 0.0, 0.5]]))[0]
    np.testing.assert_allclose(target_cam, [0, 0, 1.0], atol=1e-12)
    up_cam = (invert(T)[:3, :3] @ np.array([0, 0, 1.0]))
    assert up_cam[1] < -0.99  # world up is image up (-y)


def test_matrix_to_quat_matches_scipy():
    from fgcore.transforms import matrix_to_quat

    for R in Rotation.random(50, random_state=1):
        q = matrix_to_quat(R.as_matrix())
        ref = R.as_quat()
        ref = -ref if ref[3] < 0 else ref
        np.testing.assert_allclose(q, ref, atol=1e-12)


def test_table_plane_in_the_object_frame():
    rng = np.random.default_rng(4)
    R = tf.look_at(np.array([0.3, -0.2, 0.5]), np.zeros(3))[:3, :3]
    T_world_obj = tf.make_transform(R, [0.1, -0.05, 0.02])
    n, d = tf.table_plane(T_world_obj)[:3], tf.table_plane(T_world_obj)[3]
    p_obj = rng.normal(size=(20, 3))
    height = tf.apply(T_world_obj, p_obj)[:, 2]  # height above the world table z = 0
    assert np.allclose(p_obj @ n - d, height) and np.isclose(np.linalg.norm(n), 1)
    assert np.allclose(tf.table_plane(np.eye(4)), [0, 0, 1, 0])
