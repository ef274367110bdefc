"""The Franka ("panda") parallel-jaw gripper in the ACRONYM / Contact-GraspNet convention.

Gripper frame (``T_obj_gripper`` maps gripper points into the object frame):
origin at the hand base, +z the approach direction, fingers close along +-x, +y = z x x.
For opening ``w`` the finger contact centres are at (-w/2, 0, d) ("left", the contact point
``p`` of the NSGF) and (+w/2, 0, d) ("right", ``p' = p + w b``) with d = ``CONTACT_DEPTH``.
So the NSGF triple maps to the gripper axes as: baseline b = +x, tangential t = +y,
approach a = +z, and b = t x a.
"""

from __future__ import annotations

import numpy as np

MAX_WIDTH = 0.08
"""Maximum finger opening (m)."""
CONTACT_DEPTH = 0.1034
"""z of the finger contact centres in the gripper frame (m)."""
FINGERTIP_Z = 0.112
"""z of the fingertips (m)."""
HAND_DEPTH = 0.066
"""The hand body spans z in [0, HAND_DEPTH] (m)."""

CONTROL_POINTS = np.array(
    [
        [0.0, 0.0, 0.0],
        [0.05269, 0.0, 0.07527],
        [-0.05269, 0.0, 0.07527],
        [0.05269, 0.0, 0.10527],
        [-0.05269, 0.0, 0.10527],
    ]
)
"""(5, 3) Contact-GraspNet control points in the gripper frame, for rotation losses/distances."""

ROLL_180 = np.diag([-1.0, -1.0, 1.0, 1.0])
"""T_gripper_gripper' of a 180-degree roll about +z: the same physical grasp."""


def grasp_pose(contact: np.ndarray, approach: np.ndarray, baseline: np.ndarray, width: np.ndarray) -> np.ndarray:
    """Gripper poses from the left contact point, approach, baseline and opening.

    Parameters
    ----------
    contact : (N, 3) left contact points p in the object frame.
    approach : (N, 3) approach directions a (need not be unit or exactly orthogonal to b).
    baseline : (N, 3) baseline directions b, from p towards the right contact.
    width : (N,) openings w (m).

    Returns
    -------
    (N, 4, 4) float64 ``T_obj_gripper``; b is kept exactly and a is orthogonalised against it.
    """
    p = np.asarray(contact, dtype=np.float64).reshape(-1, 3)
    b = _unit(np.asarray(baseline, dtype=np.float64).reshape(-1, 3))
    a = np.asarray(approach, dtype=np.float64).reshape(-1, 3)
    a = _unit(a - np.sum(a * b, axis=1, keepdims=True) * b)
    t = np.cross(a, b)
    w = np.asarray(width, dtype=np.float64).reshape(-1)
    T = np.zeros((len(p), 4, 4))
    T[:, :3, 0], T[:, :3, 1], T[:, :3, 2] = b, t, a
    T[:, :3, 3] = p + 0.5 * w[:, None] * b - CONTACT_DEPTH * a
    T[:, 3, 3] = 1.0
    return T


def contacts(T_obj_gripper: np.ndarray, width: np.ndarray) -> np.ndarray:
    """(N, 4, 4) poses and (N,) openings -> (N, 2, 3) left and right contact points."""
    T = np.asarray(T_obj_gripper, dtype=np.float64).reshape(-1, 4, 4)
    w = np.asarray(width, dtype=np.float64).reshape(-1)
    centre = T[:, :3, 3] + CONTACT_DEPTH * T[:, :3, 2]
    half = 0.5 * w[:, None] * T[:, :3, 0]
    return np.stack([centre - half, centre + half], axis=1)


def control_points(T_obj_gripper: np.ndarray, symmetric: bool = False) -> np.ndarray:
    """(N, 4, 4) poses -> (N, 5, 3) control points in the object frame (swapped fingers if symmetric)."""
    pts = CONTROL_POINTS.copy()
    if symmetric:
        pts[:, 0] *= -1.0
    T = np.asarray(T_obj_gripper, dtype=np.float64).reshape(-1, 4, 4)
    return np.einsum("nij,kj->nki", T[:, :3, :3], pts) + T[:, None, :3, 3]


def grasp_distance(T_a: np.ndarray, T_b: np.ndarray) -> np.ndarray:
    """Symmetry-aware control-point distance (m) between (N, 4, 4) pose pairs -> (N,)."""
    ca = control_points(T_a)
    d0 = np.linalg.norm(ca - control_points(T_b), axis=-1).mean(axis=1)
    d1 = np.linalg.norm(ca - control_points(T_b, symmetric=True), axis=-1).mean(axis=1)
    return np.minimum(d0, d1)


def box_model(width: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """Axis-aligned boxes (lo, hi) in the gripper frame approximating the hand at opening ``width``.

    Three boxes: the hand body and the two fingers (inner faces at x = +-width/2). A fast
    stand-in for the meshes in collision checks against an occupancy or signed distance.
    """
    half = 0.5 * float(width)
    return [
        (np.array([-0.1025, -0.0310, 0.0]), np.array([0.1025, 0.0310, HAND_DEPTH])),
        (np.array([-half - 0.0200, -0.0100, 0.0584]), np.array([-half, 0.0100, FINGERTIP_Z])),
        (np.array([half, -0.0100, 0.0584]), np.array([half + 0.0200, 0.0100, FINGERTIP_Z])),
    ]


def box_surface_points(width: float, spacing: float = 0.006) -> np.ndarray:
    """(M, 3) points on the faces of ``box_model(width)`` at about ``spacing`` m, gripper frame."""
    out = []
    for lo, hi in box_model(width):
        axes = [np.linspace(lo[i], hi[i], max(2, int(np.ceil((hi[i] - lo[i]) / spacing)) + 1)) for i in range(3)]
        g = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        on_face = np.zeros(len(g), dtype=bool)
        for i in range(3):
            on_face |= np.isclose(g[:, i], lo[i]) | np.isclose(g[:, i], hi[i])
        out.append(g[on_face])
    return np.concatenate(out, axis=0)


def box_points_with_sides(spacing: float = 0.006) -> tuple[np.ndarray, np.ndarray]:
    """Box-model surface points at opening 0 and their finger side: (M, 3) points, (M,) side.

    side is 0 for the hand body, -1 / +1 for the left / right finger, so the points at opening w
    are ``points + side * w / 2 * e_x`` (the finger boxes translate with the opening): one point
    set serves a whole batch of grasps with different openings.
    """
    p0 = box_surface_points(0.0, spacing)
    p1 = box_surface_points(MAX_WIDTH, spacing)
    side = np.round((p1[:, 0] - p0[:, 0]) / (0.5 * MAX_WIDTH)).astype(np.float64)
    return p0, side


def points_in_hand(T_frame_gripper: np.ndarray, width: np.ndarray, points: np.ndarray, tolerance: float = 0.0,
                   chunk: int = 64) -> np.ndarray:
    """(N,) bool: some of the (P, 3) ``points`` (same frame as the poses) lie inside the box model
    of the (N, 4, 4) grasps at their (N,) openings, each box shrunk by ``tolerance`` (m) per side.

    With points sampled on an object's surface this catches walls thinner than any sampling of
    the gripper (a wall crossing a finger puts surface points inside it); ``tolerance`` lets a
    grasp touch the object that deep, as the simulator's penetration tolerance does.
    """
    import torch

    T = torch.as_tensor(np.asarray(T_frame_gripper, np.float64).reshape(-1, 4, 4), dtype=torch.float32)
    half = torch.as_tensor(0.5 * np.clip(np.asarray(width, np.float64).reshape(-1), 0.0, MAX_WIDTH), dtype=torch.float32)
    P = torch.as_tensor(np.asarray(points, np.float64).reshape(-1, 3), dtype=torch.float32)
    boxes = box_model(0.0)
    sides = [float(np.round((b1[0][0] - b0[0][0]) / (0.5 * MAX_WIDTH))) for b0, b1 in zip(boxes, box_model(MAX_WIDTH))]
    out = np.zeros(len(T), bool)
    with torch.no_grad():
        for s in range(0, len(T), chunk):
            R, t = T[s : s + chunk, :3, :3], T[s : s + chunk, :3, 3]
            q = torch.einsum("nji,npj->npi", R, P[None] - t[:, None])  # (n, P, 3) gripper frame
            hit = torch.zeros(len(R), dtype=torch.bool)
            for (lo, hi), side in zip(boxes, sides):  # side: -1 / +1 fingers move with the opening
                shift = torch.zeros(len(R), 1, 3)
                shift[:, 0, 0] = side * half[s : s + chunk]
                lo_t = torch.as_tensor(lo + tolerance, dtype=torch.float32) + shift
                hi_t = torch.as_tensor(hi - tolerance, dtype=torch.float32) + shift
                hit |= ((q > lo_t) & (q < hi_t)).all(dim=2).any(dim=1)
            out[s : s + chunk] = hit.numpy()
    return out


def box_points_at(T_frame_gripper: np.ndarray, width: np.ndarray, spacing: float = 0.006) -> np.ndarray:
    """(N, 4, 4) poses and (N,) openings -> (N, M, 3) box-model surface points in that frame."""
    T = np.asarray(T_frame_gripper, dtype=np.float64).reshape(-1, 4, 4)
    w = np.clip(np.asarray(width, dtype=np.float64).reshape(-1), 0.0, MAX_WIDTH)
    p0, side = box_points_with_sides(spacing)
    local = p0[None] + (side[None, :] * 0.5 * w[:, None])[..., None] * np.array([1.0, 0.0, 0.0])
    return np.einsum("nij,nmj->nmi", T[:, :3, :3], local) + T[:, None, :3, 3]


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(n, 1e-12)
