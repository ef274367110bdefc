"""TSDF volume of one depth view over the normalised canonical cube [-0.5, 0.5]^3.

Voxel (i, j, k) of a ``res``^3 grid has its centre at ``x_norm = -0.5 + (idx + 0.5) / res`` (axis
order x, y, z: ``volume[c, i, j, k]``). Given a pose (R, t, s) of the object in the camera, the
centre maps to the camera as ``x_cam = T_cam_obj @ (s * x_norm)`` and is projected into the depth
image. The signed distance along the ray is ``d(u, v) - z`` (positive in front of the surface),
truncated at ``trunc_voxels`` voxels and divided by the truncation, so values lie in [-1, 1].

Channel 0 is the TSDF (0 where unobserved), channel 1 is 1 where observed, 0 where not. A voxel is
observed if it projects into the image and either (a) its pixel is outside the object mask (free
space: the object does not cross that ray; value +1), or (b) the pixel has a valid depth and the
voxel is not further than the truncation behind the surface. Voxels behind the surface, on
masked pixels without depth (sensor drop-outs), or outside the image are unobserved.
"""

from __future__ import annotations

import numpy as np

from fgcore import transforms as tf


def voxel_centres(res: int) -> np.ndarray:
    """(res, res, res, 3) float64 voxel centres in the normalised cube, indexed [i, j, k] = (x, y, z)."""
    c = -0.5 + (np.arange(res) + 0.5) / res
    return np.stack(np.meshgrid(c, c, c, indexing="ij"), axis=-1)


def tsdf_volume(depth: np.ndarray, mask: np.ndarray, K: np.ndarray, T_cam_obj: np.ndarray, scale: float,
                res: int = 32, trunc_voxels: float = 3.0) -> np.ndarray:
    """TSDF of a depth view in the normalised canonical cube of a pose.

    Parameters
    ----------
    depth : (H, W) float32 metres, 0 = no return.
    mask : (H, W) bool object mask.
    K : (3, 3) pinhole intrinsics (pixel u at (u - cx) / fx, as in ``View.partial_cloud``).
    T_cam_obj : (4, 4) rigid, metric canonical object frame -> camera.
    scale : float, bbox diagonal s (m); x_canon = s * x_norm.
    res, trunc_voxels : grid resolution and truncation distance in voxels.

    Returns
    -------
    (2, res, res, res) float32: [tsdf in [-1, 1] (0 unobserved), observed flag].
    """
    H, W = depth.shape
    pts = voxel_centres(res).reshape(-1, 3) * float(scale)
    cam = tf.apply(np.asarray(T_cam_obj, float), pts)
    z = cam[:, 2]
    in_front = z > 1e-6
    zs = np.where(in_front, z, 1.0)
    u = np.rint(K[0, 0] * cam[:, 0] / zs + K[0, 2]).astype(np.int64)
    v = np.rint(K[1, 1] * cam[:, 1] / zs + K[1, 2]).astype(np.int64)
    inside = in_front & (u >= 0) & (u < W) & (v >= 0) & (v < H)
    ui, vi = np.where(inside, u, 0), np.where(inside, v, 0)
    d = depth[vi, ui].astype(np.float64)
    m = mask[vi, ui]
    valid_d = m & np.isfinite(d) & (d > 0)
    trunc = trunc_voxels * float(scale) / res
    sdf = np.clip((np.where(valid_d, d, 0.0) - z) / trunc, -1.0, 1.0)
    free = inside & ~m
    surf = inside & valid_d & ((np.where(valid_d, d, 0.0) - z) >= -trunc)
    observed = free | surf
    value = np.where(free, 1.0, np.where(surf, sdf, 0.0))
    out = np.stack([value, observed.astype(np.float64)]).reshape(2, res, res, res)
    return out.astype(np.float32)


def fuse(volumes: list[np.ndarray]) -> np.ndarray:
    """Average several (2, R, R, R) TSDF volumes where observed -> one (2, R, R, R) volume."""
    vols = np.stack(volumes)
    w = vols[:, 1]
    n = w.sum(axis=0)
    value = np.where(n > 0, (vols[:, 0] * w).sum(axis=0) / np.maximum(n, 1), 0.0)
    return np.stack([value, (n > 0).astype(np.float64)]).astype(np.float32)
