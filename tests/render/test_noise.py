"""The depth noise model: off = exact, on = bounded, seeded, with the documented statistics."""

from __future__ import annotations

import dataclasses

import numpy as np

from fgcore.render.config import NoiseConfig
from fgcore.render.noise import apply_noise, axial_sigma, discontinuities, far_side

H, W = 120, 160


def _step(z_near=0.6, z_far=0.9):
    """Left half at z_near, right half at z_far, fronto-parallel (cos = 1)."""
    d = np.full((H, W), z_far, dtype=np.float32)
    d[:, : W // 2] = z_near
    return d, np.ones((H, W), dtype=np.float32)


def test_noise_off_is_exact():
    d, c = _step()
    d[0, 0] = np.inf
    out = apply_noise(d, c, NoiseConfig(enabled=False), np.random.default_rng(0), 0.25, 3.86)
    assert out[0, 0] == 0
    assert np.array_equal(out[1:], d[1:])


def test_noise_seeded_and_bounded():
    d, c = _step()
    cfg = NoiseConfig()
    a = apply_noise(d, c, cfg, np.random.default_rng(1))
    b = apply_noise(d, c, cfg, np.random.default_rng(1))
    e = apply_noise(d, c, cfg, np.random.default_rng(2))
    assert np.array_equal(a, b) and not np.array_equal(a, e)
    edge = discontinuities(d, cfg.edge_threshold, cfg.edge_width)
    kept = (a > 0) & ~edge
    sigma = axial_sigma(d, c, cfg)
    assert (np.abs(a - d)[kept] <= 6 * sigma[kept] + 0.0005).all()
    # flying pixels stay between the two sides of the step
    fly = (a > 0) & edge
    assert ((a[fly] >= 0.6 - 0.01) & (a[fly] <= 0.9 + 0.01)).all()
    # millimetre quantisation
    assert np.allclose(a[a > 0] * 1000, np.round(a[a > 0] * 1000), atol=1e-3)


def test_axial_sigma_matches_model():
    """Residual std on a fronto-parallel plane is a + b (z - 0.4)^2 (no quantisation)."""
    cfg = NoiseConfig(quantize_mm=False, pixel_dropout=0.0)
    for z in (0.5, 1.0, 2.0):
        d = np.full((H, W), z, dtype=np.float32)
        out = apply_noise(d, np.ones_like(d), cfg, np.random.default_rng(3))
        expect = 0.0012 + 0.0019 * (z - 0.4) ** 2
        assert abs(np.std(out - d) / expect - 1) < 0.05
    # the incidence term grows with the angle
    s = axial_sigma(np.full(3, 1.0), np.cos(np.deg2rad([0.0, 45.0, 75.0])), cfg)
    assert s[0] < s[1] < s[2]


def test_dropout_rates():
    d, c = _step()
    cfg = NoiseConfig(pixel_dropout=0.05, edge_dropout=1.0, flying_pixels=0.0)
    out = apply_noise(d, c, cfg, np.random.default_rng(4))
    edge = discontinuities(d, cfg.edge_threshold, cfg.edge_width)
    assert edge.sum() == 2 * H  # one column each side of the step
    assert (out[edge] == 0).all()  # edge_dropout = 1 removes every mixed pixel
    rate = (out[~edge] == 0).mean()
    assert abs(rate - 0.05) < 0.01
    grazing = apply_noise(d, np.full_like(c, np.cos(np.deg2rad(85.0))), NoiseConfig(), np.random.default_rng(0))
    assert (grazing == 0).all()  # beyond max_incidence_deg nothing returns


def test_edge_band_width():
    d, _ = _step()
    e1 = discontinuities(d, 0.02, 1)
    e2 = discontinuities(d, 0.02, 2)
    assert e2.sum() == 2 * e1.sum()
    rows = np.arange(H)
    assert np.allclose(far_side(d, rows, np.full(H, W // 2 - 1)), 0.9)  # the near side's far neighbour
    assert np.allclose(far_side(d, rows, np.full(H, W // 2)), 0.9)
    assert not discontinuities(d, 0.5, 1).any()  # a 0.3 m step below the threshold


def test_config_validation():
    import pytest

    from fgcore.config import from_dict
    from fgcore.errors import ConfigError
    from fgcore.render.config import RenderConfig

    with pytest.raises(ConfigError, match="render.noise.pixel_dropout"):
        from_dict(RenderConfig, {"noise": {"pixel_dropout": 2.0}}, "render")
    with pytest.raises(ConfigError, match="render.bogus: unknown key"):
        from_dict(RenderConfig, {"bogus": 1}, "render")
    with pytest.raises(ConfigError, match="render.distance_range"):
        from_dict(RenderConfig, {"distance_range": [1.0, 0.5]}, "render")
    assert dataclasses.replace(NoiseConfig(), enabled=False).enabled is False


def test_flying_pixels_only_across_small_jumps():
    cfg = NoiseConfig(edge_dropout=0.0, flying_pixels=1.0, axial_a=0.0, axial_b=0.0, angle_coeff=0.0, pixel_dropout=0.0, quantize_mm=False)
    small, c = _step(0.60, 0.65)
    out = apply_noise(small, c, cfg, np.random.default_rng(5))
    band = discontinuities(small, cfg.edge_threshold, cfg.edge_width)
    near_band = band & (small < 0.62)
    assert (out[near_band] > 0.60).mean() > 0.9 and (out[near_band] <= 0.65).all()  # flown towards the far side
    assert np.array_equal(out[~near_band], small[~near_band])
    big, c = _step(0.60, 0.90)
    out = apply_noise(big, c, cfg, np.random.default_rng(5))
    near_band = discontinuities(big, cfg.edge_threshold, cfg.edge_width) & (big < 0.62)
    assert (out[near_band] == 0).all()  # a 0.3 m jump: no streak, no return
