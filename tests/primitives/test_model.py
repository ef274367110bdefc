"""Sphere auto-decoder: smooth-min SDF against closed forms, closest-primitive labels, determinism."""

from __future__ import annotations

import io

import numpy as np
import pytest
import torch

from fgcore.primitives import model as M
from fgcore.primitives.config import FitPrimitivesConfig
from fgcore.geometry.sampling import sample_surface
from fgcore.primitives.sdf import sample_sdf

from .shapes import make_mug, two_spheres


def _t(a):
    return torch.as_tensor(np.asarray(a, dtype=np.float32))[None]


def test_one_sphere_is_exact():
    rng = np.random.default_rng(0)
    x = rng.uniform(-1, 1, size=(500, 3))
    sph = np.array([[0.1, -0.2, 0.3, 0.25]])
    d = M.union_sdf(_t(x), _t(sph), k=0.01)[0].double().numpy()
    np.testing.assert_allclose(d, np.linalg.norm(x - sph[0, :3], axis=1) - 0.25, atol=1e-5)


def test_smooth_min_bounds_and_far_from_overlaps():
    rng = np.random.default_rng(1)
    sph = np.array([[-0.5, 0, 0, 0.1], [0.5, 0, 0, 0.1], [0, 0.5, 0, 0.05]])
    x = rng.uniform(-1, 1, size=(2000, 3))
    k = 0.01
    hard = (np.linalg.norm(x[:, None] - sph[None, :, :3], axis=-1) - sph[None, :, 3]).min(1)
    soft = M.union_sdf(_t(x), _t(sph), k)[0].double().numpy()
    assert np.all(soft <= hard + 1e-5)
    assert np.all(soft >= hard - k * np.log(3) - 1e-5)
    # near sphere 0's surface, far from the others: equals the hard minimum
    dirs = rng.normal(size=(200, 3))
    near = sph[0, :3] + 0.1 * dirs / np.linalg.norm(dirs, axis=1, keepdims=True)
    soft = M.union_sdf(_t(near), _t(sph), k)[0].double().numpy()
    np.testing.assert_allclose(soft, 0.0, atol=1e-5)


def test_closest_primitive_on_two_spheres():
    mesh = two_spheres(r=0.03, gap=0.1)
    pts, _ = sample_surface(mesh, 2000, np.random.default_rng(0))
    spheres = np.array([[0.05, 0, 0, 0.03], [-0.05, 0, 0, 0.03], [0, 0, 0, 0.005], [0, 0.2, 0, 0.01]])
    labels, dist = M.closest_primitive(pts, spheres)
    assert set(labels[pts[:, 0] > 0]) == {0}
    assert set(labels[pts[:, 0] < 0]) == {1}
    assert dist.max() < 1e-3  # icosphere facets lie within 1 mm of the sphere


def test_fit_labels_a_mesh_of_two_spheres():
    """Fitting 2 spheres to a two-sphere mesh: each recovered sphere owns one whole sphere."""
    cfg = FitPrimitivesConfig(n_spheres=2, latent_dim=4, hidden=16, layers=1, iterations=200, shapes_per_batch=1, lr=5e-3,
                              points_per_shape=512, n_near=2000, n_uniform=1000)
    mesh = two_spheres(r=0.03, gap=0.1)
    samples = [sample_sdf(mesh, np.random.default_rng(0), cfg.n_near, cfg.n_uniform)]
    dec, lat, hist = M.fit_autodecoder(samples, cfg, seed=3)
    assert hist[-1] < hist[0]
    sph = M.decode(dec, lat)[0]
    pts, _ = sample_surface(mesh, 2000, np.random.default_rng(1))
    labels, dist = M.closest_primitive(pts / samples[0].scale, sph)
    left, right = labels[pts[:, 0] < 0], labels[pts[:, 0] > 0]
    assert len(set(left)) == 1 and len(set(right)) == 1 and left[0] != right[0]
    assert np.median(dist) * samples[0].scale < 0.003  # m: the fitted spheres hug the surface


def _tiny_cfg(**kw):
    base = dict(n_spheres=16, latent_dim=4, hidden=16, layers=1, iterations=15, shapes_per_batch=2,
                points_per_shape=128, n_near=600, n_uniform=300, test_iterations=5)
    base.update(kw)
    return FitPrimitivesConfig(**base)


def test_fit_is_deterministic():
    cfg = _tiny_cfg()
    samples = [sample_sdf(make_mug(radius=r), np.random.default_rng(7), cfg.n_near, cfg.n_uniform) for r in (0.035, 0.045)]
    again = [sample_sdf(make_mug(radius=r), np.random.default_rng(7), cfg.n_near, cfg.n_uniform) for r in (0.035, 0.045)]
    np.testing.assert_array_equal(samples[1].sdf, again[1].sdf)
    runs = []
    for _ in range(2):
        dec, lat, hist = M.fit_autodecoder(samples, cfg, seed=11)
        test_lat, _ = M.fit_latents(dec, samples[:1], cfg, seed=12)
        buf = io.BytesIO()
        torch.save(dec.state_dict(), buf)
        runs.append((lat, test_lat, hist, buf.getvalue()))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])
    assert runs[0][2] == runs[1][2]
    assert runs[0][3] == runs[1][3]
    dec2, _, _ = M.fit_autodecoder(samples, cfg, seed=12)
    assert not torch.equal(dec2.head.weight, dec.head.weight)


def test_frozen_decoder_is_untouched_by_test_fit():
    cfg = _tiny_cfg()
    samples = [sample_sdf(make_mug(), np.random.default_rng(0), cfg.n_near, cfg.n_uniform)]
    dec, _, _ = M.fit_autodecoder(samples, cfg, seed=0)
    before = {k: v.clone() for k, v in dec.state_dict().items()}
    M.fit_latents(dec, samples, cfg, seed=1)
    for k, v in dec.state_dict().items():
        assert torch.equal(v, before[k]), k
    assert all(p.requires_grad for p in dec.parameters())


def test_save_load_round_trip(tmp_path):
    cfg = _tiny_cfg()
    samples = [sample_sdf(make_mug(), np.random.default_rng(0), cfg.n_near, cfg.n_uniform)]
    dec, lat, _ = M.fit_autodecoder(samples, cfg, seed=0)
    M.save_decoder(tmp_path / "d.pt", dec, cfg, ["a"], lat)
    dec2, cfg2, blob = M.load_decoder(tmp_path / "d.pt")
    assert cfg2 == cfg and blob["object_ids"] == ["a"]
    np.testing.assert_array_equal(M.decode(dec, lat), M.decode(dec2, lat))


def test_load_decoder_bad_file(tmp_path):
    from fgcore.errors import FuncGraspError

    (tmp_path / "bad.pt").write_bytes(b"not a model")
    with pytest.raises(FuncGraspError, match="bad.pt"):
        M.load_decoder(tmp_path / "bad.pt")
    with pytest.raises(FuncGraspError, match="missing.pt"):
        M.load_decoder(tmp_path / "missing.pt")
