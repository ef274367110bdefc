"""Pose losses and errors: symmetry awareness, Gram-Schmidt rotations, a short real training."""

from __future__ import annotations

import numpy as np
import torch

from fgcore import transforms as tf
from fgcore.dataset import procedural
from fgcore.geometry import pose as gp
from fgcore.geometry import synth


def _rand_R(rng, n):
    return torch.tensor(gp.random_rotations(rng, n, 180.0), dtype=torch.float64)


def _rz(theta):
    return torch.tensor(tf.rotation_about_z(theta), dtype=torch.float64)


def test_bowl_loss_invariant_to_rotation_about_up_axis_mug_not():
    rng = np.random.default_rng(0)
    R, R_true = _rand_R(rng, 8), _rand_R(rng, 8)
    t, t_true = torch.randn(8, 3, dtype=torch.float64), torch.randn(8, 3, dtype=torch.float64)
    s, s_true, r = torch.rand(8, dtype=torch.float64) + 0.1, torch.rand(8, dtype=torch.float64) + 0.1, torch.ones(8, dtype=torch.float64)
    spun = R_true @ _rz(np.array(rng.uniform(0, 2 * np.pi, 8)))
    l0 = gp.pose_loss(R, t, s, R_true, t_true, s_true, r, symmetric=True)
    l1 = gp.pose_loss(R, t, s, spun, t_true, s_true, r, symmetric=True)
    assert torch.allclose(l0, l1)
    m0 = gp.pose_loss(R, t, s, R_true, t_true, s_true, r, symmetric=False)
    m1 = gp.pose_loss(R, t, s, spun, t_true, s_true, r, symmetric=False)
    assert not torch.allclose(m0, m1)
    assert float(gp.pose_loss(R_true, t_true, s_true, R_true, t_true, s_true, r, False)) < 1e-12


def test_rotation_error_symmetry():
    rng = np.random.default_rng(1)
    R = gp.random_rotations(rng, 5, 180)
    spun = R @ tf.rotation_about_z(rng.uniform(0.3, 3.0, 5))
    assert np.allclose(gp.rotation_error_deg(spun, R, True), 0, atol=1e-5)
    assert np.all(gp.rotation_error_deg(spun, R, False) > 10)
    tilt = R @ gp.random_rotations(np.random.default_rng(2), 1, 0)[0]  # identity
    assert np.allclose(gp.rotation_error_deg(tilt, R, False), 0, atol=1e-5)
    Rx = np.array([[1, 0, 0], [0, np.cos(0.2), -np.sin(0.2)], [0, np.sin(0.2), np.cos(0.2)]])
    assert np.allclose(gp.rotation_error_deg(R @ Rx, R, True), np.degrees(0.2))


def test_rot6d_is_orthonormal_and_recovers_columns():
    z, x = torch.randn(16, 3), torch.randn(16, 3)
    R = gp.rot6d_to_matrix(z, x)
    eye = torch.eye(3).expand(16, 3, 3)
    assert torch.allclose(R.transpose(1, 2) @ R, eye, atol=1e-5)
    assert torch.allclose(torch.det(R), torch.ones(16), atol=1e-5)
    assert torch.allclose(R[:, :, 2], torch.nn.functional.normalize(z, dim=1), atol=1e-6)


def test_short_training_learns_the_up_axis():
    """A few hundred steps on rendered bottles already beat the trivial up-axis guess."""
    torch.set_num_threads(1)
    rng = np.random.default_rng(0)
    meshes = [procedural.generate("bottle", rng).mesh for _ in range(3)]
    samples = []
    for m in meshes:
        for _ in range(6):
            v = synth.render_table_view(m, rng, width=96, height=72)
            samples.append({"cloud": v.partial_cloud().astype(np.float32), "T_cam_obj": v.T_cam_obj, "scale": float(np.linalg.norm(m.extents))})
    model = gp.train_pose_net(samples, True, seed=0, iterations=150, batch_size=16, n_points=128, width=32, lr=3e-3)
    err = gp.evaluate_pose(model, samples, True, n_points=128)
    T, s = gp.estimate_pose(model, samples[0]["cloud"], 128)
    assert tf.is_rigid(T) and s > 0
    # the camera's -y axis vs the true up axis varies 20-60 deg over these views
    assert np.median(err.rot_deg) < 15, err.summary()
    assert np.median(err.scale_pct) < 30
