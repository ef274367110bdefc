"""Mean Shift primitive centres: synthetic clusters, agreement with scikit-learn, missing labels, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from fgcore.errors import FuncGraspError
from fgcore.primitives.infer import label_mean_shift, primitive_centres
from fgcore.primitives.segnet import SegNetSpec, build_segnet


def _clusters(rng, n_labels=12, per=40, spread=0.01):
    centres = rng.uniform(-0.5, 0.5, size=(n_labels, 3))
    labels = np.repeat(np.arange(n_labels), per)
    pts = centres[labels] + rng.normal(scale=spread, size=(len(labels), 3))
    return centres, pts, labels


def test_centres_of_synthetic_clusters():
    rng = np.random.default_rng(0)
    true, pts, labels = _clusters(rng)
    centres, sizes = label_mean_shift(pts, labels, 16, bandwidth=0.05)
    np.testing.assert_allclose(centres[:12], true, atol=0.006)
    assert np.isnan(centres[12:]).all() and (sizes[12:] == 0).all()
    assert (sizes[:12] == 40).all()


def test_largest_cluster_wins_over_mislabelled_outliers():
    rng = np.random.default_rng(1)
    main = np.array([0.1, 0.2, 0.3]) + rng.normal(scale=0.005, size=(30, 3))
    stray = np.array([-0.3, 0.0, 0.1]) + rng.normal(scale=0.005, size=(8, 3))
    pts = np.concatenate([main, stray])
    centres, sizes = label_mean_shift(pts, np.zeros(len(pts), int), 1, bandwidth=0.05)
    np.testing.assert_allclose(centres[0], [0.1, 0.2, 0.3], atol=0.004)
    assert sizes[0] == 30
    assert np.linalg.norm(centres[0] - pts.mean(0)) > 0.05  # not the plain mean


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_numpy_engine_equals_sklearn_meanshift(seed):
    rng = np.random.default_rng(seed)
    true, pts, labels = _clusters(rng, n_labels=6, per=15, spread=0.04)
    labels = labels.copy()
    flip = rng.random(len(labels)) < 0.15  # mislabelled points elsewhere
    labels[flip] = rng.integers(0, 6, flip.sum())
    a, sa = label_mean_shift(pts, labels, 6, 0.06, engine="numpy")
    b, sb = label_mean_shift(pts, labels, 6, 0.06, engine="sklearn")
    np.testing.assert_allclose(a, b, atol=1e-9)
    np.testing.assert_array_equal(sa, sb)


def test_label_mean_shift_bad_input():
    with pytest.raises(FuncGraspError, match="labels"):
        label_mean_shift(np.zeros((3, 3)), np.array([0, 1, 5]), 4, 0.1)
    with pytest.raises(FuncGraspError, match="bandwidth"):
        label_mean_shift(np.zeros((3, 3)), np.zeros(3, int), 4, 0.0)
    with pytest.raises(FuncGraspError, match="engine"):
        label_mean_shift(np.zeros((3, 3)), np.zeros(3, int), 4, 0.1, engine="gpu")


def _net(n_labels=8):
    return build_segnet(SegNetSpec(n_labels=n_labels, width=8, k=4, n_points=128, bandwidth=0.1), seed=0).eval()


def test_primitive_centres_shapes_and_missing_rows():
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(300, 3)) * [0.05, 0.05, 0.1]
    centres, labels = primitive_centres(_net(), pts)
    assert centres.shape == (8, 3) and labels.shape == (300,)
    present = np.isin(np.arange(8), labels)
    assert np.isfinite(centres[present]).all() and np.isnan(centres[~present]).all()
    # centres lie inside the cloud's bounding box
    assert (centres[present] >= pts.min(0) - 1e-9).all() and (centres[present] <= pts.max(0) + 1e-9).all()
    again, labels2 = primitive_centres(_net(), pts)
    np.testing.assert_array_equal(labels, labels2)
    np.testing.assert_array_equal(np.isnan(centres), np.isnan(again))


def test_primitive_centres_bad_input():
    net = _net()
    with pytest.raises(FuncGraspError, match="at least"):
        primitive_centres(net, np.zeros((5, 3)))
    with pytest.raises(FuncGraspError, match=r"\(N, 3\)"):
        primitive_centres(net, np.zeros((50, 2)))
    bad = np.random.default_rng(0).normal(size=(50, 3))
    bad[3, 1] = np.nan
    with pytest.raises(FuncGraspError, match="non-finite"):
        primitive_centres(net, bad)
