"""Move grasps from a source object to a target through corresponding sphere primitives.

Paper Sec. III-C: a source grasp g is assigned to primitive j by its left contact and j' by its
right contact; it is translated by the mean primitive offset
``ds = (s_tgt[j] - s_src[j] + s_tgt[j'] - s_src[j']) / 2`` and its baseline is re-aligned with the
antipodal direction given by the target's surface normals at the two moved contacts. With
*outward* normals (ours) the left contact's normal points along -b and the right one along +b, so
the new baseline is ``normalize(n_right - n_left)`` (the paper's n - n' with inward normals).
All frames are the metric canonical frames of source and target (docs/DESIGN.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fgcore import gripper


@dataclass(frozen=True)
class TransferResult:
    """Transferred grasps and the bookkeeping behind them.

    T : (M, 4, 4) target-frame gripper poses; width : (M,) openings (m);
    source_index : (M,) index of the source grasp each came from;
    primitive : (M,) source primitive label of the left contact;
    residual : (M,) larger distance (m) from a moved contact to the target surface;
    dropped : reason -> count for source grasps that could not be transferred.
    """

    T: np.ndarray
    width: np.ndarray
    source_index: np.ndarray
    primitive: np.ndarray
    residual: np.ndarray
    dropped: dict


def nearest_primitive(points: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """(N, 3) points and (S, 3) centres (NaN rows = missing) -> (N,) index of the nearest present centre."""
    present = np.isfinite(centres).all(axis=1)
    if not present.any():
        raise ValueError("no primitive centre is present")
    idx = np.flatnonzero(present)
    d = np.linalg.norm(points[:, None, :] - centres[None, idx, :], axis=-1)
    return idx[np.argmin(d, axis=1)]


def select_per_primitive(
    left_contacts: np.ndarray, centres: np.ndarray, max_per_primitive: int, rng: np.random.Generator
) -> np.ndarray:
    """Approximate a field by its primitives: at most ``max_per_primitive`` grasps per primitive.

    left_contacts : (N, 3) left contacts of valid source grasps; centres : (S, 3) source centres.
    Returns the sorted indices of the chosen grasps (a seeded uniform choice within each primitive).
    """
    labels = nearest_primitive(left_contacts, centres)
    chosen = []
    for j in np.unique(labels):
        members = np.flatnonzero(labels == j)
        k = min(max_per_primitive, len(members))
        chosen.append(rng.choice(members, size=k, replace=False))
    return np.sort(np.concatenate(chosen)) if chosen else np.zeros(0, dtype=int)


def _rotation_between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(N, 3) unit vectors u, v -> (N, 3, 3) minimal rotations with R u = v (Rodrigues)."""
    axis = np.cross(u, v)
    s = np.linalg.norm(axis, axis=1)
    c = np.clip(np.sum(u * v, axis=1), -1.0, 1.0)
    R = np.tile(np.eye(3), (len(u), 1, 1))
    for i in range(len(u)):
        if s[i] < 1e-9:
            if c[i] < 0:  # opposite: rotate pi about any axis orthogonal to u
                o = np.cross(u[i], [1.0, 0, 0]) if abs(u[i][0]) < 0.9 else np.cross(u[i], [0, 1.0, 0])
                o /= np.linalg.norm(o)
                R[i] = 2 * np.outer(o, o) - np.eye(3)
            continue
        k = axis[i] / s[i]
        K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        R[i] = np.eye(3) + s[i] * K + (1 - c[i]) * K @ K
    return R


def transfer_grasps(
    T_src: np.ndarray,
    w_src: np.ndarray,
    centres_src: np.ndarray,
    centres_tgt: np.ndarray,
    closest_fn,
    *,
    exit_fn=None,
    max_contact_shift: float = 0.02,
    min_normal_gap: float = 0.5,
) -> TransferResult:
    """Transfer source grasps to a target by primitive offsets and normal re-alignment.

    Parameters
    ----------
    T_src : (N, 4, 4) source gripper poses; w_src : (N,) their openings.
    centres_src, centres_tgt : (S, 3) primitive centres of source and target (NaN = missing).
    closest_fn : callable (K, 3) points -> ((K, 3) closest target-surface points,
        (K, 3) outward unit normals there), e.g. ``fgcore.nsgf.surface.closest_fn(mesh)``.
    max_contact_shift : drop a grasp whose moved contact is farther than this (m) from the target
        surface (a correspondence that lands in free space).
    min_normal_gap : keep the source baseline when |n_right - n_left| is below this (parallel
        normals give no antipodal direction).
    exit_fn : callable (origins, dirs, near) -> distances to the exit nearest ``near`` (e.g.
        ``fgcore.nsgf.surface.exit_fn(mesh)``). With it the grasp is anchored at the target
        point closest to the moved left contact and its width is where a ray from there along the
        new baseline leaves the solid, at the exit nearest the projected right contact (right for
        a wall that the target's shape made thicker or thinner, and a grasp around a hollow body
        stays around it instead of pinching the near wall); without it the width is the gap
        between the two projected contacts.

    Returns
    -------
    TransferResult; widths are the distance between the two target contacts along the new
    baseline, grasps wider than the gripper are dropped.
    """
    T_src = np.asarray(T_src, dtype=np.float64).reshape(-1, 4, 4)
    w_src = np.asarray(w_src, dtype=np.float64).reshape(-1)
    dropped = {"missing_primitive": 0, "off_surface": 0, "too_wide": 0}
    if len(T_src) == 0:
        return TransferResult(np.zeros((0, 4, 4)), np.zeros(0), np.zeros(0, int), np.zeros(0, int), np.zeros(0), dropped)
    c = gripper.contacts(T_src, w_src)
    j = nearest_primitive(c[:, 0], centres_src)
    jp = nearest_primitive(c[:, 1], centres_src)
    ok = np.isfinite(centres_tgt[j]).all(axis=1) & np.isfinite(centres_tgt[jp]).all(axis=1)
    dropped["missing_primitive"] = int((~ok).sum())
    idx = np.flatnonzero(ok)
    j, jp, c, T = j[ok], jp[ok], c[ok], T_src[ok]
    ds = 0.5 * (centres_tgt[j] - centres_src[j] + centres_tgt[jp] - centres_src[jp])
    moved = c + ds[:, None, :]
    q, n = closest_fn(moved.reshape(-1, 3))
    q, n = q.reshape(-1, 2, 3), n.reshape(-1, 2, 3)
    shift = np.linalg.norm(q - moved, axis=-1).max(axis=1)
    on = shift <= max_contact_shift
    dropped["off_surface"] = int((~on).sum())
    idx, j, T, moved, q, n, shift = idx[on], j[on], T[on], moved[on], q[on], n[on], shift[on]

    b_old = T[:, :3, 0]
    gap = n[:, 1] - n[:, 0]
    gap_norm = np.linalg.norm(gap, axis=1)
    b_new = np.where((gap_norm >= min_normal_gap)[:, None], gap / np.maximum(gap_norm, 1e-12)[:, None], b_old)
    R_align = _rotation_between(b_old, b_new)
    a_new = np.einsum("nij,nj->ni", R_align, T[:, :3, 2])
    if exit_fn is not None:
        eps = 5e-4
        left = q[:, 0]
        reach = np.sum((q[:, 1] - left) * b_new, axis=1)  # the projected right contact along b_new
        width = exit_fn(left + eps * b_new, b_new, reach - eps) + eps
        fits = np.isfinite(width) & (width <= gripper.MAX_WIDTH)
    else:
        centre = moved.mean(axis=1)
        width = np.clip(np.sum((q[:, 1] - q[:, 0]) * b_new, axis=1), 0.0, None)
        fits = width <= gripper.MAX_WIDTH
        left = centre - 0.5 * width[:, None] * b_new
    dropped["too_wide"] = int((~fits).sum())
    T_new = gripper.grasp_pose(left[fits], a_new[fits], b_new[fits], width[fits])
    return TransferResult(T_new, width[fits], idx[fits], j[fits], shift[fits], dropped)
