"""Completion targets and network shapes."""

from __future__ import annotations

import numpy as np
import torch
import trimesh

from fgcore import transforms as tf
from fgcore.dataset import procedural
from fgcore.geometry import completion as comp
from fgcore.geometry.metrics import occupancy_of_mesh
from fgcore.geometry.tsdf import voxel_centres


def test_target_occupancy_matches_mesh_and_follows_the_pose():
    m = procedural.generate("mug", np.random.default_rng(0)).mesh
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
    net = comp.CompletionNet(4, out_resolution=24)
    logits, feat = net(torch.zeros(2, 2, 16, 16, 16))
    assert logits.shape == (2, 1, 16, 16, 16) and feat.shape == (2, comp.FEATURES, 16, 16, 16)
    assert net.decode(feat, torch.zeros(2, 7, 3)).shape == (2, 7)
    prob, f = comp.complete(net, np.zeros((2, 16, 16, 16), np.float32))
    assert prob.shape == (24, 24, 24) and f.shape == (16, 16, 16, 16) and np.all((prob >= 0) & (prob <= 1))


def test_object_points_labels_are_exact_and_near_the_surface():
    # known answer: a sphere of radius 0.04 m; labels agree with |p| < r away from the facets
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=0.04)
    s = float(np.linalg.norm(sphere.extents))
    pts, inside = comp.object_points(sphere, s, np.random.default_rng(0), n_near=3000, n_uniform=1000)
    assert pts.shape == (4000, 3) and inside.dtype == np.uint8
    r = np.linalg.norm(pts * s, axis=1)
    clear = np.abs(r - 0.04) > 2e-4  # the icosphere's facets lie within 0.1 mm of the sphere
    assert clear.sum() > 3500 and np.array_equal(inside[clear].astype(bool), r[clear] < 0.04)
    assert np.abs(pts[3000:]).max() <= 0.5
    # on a thin-walled mug the near-surface points straddle the walls
    m = procedural.generate("mug", np.random.default_rng(1)).mesh
    _, inside_m = comp.object_points(m, float(np.linalg.norm(m.extents)), np.random.default_rng(0), n_near=3000, n_uniform=1000)
    assert 0.2 < inside_m[:3000].mean() < 0.8


def test_pose_affine_round_trip_and_agrees_with_target_occupancy():
    rng = np.random.default_rng(2)
    T_true = tf.make_transform(tf.rotation_about_z(0.3), [0.1, 0.0, 0.5])
    T_est = tf.make_transform(tf.rotation_about_z(-0.2), [0.12, 0.01, 0.49])
    A = comp.pose_to_true_affine(0.2, T_true, T_est, 0.22)
    x = rng.uniform(-0.5, 0.5, (50, 3))
    x_true = x @ A[:, :3].T + A[:, 3]
    # the same point in the camera, through either pose
    assert np.allclose(tf.apply(T_est, x * 0.22), tf.apply(T_true, x_true * 0.2), atol=1e-5)
    assert np.allclose(comp.true_to_pose(x_true, A), x, atol=1e-5)


def test_decoder_learns_a_thin_shell_below_the_voxel_size():
    """A hollow sphere with a wall of 1/6 voxel, fed its distance field: the decoder puts occupancy
    inside the wall and none away from it (a voxel grid at this resolution has no voxel centre in it)."""
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.4)
    inner = trimesh.creation.icosphere(subdivisions=3, radius=0.39)
    shell = trimesh.util.concatenate([sphere, trimesh.Trimesh(inner.vertices, inner.faces[:, ::-1])])
    rng = np.random.default_rng(0)
    pts, inside = comp.object_points(shell, 1.0, rng, n_near=4000, n_uniform=1000, sigma=0.01)
    R = 16
    c = np.linalg.norm(voxel_centres(R), axis=-1)
    X = np.zeros((2, 2, R, R, R), np.float16)
    X[:, 0] = np.clip((c - 0.395) * R / 3, -1, 1)
    X[:, 1] = 1
    Y = np.zeros((2, R, R, R), np.uint8)
    aff = np.stack([comp.pose_to_true_affine(1.0, np.eye(4), np.eye(4), 1.0)] * 2)
    torch.set_num_threads(1)
    net = comp.train_completion_net(X, Y, seed=0, iterations=400, batch_size=2, channels=4, lr=1e-2, flip=False,
                                    points=([pts], [inside], np.array([0, 0]), aff), out_resolution=R, query_points=1024)
    d = np.linalg.norm(pts, axis=1)
    band = (np.abs(d - 0.395) < 0.004)  # points inside the wall
    with torch.no_grad():
        _, feat = net(torch.from_numpy(X[:1].astype(np.float32)))
        p = torch.sigmoid(net.decode(feat, torch.from_numpy(pts)[None]))[0].numpy()
    assert band.sum() > 50 and p[band].mean() > 0.5 and p[np.abs(d - 0.395) > 0.03].mean() < 0.2


def test_training_reduces_loss_on_a_fixed_volume():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(4, 2, 16, 16, 16)).astype(np.float16)
    Y = (rng.random((4, 16, 16, 16)) < 0.2).astype(np.uint8)
    Y[:, 4:12, 4:12, 4:12] = 1
    torch.set_num_threads(1)
    net = comp.train_completion_net(X, Y, seed=0, iterations=40, batch_size=4, channels=4, lr=5e-3, flip=False)
    with torch.no_grad():  # the voxel head (no decoder points given)
        prob = torch.sigmoid(net(torch.from_numpy(X.astype(np.float32)))[0][:, 0]).numpy()
    iou = np.mean([comp.voxel_iou(p, y) for p, y in zip(prob, Y)])
    assert iou > 0.3
