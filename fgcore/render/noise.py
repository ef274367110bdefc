"""A switchable depth-sensor noise model, all draws from a passed ``numpy.random.Generator``.

Applied in this order to a ray-cast z-depth image (inf = no hit):

1. grazing angles: pixels whose incidence angle exceeds ``max_incidence_deg`` return nothing;
2. axial noise: z += N(0, sigma_z), sigma_z = a + b (z - 0.4)^2 + c / sqrt(z) * theta^2 / (pi/2 - theta)^2
   (Nguyen, Izadi and Lovell 2012, "Modeling Kinect sensor noise");
3. mixed pixels at depth discontinuities (a jump > ``edge_threshold`` to a 4-neighbour, dilated
   by ``edge_width``): each returns nothing with probability ``edge_dropout``; a surviving one
   becomes a 'flying pixel' between the near and far side with probability ``flying_pixels``
   (across a jump larger than ``flying_max_jump`` it returns nothing instead);
4. random pixel dropout with probability ``pixel_dropout``;
5. range limits and millimetre quantisation (as the Azure Kinect DK reports depth).
"""

from __future__ import annotations

import numpy as np

from fgcore.render.config import NoiseConfig

FAR = 1e3
"""Depth (m) standing in for 'no return' when looking for discontinuities."""


def axial_sigma(z: np.ndarray, cos_incidence: np.ndarray, cfg: NoiseConfig) -> np.ndarray:
    """(…) z-depth (m) and |cos| of the incidence angle -> (…) axial noise sigma (m)."""
    z = np.asarray(z, dtype=np.float32)
    theta = np.arccos(np.clip(np.asarray(cos_incidence, dtype=np.float32), 0.0, 1.0))
    ang = theta * theta / np.maximum(np.float32(np.pi / 2) - theta, np.float32(1e-3)) ** 2
    with np.errstate(invalid="ignore", divide="ignore"):
        s = cfg.axial_a + cfg.axial_b * (z - 0.4) ** 2 + cfg.angle_coeff / np.sqrt(np.maximum(z, 1e-3)) * ang
    return s.astype(np.float32)


def discontinuities(depth: np.ndarray, threshold: float, width: int = 1) -> np.ndarray:
    """Mixed-pixel band of a depth image.

    Parameters
    ----------
    depth : (H, W) z-depth, inf or 0 = no return (treated as far away).
    threshold : jump (m) between 4-neighbours that counts as a discontinuity.
    width : band half-width (px) around each jump.

    Returns
    -------
    (H, W) bool, pixels in the band.
    """
    d = np.where(np.isfinite(depth) & (depth > 0), depth, np.float32(FAR)).astype(np.float32, copy=False)
    edge = np.zeros(d.shape, dtype=bool)
    jump = np.abs(d[1:] - d[:-1]) > threshold
    edge[1:] |= jump
    edge[:-1] |= jump
    jump = np.abs(d[:, 1:] - d[:, :-1]) > threshold
    edge[:, 1:] |= jump
    edge[:, :-1] |= jump
    for _ in range(max(0, width - 1)):
        grown = edge.copy()
        grown[1:] |= edge[:-1]
        grown[:-1] |= edge[1:]
        grown[:, 1:] |= edge[:, :-1]
        grown[:, :-1] |= edge[:, 1:]
        edge = grown
    return edge


def far_side(depth: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """(M,) largest finite depth among each pixel and its 4-neighbours (the far side of an edge)."""
    H, W = depth.shape
    d = np.where(np.isfinite(depth) & (depth > 0), depth, np.float32(0.0)).astype(np.float32, copy=False)
    out = d[rows, cols].copy()
    for dr, dc in ((-1, 0), (1, 0), (0, -1), (0, 1)):
        r, c = np.clip(rows + dr, 0, H - 1), np.clip(cols + dc, 0, W - 1)
        out = np.maximum(out, d[r, c])
    return out


def apply_noise(
    depth: np.ndarray,
    cos_incidence: np.ndarray,
    cfg: NoiseConfig,
    rng: np.random.Generator,
    min_range: float = 0.0,
    max_range: float = float("inf"),
) -> np.ndarray:
    """Noisy (H, W) float32 depth, 0 = no return, from ray-cast (H, W) z-depth (inf = no hit).

    With ``cfg.enabled`` false the result is the exact depth with misses and out-of-range
    pixels set to 0 (no random numbers are drawn).
    """
    z = np.asarray(depth, dtype=np.float32)
    hit = np.isfinite(z)
    if not cfg.enabled:
        ok = hit & (z >= min_range) & (z <= max_range)
        return np.where(ok, z, 0.0).astype(np.float32)
    H, W = z.shape
    cos = np.asarray(cos_incidence, dtype=np.float32)
    keep = hit & (cos >= np.float32(np.cos(np.deg2rad(cfg.max_incidence_deg))))
    zf = np.where(hit, z, np.float32(0.0))
    noisy = zf + axial_sigma(zf, cos, cfg) * rng.standard_normal((H, W), dtype=np.float32)
    edge = discontinuities(z, cfg.edge_threshold, cfg.edge_width)
    ev, eu = np.nonzero(edge & hit)  # sparse draws: only mixed pixels need them
    u = rng.random(len(ev), dtype=np.float32)
    drop = u < cfg.edge_dropout
    keep[ev[drop], eu[drop]] = False
    fly = ~drop & (u < cfg.edge_dropout + (1 - cfg.edge_dropout) * cfg.flying_pixels)
    fv, fu = ev[fly], eu[fly]
    mix = rng.random(len(fv), dtype=np.float32)
    f_far = far_side(z, fv, fu)
    near = zf[fv, fu]
    ok = (f_far > 0) & (f_far - near <= cfg.flying_max_jump)
    noisy[fv[ok], fu[ok]] = near[ok] + mix[ok] * (f_far[ok] - near[ok])
    keep[fv[~ok & (f_far - near > cfg.flying_max_jump)], fu[~ok & (f_far - near > cfg.flying_max_jump)]] = False
    if cfg.pixel_dropout >= 0.05:  # dense: one draw per pixel
        keep &= rng.random((H, W), dtype=np.float32) >= cfg.pixel_dropout
    elif cfg.pixel_dropout > 0:  # sparse: a binomial count of uniformly placed pixels (repeats allowed)
        n_drop = rng.binomial(H * W, cfg.pixel_dropout)
        keep.reshape(-1)[rng.integers(0, H * W, size=n_drop)] = False
    if cfg.quantize_mm:
        noisy = np.round(noisy * np.float32(1000.0)) / np.float32(1000.0)
    keep &= (noisy >= min_range) & (noisy <= max_range) & (noisy > 0)
    return np.where(keep, noisy, np.float32(0.0)).astype(np.float32)
