"""Completion targets and network shapes."""

from __future__ import annotations

import numpy as np
import torch

from fgcore import transforms as tf
from fgcore.geometry import completion as comp
from fgcore.geometry import synth
from fgcore.geometry.metrics import occupancy_of_mesh
from fgcore.geometry.tsdf import voxel_centres


def test_target_occupancy_matches_mesh_and_follows_the_pose():
    m = synth.procedural_shape("mug", np.random.default_rng(0))
    s = float(np.linalg.norm(m.extents))
    fine = comp.fine_occupancy(m, s, 64)
    T = tf.make_transform(tf.rotation_about_z(0.3), [0.1, 0.0, 0.5])
    pts = voxel_centres(32).reshape(-1, 3) * s
    y = comp.target_occupancy(fine, s, T, T, s, 32, 0.25, 2).reshape(-1) > 0.5
    o = occupancy_of_mesh(m, pts)
    assert (y | ~o).mean() > 0.995  # every occupied centre is a target (targets keep thin walls)
    assert 1.0 < y.sum() / o.sum() < 2.0
    T2 = tf.make_transform(tf.rotation_about_z(-0.4), [0.11, 0.0, 0.5])  # a wrong pose estimate
    y2 = comp.target_occupancy(fine, s, T, T2, s * 1.1, 32, 0.25, 2).reshape(-1) > 0.5
    o2 = occupancy_of_mesh(m, tf.apply(tf.invert(T) @ T2, pts * 1.1))
    assert (y2 | ~o2).mean() > 0.995 and (y2 != y).mean() > 0.01


def test_network_shapes_and_feature_channels():
    net = comp.CompletionNet(4)
    logits, feat = net(torch.zeros(2, 2, 16, 16, 16))
    assert logits.shape == (2, 1, 16, 16, 16) and feat.shape == (2, comp.FEATURES, 16, 16, 16)
    prob, f = comp.complete(net, np.zeros((2, 16, 16, 16), np.float32))
    assert prob.shape == (16, 16, 16) and f.shape == (16, 16, 16, 16) and np.all((prob >= 0) & (prob <= 1))


def test_training_reduces_loss_on_a_fixed_volume():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(4, 2, 16, 16, 16)).astype(np.float16)
    Y = (rng.random((4, 16, 16, 16)) < 0.2).astype(np.uint8)
    Y[:, 4:12, 4:12, 4:12] = 1
    torch.set_num_threads(1)
    net = comp.train_completion_net(X, Y, seed=0, iterations=40, batch_size=4, channels=4, lr=5e-3, flip=False)
    iou = np.mean([comp.voxel_iou(comp.complete(net, x.astype(np.float32))[0], y) for x, y in zip(X, Y)])
    assert iou > 0.3
