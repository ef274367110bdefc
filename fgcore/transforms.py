"""Rigid and similarity transforms on numpy arrays.

Convention: ``T_a_b`` is a (4, 4) float64 that maps points in frame b into frame a,
``x_a = T_a_b @ x_b``. Batches put their dimensions first: (N, 4, 4).
"""

from __future__ import annotations

import numpy as np


def make_transform(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(…, 3, 3) rotation and (…, 3) translation -> (…, 4, 4) homogeneous transform."""
    R = np.asarray(R, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    T = np.zeros(R.shape[:-2] + (4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = t
    T[..., 3, 3] = 1.0
    return T


def invert(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid (…, 4, 4) transform, using R^T (no general matrix inverse)."""
    T = np.asarray(T, dtype=np.float64)
    R = T[..., :3, :3]
    Rt = np.swapaxes(R, -1, -2)
    return make_transform(Rt, -np.einsum("...ij,...j->...i", Rt, T[..., :3, 3]))


def apply(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Map (N, 3) points by one (4, 4) transform -> (N, 3), same dtype as ``points``."""
    T = np.asarray(T, dtype=np.float64)
    pts = np.asarray(points)
    out = pts.astype(np.float64) @ T[:3, :3].T + T[:3, 3]
    return out.astype(pts.dtype if np.issubdtype(pts.dtype, np.floating) else np.float64)


def rotate(T: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    """Rotate (N, 3) direction vectors by the rotation part of a (4, 4) transform."""
    return np.asarray(vectors, dtype=np.float64) @ np.asarray(T, dtype=np.float64)[:3, :3].T


def is_rigid(T: np.ndarray, atol: float = 1e-4) -> np.ndarray:
    """(…, 4, 4) -> (…,) bool: finite, orthonormal rotation with det +1, last row (0, 0, 0, 1)."""
    T = np.asarray(T, dtype=np.float64)
    finite = np.isfinite(T).all(axis=(-1, -2))
    Tf = np.where(np.isfinite(T), T, 0.0)
    R = Tf[..., :3, :3]
    eye = np.eye(3)
    ortho = np.abs(np.swapaxes(R, -1, -2) @ R - eye).max(axis=(-1, -2)) < atol
    det = np.abs(np.linalg.det(R) - 1.0) < atol
    row = np.abs(Tf[..., 3, :] - np.array([0, 0, 0, 1.0])).max(axis=-1) < atol
    return finite & ortho & det & row


def rotation_about_z(angle: float | np.ndarray) -> np.ndarray:
    """(…,) angles in radians -> (…, 3, 3) rotations about +z."""
    a = np.asarray(angle, dtype=np.float64)
    c, s = np.cos(a), np.sin(a)
    R = np.zeros(a.shape + (3, 3))
    R[..., 0, 0], R[..., 0, 1] = c, -s
    R[..., 1, 0], R[..., 1, 1] = s, c
    R[..., 2, 2] = 1.0
    return R


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray = (0.0, 0.0, 1.0)) -> np.ndarray:
    """T_world_cam for an OpenCV camera (x right, y down, z forward) at ``eye`` looking at ``target``."""
    eye = np.asarray(eye, dtype=np.float64)
    z = np.asarray(target, dtype=np.float64) - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, dtype=np.float64))
    if np.linalg.norm(x) < 1e-9:
        x = np.cross(z, np.array([1.0, 0.0, 0.0]))
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return make_transform(np.stack([x, y, z], axis=1), eye)


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """(3, 3) rotation -> (4,) unit quaternion (x, y, z, w) with w >= 0 (Shepperd's method)."""
    R = np.asarray(R, dtype=np.float64)
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0:
        s = 2.0 * np.sqrt(1.0 + tr)
        q = [(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, 0.25 * s]
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = [0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s, (R[2, 1] - R[1, 2]) / s]
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = [(R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s, (R[0, 2] - R[2, 0]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = [(R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s, (R[1, 0] - R[0, 1]) / s]
    q = np.asarray(q)
    q /= np.linalg.norm(q)
    return -q if q[3] < 0 else q


def table_plane(T_world_obj: np.ndarray) -> np.ndarray:
    """(4,) [n, d] of the world's table top z = 0 in the object frame: a point p (object frame) is
    above the table where n . p >= d (n unit, pointing up)."""
    T = np.asarray(T_world_obj, np.float64)
    n = T[:3, :3].T @ np.array([0.0, 0.0, 1.0])  # world +z in the object frame
    p0 = -(T[:3, :3].T @ T[:3, 3])  # the world origin (on the table) in the object frame
    return np.concatenate([n, [float(n @ p0)]])

