"""Segmentation net: kNN graph, permutation equivariance, it learns a simple labelling, save/load."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from fgcore.errors import FuncGraspError
from fgcore.primitives.segnet import (
    LabelledCloud,
    SegNetSpec,
    build_segnet,
    knn,
    load_segnet,
    normalise_cloud,
    predict_labels,
    save_segnet,
    train_segnet,
)


def test_knn_matches_brute_force():
    x = torch.rand(2, 100, 3, generator=torch.Generator().manual_seed(0))
    idx = knn(x, 5)
    d = torch.cdist(x, x)
    ref = d.topk(5, largest=False).indices
    np.testing.assert_array_equal(np.sort(idx.numpy(), -1), np.sort(ref.numpy(), -1))


def test_knn_is_the_same_with_one_query_thread():
    """knn's queries run on every core; the indices, their order included, are the single-threaded ones."""
    from scipy.spatial import cKDTree

    x = torch.rand(3, 2048, 3, generator=torch.Generator().manual_seed(1))
    one = np.stack([cKDTree(p).query(p, k=10, workers=1)[1] for p in x.numpy()])
    np.testing.assert_array_equal(knn(x, 10).numpy(), one)


def test_normalise_cloud_unit_diagonal():
    pts = np.random.default_rng(0).uniform([1, 2, 3], [1.1, 2.3, 3.2], size=(500, 3))
    x, centre, s = normalise_cloud(pts)
    assert np.linalg.norm(x.max(0) - x.min(0)) == pytest.approx(1.0, abs=1e-6)
    np.testing.assert_allclose((x.max(0) + x.min(0)) / 2, 0, atol=1e-6)
    np.testing.assert_allclose(x * s + centre, pts, atol=1e-6)


def test_permutation_equivariance():
    net = build_segnet(SegNetSpec(n_labels=6, width=8, k=4, n_points=64), seed=0).eval()
    rng = np.random.default_rng(0)
    x = torch.from_numpy(rng.normal(size=(1, 64, 3)).astype(np.float32))
    perm = torch.from_numpy(rng.permutation(64))
    with torch.no_grad():
        a = net(x)[0]
        b = net(x[:, perm])[0]
    torch.testing.assert_close(a[perm], b, atol=1e-5, rtol=1e-4)


def _two_blob_cloud(rng, n=256):
    pts = rng.normal(scale=0.01, size=(n, 3))
    side = rng.random(n) < 0.5
    pts[side, 0] += 0.05
    pts[~side, 0] -= 0.05
    return LabelledCloud("blobs", pts.astype(np.float32), side.astype(np.int64))


def test_it_learns_a_two_part_labelling(tmp_path):
    rng = np.random.default_rng(0)
    clouds = [_two_blob_cloud(rng) for _ in range(4)]
    spec = SegNetSpec(n_labels=2, width=8, k=4, n_points=128)
    model, hist = train_segnet(clouds, spec, iterations=60, batch_size=2, lr=5e-3, noise=0.002, seed=0)
    assert np.mean(hist[-10:]) < 0.5 * np.mean(hist[:5])
    test = _two_blob_cloud(np.random.default_rng(9))
    assert (predict_labels(model, test.points) == test.labels).mean() > 0.95
    save_segnet(tmp_path / "m.pt", model, {"note": 1})
    again = load_segnet(tmp_path / "m.pt")
    np.testing.assert_array_equal(predict_labels(again, test.points), predict_labels(model, test.points))


def test_predict_labels_in_chunks_covers_every_point():
    net = build_segnet(SegNetSpec(n_labels=5, width=8, k=4, n_points=64), seed=0)
    pts = np.random.default_rng(0).normal(size=(200, 3))
    labels = predict_labels(net, pts)
    assert labels.shape == (200,) and labels.min() >= 0 and labels.max() < 5


def test_load_segnet_bad_file(tmp_path):
    (tmp_path / "x.pt").write_text("nope")
    with pytest.raises(FuncGraspError, match="x.pt"):
        load_segnet(tmp_path / "x.pt")
