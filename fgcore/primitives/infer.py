"""Primitive centres of a (completed) shape: labels from the segmentation net, Mean Shift per label.

``primitive_centres(model, points)`` is the interface ``infer_geometry`` and ``transfer`` use.
The centre of primitive j is the centre of the largest Mean Shift cluster (flat kernel, scikit-
learn) of the surface points labelled j; labels without points are NaN rows, never invented.

Speed: scikit-learn's ``MeanShift`` costs a few ms per call, so 150-250 calls (one per label)
would take ~1 s. ``label_mean_shift`` runs *one* ``MeanShift`` on points lifted to 4-D,
(x, y, z, j * L) with L a multiple of the bandwidth larger than the cloud's diameter plus two
bandwidths: points of different labels are never within a bandwidth of each other nor nearer
to another label's centres, so bin seeds, mean-shift iterations, duplicate removal and
assignment are exactly those of separate per-label runs (the tests check this).
"""

from __future__ import annotations

import math

import numpy as np

from fgcore.errors import FuncGraspError

MIN_POINTS = 16
"""Fewest surface points ``primitive_centres`` accepts."""


def label_mean_shift(
    points: np.ndarray, labels: np.ndarray, n_labels: int, bandwidth: float
) -> tuple[np.ndarray, np.ndarray]:
    """Largest Mean Shift cluster centre per label.

    Parameters
    ----------
    points : (N, 3) float points.
    labels : (N,) int labels in [0, n_labels).
    bandwidth : flat-kernel bandwidth, in the units of ``points``; bins of this size seed.

    Returns
    -------
    centres : (n_labels, 3) float64, NaN rows for labels with no points.
    sizes : (n_labels,) int64 points assigned to that cluster (0 when missing).
    """
    from sklearn.cluster import MeanShift

    pts = np.asarray(points, dtype=np.float64)
    lab = np.asarray(labels, dtype=np.int64)
    centres = np.full((n_labels, 3), np.nan)
    sizes = np.zeros(n_labels, dtype=np.int64)
    if len(pts) == 0:
        return centres, sizes
    if lab.min() < 0 or lab.max() >= n_labels:
        raise FuncGraspError(f"labels: values must lie in [0, {n_labels})")
    diameter = float(np.linalg.norm(pts.max(0) - pts.min(0)))
    lift = bandwidth * math.ceil(diameter / bandwidth + 3.0)
    x4 = np.concatenate([pts, (lab * lift)[:, None].astype(np.float64)], axis=1)
    ms = MeanShift(bandwidth=bandwidth, bin_seeding=True, min_bin_freq=1, cluster_all=True).fit(x4)
    cluster_label = np.rint(ms.cluster_centers_[:, 3] / lift).astype(np.int64)
    counts = np.bincount(ms.labels_, minlength=len(ms.cluster_centers_))
    for c in np.argsort(-counts, kind="stable"):  # biggest first; ties keep sklearn's intensity order
        j = cluster_label[c]
        if sizes[j] == 0 and counts[c] > 0:
            centres[j] = ms.cluster_centers_[c, :3]
            sizes[j] = counts[c]
    return centres, sizes


def centres_from_labels(
    points: np.ndarray, labels: np.ndarray, n_labels: int, bandwidth_norm: float
) -> tuple[np.ndarray, np.ndarray]:
    """``label_mean_shift`` with the bandwidth given relative to the cloud's bbox diagonal."""
    pts = np.asarray(points, dtype=np.float64)
    scale = float(np.linalg.norm(pts.max(0) - pts.min(0))) if len(pts) else 1.0
    return label_mean_shift(pts, labels, n_labels, bandwidth_norm * max(scale, 1e-9))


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
    from fgcore.primitives.segnet import predict_labels

    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise FuncGraspError(f"points: expected (N, 3), got {pts.shape}")
    if len(pts) < MIN_POINTS:
        raise FuncGraspError(f"points: {len(pts)} surface points, need at least {MIN_POINTS}")
    if not np.isfinite(pts).all():
        raise FuncGraspError("points: contains non-finite values")
    spec = model.spec
    labels = predict_labels(model, pts, seed=seed)
    cap = max_points or spec.n_points
    keep = np.arange(len(pts)) if len(pts) <= cap else np.sort(np.random.default_rng(seed).choice(len(pts), cap, replace=False))
    centres, _ = centres_from_labels(pts[keep], labels[keep], spec.n_labels, bandwidth or spec.bandwidth)
    return centres, labels
