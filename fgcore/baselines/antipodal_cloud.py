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

    table_n = np.asarray(table_normal, dtype=np.float64)
    boxes_pts = gripper.box_surface_points(gripper.MAX_WIDTH)
    keep_T, keep_w, keep_s = [], [], []
    for i in np.flatnonzero(~_surely_rejected(pts, T0, cfg)):
        kept = _candidate(i, T0, pts, normals, tree, table_point, table_n, boxes_pts, cfg)
        if kept is not None:
            keep_T.append(kept[0])
            keep_w.append(kept[1])
            keep_s.append(kept[2])
    if not keep_T:
        return np.zeros((0, 4, 4)), np.zeros(0), np.zeros(0)
    T, w, s = np.stack(keep_T), np.array(keep_w), np.array(keep_s)
    order = np.argsort(-s, kind="stable")
    return T[order], w[order], s[order]


BALL_RADIUS = 0.13
"""Cloud points within this distance (m) of a candidate's contact-depth centre are tested against it."""
_EPS = 1e-9
"""Margin (m) by which ``_surely_rejected`` must clear each bound of the exact test (its float
rounding differs from ``_candidate``'s by ~1e-17 m)."""


def _candidate(i: int, T0: np.ndarray, pts: np.ndarray, normals: np.ndarray, tree: cKDTree, table_point: np.ndarray,
               table_n: np.ndarray, boxes_pts: np.ndarray, cfg: AntipodalCloudConfig):
    """Candidate ``i`` of the (M, 4, 4) fully open poses ``T0``, tested exactly -> (pose (4, 4)
    re-centred on its closing region, width, score), or None where it is dropped."""
    R, t = T0[i, :3, :3], T0[i, :3, 3]
    local_idx = tree.query_ball_point(t + gripper.CONTACT_DEPTH * R[:, 2], BALL_RADIUS)
    if len(local_idx) < cfg.min_points_between:
        return None
    q = (pts[local_idx] - t) @ R  # cloud in the gripper frame
    between = (
        (np.abs(q[:, 1]) <= cfg.finger_half_thickness)
        & (q[:, 2] >= gripper.FINGER_ROOT_Z)
        & (q[:, 2] <= gripper.FINGERTIP_Z)
        & (np.abs(q[:, 0]) <= 0.5 * gripper.MAX_WIDTH)
    )
    if between.sum() < cfg.min_points_between:
        return None
    lo, hi = q[between, 0].min(), q[between, 0].max()
    width = hi - lo + 2 * cfg.clearance
    if width > gripper.MAX_WIDTH:
        return None
    # re-centre the gripper on the closing region, then check collisions at this opening
    shift = 0.5 * (lo + hi)
    Ti = T0[i].copy()
    Ti[:3, 3] = t + shift * R[:, 0]
    qi = q - [shift, 0.0, 0.0]
    if _collides(qi, width, 0.5 * cfg.clearance):
        return None
    hand_world = boxes_pts @ R.T + Ti[:3, 3]
    if (np.dot(hand_world - table_point, table_n) < cfg.table_margin).any():
        return None
    ends = np.array([np.argmin(np.where(between, q[:, 0], np.inf)), np.argmax(np.where(between, q[:, 0], -np.inf))])
    ln = normals[np.asarray(local_idx)[ends]]
    score = 0.5 * (max(0.0, -ln[0] @ R[:, 0]) + max(0.0, ln[1] @ R[:, 0]))
    return Ti, width, score


def _surely_rejected(pts: np.ndarray, T0: np.ndarray, cfg: AntipodalCloudConfig, n_probe: int = 1024, chunk: int = 128) -> np.ndarray:
    """(M,) bool: candidates that ``_candidate`` certainly drops, decided for a chunk of candidates
    at a time from a fixed stride of at most ~``n_probe`` of the (N, 3) cloud points.

    Three of ``_candidate``'s tests, on points that are inside its ball by ``_EPS``: (1) a point in
    the palm's box grown by the clearance for every re-centring the exact test can choose (the
    shift along x is within +-max_width / 2), so the palm collides whatever the closing region;
    (2) points of the closing region (inside it by ``_EPS``) that span more than the hand's
    stroke, so the exact region, which holds them, is wider still; (3) a point in the left
    finger's box for every left end the exact region can have. Every bound is moved by
    ``_EPS`` against the candidate (the two computations round differently by ~1e-17 m), so a
    marked candidate is one the exact test drops: the kept candidates, and the output, are those
    of testing every candidate in turn (``tests/baselines/test_antipodal_cloud.py``). Most of a
    partial cloud's 4,000 candidates are marked (palm in the cloud, region too wide, left finger
    in the cloud), which leaves the per-candidate test to the rest.
    """
    e, e2 = _EPS, 1e-15  # e2: on squared distances (~0.017 m^2, rounding ~1e-17)
    r2 = BALL_RADIUS**2
    half = 0.5 * gripper.MAX_WIDTH
    c = 0.5 * cfg.clearance
    (plo, phi), (llo, lhi), _ = gripper.box_model(0.0)
    th = lhi[0] - llo[0]  # finger thickness
    probe = pts[:: max(1, len(pts) // n_probe)]
    out = np.zeros(len(T0), bool)
    for s in range(0, len(T0), chunk):
        R, t = T0[s : s + chunk, :3, :3], T0[s : s + chunk, :3, 3]
        q = np.matmul(probe[None] - t[:, None], R)  # (C, P, 3) gripper frame
        x, y, z = q[..., 0], q[..., 1], q[..., 2]
        ball = x**2 + y**2 + (z - gripper.CONTACT_DEPTH) ** 2 < r2 - e2
        palm = (ball & (np.abs(x) <= phi[0] + c - half - e) & (y >= plo[1] - c + e) & (y <= phi[1] + c - e)
                & (z >= plo[2] - c + e) & (z <= phi[2] + c - e)).any(axis=1)
        region = (ball & (np.abs(y) <= cfg.finger_half_thickness - e) & (z >= gripper.FINGER_ROOT_Z + e)
                  & (z <= gripper.FINGERTIP_Z - e) & (np.abs(x) <= half - e))
        lo = np.where(region, x, np.inf).min(axis=1)
        hi = np.where(region, x, -np.inf).max(axis=1)
        with np.errstate(invalid="ignore"):  # an empty region: -inf - inf
            wide = hi - lo + 2 * cfg.clearance > gripper.MAX_WIDTH + e
        # (3) the left finger: the exact region's min x lies in [-max_width / 2, lo] (lo: these
        # points'), so its box always covers x in [lo - clearance - thickness - c, -max_width / 2 - clearance + c]
        a = lo - cfg.clearance - th - c
        b = -half - cfg.clearance + c
        left = (ball & (x >= a[:, None] + e) & (x <= b - e) & (y >= llo[1] - c + e) & (y <= lhi[1] + c - e)
                & (z >= llo[2] - c + e) & (z <= lhi[2] + c - e)).any(axis=1)
        out[s : s + chunk] = palm | wide | left
    return out


def _collides(q: np.ndarray, width: float, clearance: float) -> bool:
    """Whether gripper-frame cloud points ``q`` (K, 3) fall inside the hand or finger boxes."""
    for lo, hi in gripper.box_model(width):
        inside = np.all((q >= lo - clearance) & (q <= hi + clearance), axis=1)
        if inside.any():
            return True
    return False
