"""TSDF of a known sphere, seen by one camera."""

from __future__ import annotations

import numpy as np

from fgcore import transforms as tf
from fgcore.geometry.tsdf import fuse, tsdf_volume, voxel_centres

R = 32


def _setup(view, mesh):
    s = float(np.linalg.norm(mesh.extents))
    vol = tsdf_volume(view.depth, view.mask, view.K, view.T_cam_obj, s, R, 3.0)
    pts = voxel_centres(R).reshape(-1, 3) * s  # metric canonical = sphere centred at 0
    return vol, pts, s


def _ray_sphere_depth(cam_o: np.ndarray, p: np.ndarray, radius: float, T_cam_obj: np.ndarray):
    """Camera z of the first sphere hit on the ray camera -> p (NaN: miss), of p, and cos of incidence."""
    d = p - cam_o
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    b = d @ cam_o
    disc = b ** 2 - cam_o @ cam_o + radius ** 2
    t = -b - np.sqrt(np.where(disc > 0, disc, np.nan))
    hit = cam_o + t[:, None] * d
    z = lambda x: tf.apply(T_cam_obj, x)[:, 2]  # noqa: E731
    return z(hit), z(p), np.einsum("ij,ij->i", hit / radius, -d)


def test_projective_distance_of_a_sphere(sphere_view, sphere_mesh):
    """Observed voxels within the truncation hold (exact hit depth - voxel depth) / trunc."""
    vol, pts, s = _setup(sphere_view, sphere_mesh)
    value, obs = vol[0].reshape(-1), vol[1].reshape(-1) > 0
    radius, trunc = 0.05, 3.0 * s / R
    cam_o = tf.invert(sphere_view.T_cam_obj)[:3, 3]
    z_hit, z_p, cos = _ray_sphere_depth(cam_o, pts, radius, sphere_view.T_cam_obj)
    sdf = (z_hit - z_p) / trunc
    sel = obs & np.isfinite(z_hit) & (cos > 0.7) & (np.abs(sdf) < 0.95)
    assert sel.sum() > 50
    # nearest-pixel depth: error from pixel quantisation only (well under a voxel)
    assert np.abs(value[sel] - sdf[sel]).max() * trunc < 0.3 * s / R
    dist = np.linalg.norm(pts, axis=1) - radius
    outside, inside = obs & (dist > 0.7 * s / R), obs & (dist < -0.7 * s / R)
    assert outside.sum() > 100 and inside.sum() > 5
    assert np.all(value[outside] > 0) and np.all(value[inside] < 0)


def test_unobserved_behind_and_free_around(sphere_view, sphere_mesh):
    vol, pts, s = _setup(sphere_view, sphere_mesh)
    value, obs = vol[0].reshape(-1), vol[1].reshape(-1) > 0
    cam = tf.invert(sphere_view.T_cam_obj)[:3, 3]
    d = cam / np.linalg.norm(cam)
    back = (np.linalg.norm(pts, axis=1) < 0.045) & (pts @ d < -0.01)  # inside, far side
    assert back.sum() > 10 and not obs[back].any()
    assert np.all(value[~obs] == 0)
    far = np.linalg.norm(pts, axis=1) > 0.07  # clearly outside the sphere
    assert np.all(value[far & obs] > 0.99)
    assert obs[far].mean() > 0.5
    assert np.all(np.abs(value) <= 1)


def test_fuse_keeps_single_and_averages():
    a = np.zeros((2, 4, 4, 4), np.float32)
    b = np.zeros_like(a)
    a[0, 0], a[1, 0] = 0.5, 1
    b[0, :2], b[1, :2] = -0.5, 1
    f = fuse([a, b])
    assert np.allclose(f[0, 0], 0.0) and np.allclose(f[0, 1], -0.5) and np.allclose(f[1, 2:], 0)
    assert np.array_equal(fuse([a]), a)
