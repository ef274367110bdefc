"""Category-agnostic, model-free antipodal grasp sampler on a single partial point cloud.

The baseline (ii) of the evaluation: no shape completion, no learned scorer. For a sampled cloud
point p with outward normal n (estimated from the cloud, oriented towards the camera) the
closing direction is b = -n perturbed inside the friction cone; the approach a is a random
direction orthogonal to b that points away from the camera (the side the robot sees); the
gripper is placed so that the left finger touches p, the width spans the cloud points that lie
between the fingers, and candidates whose hand or fingers contain cloud points or go below the
table are dropped. Candidates are ranked by a non-learned antipodal score: the alignment of the
closing direction with the normals at both extreme points of the closing region.
All inputs and outputs are in one frame (e.g. the camera frame), metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from fgcore import gripper
from fgcore.lazy import lazy

o3d = lazy("open3d")


@dataclass(frozen=True)
class AntipodalCloudConfig:
    """Sampler settings."""

    n_candidates: int = 4000
    """Candidate grasps drawn before filtering."""
    friction_cone_deg: float = 15.0
    """Half-angle of the cone about -n from which the closing direction is drawn."""
    finger_half_thickness: float = 0.01
    """Half-size (m) of the closing region across the fingers (gripper y)."""
    clearance: float = 0.004
    """Cloud points closer than this (m) to the hand or finger boxes count as a collision."""
    min_points_between: int = 5
    """Fewest cloud points inside the closing region for a candidate to be kept."""
    table_margin: float = 0.005
    """Gripper points must stay this far (m) above the table plane."""


def estimate_normals(points: np.ndarray, viewpoint: np.ndarray, k: int = 16) -> np.ndarray:
    """(N, 3) points -> (N, 3) unit normals from local PCA, oriented towards ``viewpoint`` (3,)."""
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points, dtype=np.float64)))
    pcd.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(knn=k))
    pcd.orient_normals_towards_camera_location(np.asarray(viewpoint, dtype=np.float64))
    return np.asarray(pcd.normals)


def _cone(axis: np.ndarray, half_angle: float, rng: np.random.Generator) -> np.ndarray:
    """(N, 3) unit axes -> (N, 3) unit directions uniform in a cone of ``half_angle`` (rad)."""
    n = len(axis)
    cos_t = rng.uniform(np.cos(half_angle), 1.0, n)
    phi = rng.uniform(0, 2 * np.pi, n)
    u = np.cross(axis, np.where(np.abs(axis[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]]))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(axis, u)
    sin_t = np.sqrt(1 - cos_t**2)
    return cos_t[:, None] * axis + sin_t[:, None] * (np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * v)


def sample_antipodal_cloud(
    points: np.ndarray,
    viewpoint: np.ndarray,
    table_point: np.ndarray,
    table_normal: np.ndarray,
    cfg: AntipodalCloudConfig,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Antipodal candidates on a partial cloud.

    Parameters
    ----------
    points : (N, 3) object points; viewpoint : (3,) camera centre in the same frame.
    table_point, table_normal : (3,) a point on the table plane and its upward unit normal.

    Returns
    -------
    T : (M, 4, 4) gripper poses, width : (M,) openings, score : (M,) antipodal scores in [0, 1]
    (sorted best first).
    """
    pts = np.asarray(points, dtype=np.float64)
    if len(pts) < 20:
        return np.zeros((0, 4, 4)), np.zeros(0), np.zeros(0)
    normals = estimate_normals(pts, viewpoint)
    tree = cKDTree(pts)
    pick = rng.integers(0, len(pts), cfg.n_candidates)
    p, n = pts[pick], normals[pick]
    b = _cone(-n, np.deg2rad(cfg.friction_cone_deg), rng)
    # approach: random in the plane orthogonal to b, flipped to point away from the camera
    r = rng.normal(size=(len(b), 3))
    a = r - np.sum(r * b, axis=1, keepdims=True) * b
    a /= np.maximum(np.linalg.norm(a, axis=1, keepdims=True), 1e-12)
    away = np.sum(a * (p - viewpoint), axis=1) < 0
    a[away] *= -1
    T0 = gripper.grasp_pose(p, a, b, np.full(len(p), gripper.MAX_WIDTH))

    keep_T, keep_w, keep_s = [], [], []
    table_n = np.asarray(table_normal, dtype=np.float64)
    boxes_pts = gripper.box_surface_points(gripper.MAX_WIDTH)
    for i in range(len(T0)):
        R, t = T0[i, :3, :3], T0[i, :3, 3]
        local_idx = tree.query_ball_point(t + gripper.CONTACT_DEPTH * R[:, 2], 0.13)
        if len(local_idx) < cfg.min_points_between:
            continue
        q = (pts[local_idx] - t) @ R  # cloud in the gripper frame
        between = (
            (np.abs(q[:, 1]) <= cfg.finger_half_thickness)
            & (q[:, 2] >= gripper.FINGER_ROOT_Z)
            & (q[:, 2] <= gripper.FINGERTIP_Z)
            & (np.abs(q[:, 0]) <= 0.5 * gripper.MAX_WIDTH)
        )
        if between.sum() < cfg.min_points_between:
            continue
        lo, hi = q[between, 0].min(), q[between, 0].max()
        width = hi - lo + 2 * cfg.clearance
        if width > gripper.MAX_WIDTH:
            continue
        # re-centre the gripper on the closing region, then check collisions at this opening
        shift = 0.5 * (lo + hi)
        Ti = T0[i].copy()
        Ti[:3, 3] = t + shift * R[:, 0]
        qi = q - [shift, 0.0, 0.0]
        if _collides(qi, width, 0.5 * cfg.clearance):
            continue
        hand_world = boxes_pts @ R.T + Ti[:3, 3]
        if (np.dot(hand_world - table_point, table_n) < cfg.table_margin).any():
            continue
        ends = np.array([np.argmin(np.where(between, q[:, 0], np.inf)), np.argmax(np.where(between, q[:, 0], -np.inf))])
        ln = normals[np.asarray(local_idx)[ends]]
        score = 0.5 * (max(0.0, -ln[0] @ R[:, 0]) + max(0.0, ln[1] @ R[:, 0]))
        keep_T.append(Ti)
        keep_w.append(width)
        keep_s.append(score)
    if not keep_T:
        return np.zeros((0, 4, 4)), np.zeros(0), np.zeros(0)
    T, w, s = np.stack(keep_T), np.array(keep_w), np.array(keep_s)
    order = np.argsort(-s, kind="stable")
    return T[order], w[order], s[order]


def _collides(q: np.ndarray, width: float, clearance: float) -> bool:
    """Whether gripper-frame cloud points ``q`` (K, 3) fall inside the hand or finger boxes."""
    for lo, hi in gripper.box_model(width):
        inside = np.all((q >= lo - clearance) & (q <= hi + clearance), axis=1)
        if inside.any():
            return True
    return False
