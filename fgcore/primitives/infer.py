"""Primitive centres of a (completed) shape: labels from the segmentation net, Mean Shift per label.

``primitive_centres(model, points)`` is the interface ``infer_geometry`` and ``transfer`` use.
The centre of primitive j is the centre of the largest Mean Shift cluster (flat kernel) of the
surface points labelled j; labels without points are NaN rows, never invented.

Mean Shift: scikit-learn's ``MeanShift(bandwidth, bin_seeding=True, min_bin_freq=1,
cluster_all=True)`` run on each label's points is the reference (``engine="sklearn"``). It
costs a few ms per call plus one Python-level neighbour query per seed and iteration, i.e.
~1 s or more for the 150-250 labels of one object on this machine, over the 0.3 s budget. The
default ``engine="numpy"`` runs *the same algorithm* for all labels at once on padded arrays:
sklearn's bin seeds per label (or the points themselves when every point has its own bin),
flat-kernel mean updates with neighbours at distance <= bandwidth, stop when a shift is <=
1e-3 * bandwidth or after 300 iterations, duplicate removal in order of decreasing intensity,
nearest-centre assignment. The tests check it against scikit-learn's ``MeanShift``.
"""

from __future__ import annotations

import warnings

import numpy as np

from fgcore.errors import FuncGraspError
from fgcore.lazy import lazy

segnet = lazy("fgcore.primitives.segnet")
sk_cluster = lazy("sklearn.cluster")
threadpoolctl = lazy("threadpoolctl")

MIN_POINTS = 16
"""Fewest surface points ``primitive_centres`` accepts."""

MAX_ITER = 300
"""Mean Shift iterations per seed (scikit-learn's default)."""


def _check_labels(pts: np.ndarray, lab: np.ndarray, n_labels: int) -> None:
    if len(pts) != len(lab):
        raise FuncGraspError(f"labels: {len(lab)} labels for {len(pts)} points")
    if len(lab) and (lab.min() < 0 or lab.max() >= n_labels):
        raise FuncGraspError(f"labels: values must lie in [0, {n_labels})")


def _largest(centres: np.ndarray, counts: np.ndarray) -> tuple[np.ndarray, int]:
    """Centre with the most assigned points; ties go to the first (highest intensity)."""
    i = int(np.argmax(counts))
    return centres[i], int(counts[i])


def _sklearn_label(points: np.ndarray, bandwidth: float) -> tuple[np.ndarray, int]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # "binning failed, using points as seeds"
        ms = sk_cluster.MeanShift(bandwidth=bandwidth, bin_seeding=True, min_bin_freq=1, cluster_all=True).fit(points)
    return _largest(ms.cluster_centers_, np.bincount(ms.labels_, minlength=len(ms.cluster_centers_)))


def _bin_seeds(points: np.ndarray, bandwidth: float) -> np.ndarray:
    """scikit-learn's ``get_bin_seeds(points, bandwidth, 1)``: occupied bin centres, or the points."""
    bins = np.unique(np.round(points / bandwidth), axis=0)
    return points.copy() if len(bins) == len(points) else bins * bandwidth


def _numpy_all(pts: np.ndarray, lab: np.ndarray, n_labels: int, bandwidth: float) -> tuple[np.ndarray, np.ndarray]:
    present = np.unique(lab)
    groups = [pts[lab == j] for j in present]
    seeds = [_bin_seeds(g, bandwidth) for g in groups]
    L, m, k = len(present), max(len(g) for g in groups), max(len(s) for s in seeds)
    P = np.zeros((L, m, 3))
    pmask = np.zeros((L, m), dtype=bool)
    S = np.zeros((L, k, 3))
    active = np.zeros((L, k), dtype=bool)
    for i, (g, s) in enumerate(zip(groups, seeds)):
        P[i, : len(g)], pmask[i, : len(g)] = g, True
        S[i, : len(s)], active[i, : len(s)] = s, True
    valid_seed = active.copy()
    intensity = np.zeros((L, k), dtype=np.int64)
    thresh = 1e-3 * bandwidth
    for it in range(MAX_ITER + 1):
        if not active.any():
            break
        li, si = np.nonzero(active)
        d = np.linalg.norm(S[li, si][:, None, :] - P[li], axis=-1)  # (A, m)
        within = (d <= bandwidth) & pmask[li]
        n = within.sum(1)
        empty = n == 0
        valid_seed[li[empty], si[empty]] = False  # sklearn drops seeds with no neighbours
        new = (within[..., None] * P[li]).sum(1) / np.maximum(n, 1)[:, None]
        shift = np.linalg.norm(new - S[li, si], axis=1)
        ok = ~empty
        S[li[ok], si[ok]] = new[ok]
        intensity[li[ok], si[ok]] = n[ok]
        done = empty | (shift <= thresh) | (it == MAX_ITER)
        active[li[done], si[done]] = False
    centres = np.full((n_labels, 3), np.nan)
    sizes = np.zeros(n_labels, dtype=np.int64)
    for i, j in enumerate(present):
        c, inten = S[i][valid_seed[i]], intensity[i][valid_seed[i]]
        if len(c) == 0:
            continue
        # sklearn: unique converged means, sorted by (intensity, mean) descending, then suppress
        # every later centre within bandwidth of a kept one.
        uniq, first = np.unique(c, axis=0, return_index=True)
        order = sorted(range(len(uniq)), key=lambda q: (inten[first[q]], tuple(uniq[q])), reverse=True)
        c = uniq[order]
        keep = np.ones(len(c), dtype=bool)
        for a in range(len(c)):
            if keep[a]:
                near = np.linalg.norm(c - c[a], axis=1) <= bandwidth
                keep[near] = False
                keep[a] = True
        c = c[keep]
        g = groups[i]
        assign = np.argmin(np.linalg.norm(g[:, None, :] - c[None], axis=-1), axis=1)
        centres[j], sizes[j] = _largest(c, np.bincount(assign, minlength=len(c)))
    return centres, sizes


def label_mean_shift(
    points: np.ndarray, labels: np.ndarray, n_labels: int, bandwidth: float, engine: str = "numpy"
) -> tuple[np.ndarray, np.ndarray]:
    """Largest flat-kernel Mean Shift cluster centre per label.

    Parameters
    ----------
    points : (N, 3) float points.
    labels : (N,) int labels in [0, n_labels).
    bandwidth : kernel radius and seeding bin size, in the units of ``points``.
    engine : "numpy" (all labels at once, fast) or "sklearn" (``sklearn.cluster.MeanShift`` per
        label, the reference).

    Returns
    -------
    centres : (n_labels, 3) float64, NaN rows for labels with no points.
    sizes : (n_labels,) int64 points assigned to that cluster (0 when missing).
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    lab = np.asarray(labels, dtype=np.int64).reshape(-1)
    _check_labels(pts, lab, n_labels)
    if not bandwidth > 0:
        raise FuncGraspError(f"bandwidth: must be > 0, got {bandwidth}")
    if len(pts) == 0:
        return np.full((n_labels, 3), np.nan), np.zeros(n_labels, dtype=np.int64)
    if engine == "numpy":
        return _numpy_all(pts, lab, n_labels, bandwidth)
    if engine != "sklearn":
        raise FuncGraspError(f"engine: unknown Mean Shift engine {engine!r} (numpy | sklearn)")

    centres = np.full((n_labels, 3), np.nan)
    sizes = np.zeros(n_labels, dtype=np.int64)
    with threadpoolctl.threadpool_limits(1):  # sklearn's OpenMP neighbour queries on a few points: threads only add overhead
        for j in np.unique(lab):
            centres[j], sizes[j] = _sklearn_label(pts[lab == j], bandwidth)
    return centres, sizes


def centres_from_labels(
    points: np.ndarray, labels: np.ndarray, n_labels: int, bandwidth_norm: float, engine: str = "numpy"
) -> tuple[np.ndarray, np.ndarray]:
    """``label_mean_shift`` with the bandwidth given relative to the cloud's bbox diagonal."""
    pts = np.asarray(points, dtype=np.float64)
    scale = float(np.linalg.norm(pts.max(0) - pts.min(0))) if len(pts) else 1.0
    return label_mean_shift(pts, labels, n_labels, bandwidth_norm * max(scale, 1e-9), engine)


def primitive_centres(
    model, points: np.ndarray, bandwidth: float | None = None, max_points: int | None = None, seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Primitive centres of a shape from its surface points.

    Parameters
    ----------
    model : ``fgcore.primitives.segnet.SegNet`` (``load_segnet(path)``).
    points : (N, 3) canonical surface points (metric), e.g. uniformly sampled from a completed
        mesh; N >= 16.
    bandwidth : Mean Shift bandwidth relative to the points' bbox diagonal (default: the
        model's ``spec.bandwidth``).
    max_points : Mean Shift runs on at most this many points, a seeded uniform subsample
        (default: ``spec.n_points``); every point still gets a label.

    Returns
    -------
    centres : (N_S, 3) float64 in the frame of ``points``, NaN rows for labels without points.
    labels : (N,) int64 primitive label of every point.
    """
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise FuncGraspError(f"points: expected (N, 3), got {pts.shape}")
    if len(pts) < MIN_POINTS:
        raise FuncGraspError(f"points: {len(pts)} surface points, need at least {MIN_POINTS}")
    if not np.isfinite(pts).all():
        raise FuncGraspError("points: contains non-finite values")
    spec = model.spec
    labels = segnet.predict_labels(model, pts, seed=seed)
    cap = max_points or spec.n_points
    keep = np.arange(len(pts)) if len(pts) <= cap else np.sort(np.random.default_rng(seed).choice(len(pts), cap, replace=False))
    centres, _ = centres_from_labels(pts[keep], labels[keep], spec.n_labels, bandwidth or spec.bandwidth)
    return centres, labels
