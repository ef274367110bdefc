"""The sphere auto-decoder: a latent code per shape, an MLP to N_S spheres, a smooth-min SDF.

DualSDF's coarse branch, as FuncGrasp uses it: one decoder is shared by all training shapes of a
category, so sphere j is pulled to the same part on every instance; the spheres' union
approximates each shape's signed distance. Everything here works in the normalised canonical
frame (unit bbox diagonal).

Union SDF (documented choice): with per-sphere distances d_j(x) = ||x - c_j|| - r_j,

    d(x) = smin_k(d_1, ..., d_S) = -k * logsumexp(-d_j(x) / k),

which is exact for one sphere, within k*log(S) below the hard minimum everywhere, and equals it
to within k*log(1 + sum_{i != j} exp(-(d_i - d_j)/k)) away from overlaps; unlike the hard
minimum it passes gradient to every nearby sphere. Loss: clamped L1 against the true SDF with a
larger weight near the surface, plus the auto-decoder's latent prior and a weak pull of each
radius towards its template radius.
"""

from __future__ import annotations

import logging
import math
from dataclasses import asdict
from typing import Sequence

import numpy as np
import torch
from scipy.spatial import cKDTree
from torch import nn
from tqdm import tqdm

from fgcore.checkpoint import load_checkpoint, restore, save_checkpoint
from fgcore.config import from_dict
from fgcore.errors import FuncGraspError
from fgcore.primitives.config import FitPrimitivesConfig
from fgcore.primitives.sdf import SdfSamples

log = logging.getLogger(__name__)


def sphere_distances(points: torch.Tensor, spheres: torch.Tensor) -> torch.Tensor:
    """Signed distance of points to each sphere's surface.

    Parameters
    ----------
    points : (B, P, 3) query points.
    spheres : (B, S, 4) centres (..., :3) and radii (..., 3).

    Returns
    -------
    (B, P, S) ||x - c_j|| - r_j.
    """
    c = spheres[..., :3]
    sq = (points * points).sum(-1, keepdim=True) - 2.0 * torch.bmm(points, c.transpose(1, 2)) + (c * c).sum(-1)[:, None, :]
    return torch.sqrt(sq.clamp_min(1e-12)) - spheres[:, None, :, 3]


def smooth_min(d: torch.Tensor, k: float, dim: int = -1) -> torch.Tensor:
    """Smooth minimum -k * logsumexp(-d / k) over ``dim`` (a lower bound of the hard minimum).

    Computed as m - k * log(sum exp((m - d) / k)) with m the (detached) hard minimum, which is
    the same function; exponents below -60 are clamped there, a change of at most
    S * k * exp(-60) that keeps CPU arithmetic out of the (very slow) denormal range.
    """
    m = d.detach().amin(dim=dim, keepdim=True)
    return m.squeeze(dim) - k * torch.log(torch.exp(((m - d) / k).clamp_min(-60.0)).sum(dim))


def union_sdf(points: torch.Tensor, spheres: torch.Tensor, k: float) -> torch.Tensor:
    """(B, P, 3) points, (B, S, 4) spheres -> (B, P) smooth-min SDF of the union of spheres."""
    return smooth_min(sphere_distances(points, spheres), k)


def inverse_softplus(y: np.ndarray) -> np.ndarray:
    """x with softplus(x) = y, for y > 0 (float64)."""
    y = np.asarray(y, dtype=np.float64)
    return y + np.log(-np.expm1(-y))


def farthest_point_sampling(points: np.ndarray, n: int) -> np.ndarray:
    """Indices (n,) of a farthest-point subset of (M, 3) points, starting at the point nearest the mean."""
    points = np.asarray(points, dtype=np.float64)
    start = int(np.argmin(((points - points.mean(0)) ** 2).sum(1)))
    idx = np.empty(n, dtype=np.int64)
    idx[0] = start
    dist = ((points - points[start]) ** 2).sum(1)
    for i in range(1, n):
        idx[i] = int(np.argmax(dist))
        dist = np.minimum(dist, ((points - points[idx[i]]) ** 2).sum(1))
    return idx


def template_spheres(samples: Sequence[SdfSamples], n_spheres: int, rng: np.random.Generator) -> np.ndarray:
    """Initial spheres (S, 4) shared by all shapes: a coarse medial sphere packing of the category.

    The interior samples (true SDF < 0) of all training shapes are pooled; farthest-point
    sampling picks S well-spread seeds, and each sphere is placed at the deepest pooled point of
    its seed's Voronoi cell with radius = that depth (-SDF), so spheres start inside the shape and
    as large as the local thickness allows.
    """
    pool_pts, pool_r = [], []
    for s in samples:
        inside = s.sdf < 0
        pool_pts.append(s.points[inside])
        pool_r.append(-s.sdf[inside])
    pts = np.concatenate(pool_pts).astype(np.float64)
    rad = np.concatenate(pool_r).astype(np.float64)
    if len(pts) < n_spheres:
        raise FuncGraspError(f"fit_primitives: only {len(pts)} interior samples for {n_spheres} spheres")
    if len(pts) > 20000:
        keep = rng.choice(len(pts), 20000, replace=False)
        pts, rad = pts[keep], rad[keep]
    seeds = farthest_point_sampling(pts, n_spheres)
    cell = cKDTree(pts[seeds]).query(pts)[1]
    deepest = np.full(n_spheres, -1)
    for i in np.argsort(rad, kind="stable"):  # ascending: the deepest point of each cell wins
        deepest[cell[i]] = i
    deepest = np.where(deepest < 0, seeds, deepest)
    return np.concatenate([pts[deepest], np.maximum(rad[deepest], 1e-3)[:, None]], axis=1)


RADIUS_TEMPERATURE = 0.02
"""tau of the radius parametrisation r = tau * softplus(u / tau) (normalised units)."""


class SphereDecoder(nn.Module):
    """MLP from a latent code to N_S spheres around a fixed template.

    ``forward(z (B, L)) -> (B, S, 4)``: centre = template centre + MLP offset, radius =
    tau * softplus(MLP + softplus^-1(r_template / tau)) with tau = ``RADIUS_TEMPERATURE`` (so a
    small sphere can still grow: dr/du = sigmoid(.) is not tiny). The last layer starts at zero,
    so every code first decodes to the template.
    """

    def __init__(self, template: np.ndarray, latent_dim: int, hidden: int, layers: int) -> None:
        super().__init__()
        template = np.asarray(template, dtype=np.float64)
        self.n_spheres = int(template.shape[0])
        self.latent_dim = int(latent_dim)
        mods: list[nn.Module] = []
        width = latent_dim
        for _ in range(layers):
            mods += [nn.Linear(width, hidden), nn.LeakyReLU(0.1)]
            width = hidden
        self.body = nn.Sequential(*mods)
        self.head = nn.Linear(width, self.n_spheres * 4)
        nn.init.zeros_(self.head.weight)
        nn.init.zeros_(self.head.bias)
        self.register_buffer("template_centres", torch.tensor(template[:, :3], dtype=torch.float32))
        self.register_buffer("template_radii", torch.tensor(template[:, 3], dtype=torch.float32))
        self.register_buffer("radius_offset", torch.tensor(inverse_softplus(template[:, 3] / RADIUS_TEMPERATURE), dtype=torch.float32))

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        out = self.head(self.body(z)).view(z.shape[0], self.n_spheres, 4)
        centres = self.template_centres + out[..., :3]
        radii = RADIUS_TEMPERATURE * nn.functional.softplus(out[..., 3] + self.radius_offset)
        return torch.cat([centres, radii[..., None]], dim=-1)


def build_decoder(template: np.ndarray, cfg: FitPrimitivesConfig, seed: int) -> SphereDecoder:
    """A decoder with weights drawn from a torch generator seeded by ``seed`` (no global RNG use)."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return SphereDecoder(template, cfg.latent_dim, cfg.hidden, cfg.layers)


def sdf_loss(pred: torch.Tensor, gt: torch.Tensor, cfg: FitPrimitivesConfig) -> torch.Tensor:
    """(B, P) predicted and true SDF -> (B,) per-shape weighted clamped L1."""
    w = torch.where(gt.abs() < cfg.near_band, cfg.near_weight, 1.0)
    err = (pred.clamp(-cfg.clamp, cfg.clamp) - gt.clamp(-cfg.clamp, cfg.clamp)).abs()
    return (w * err).sum(1) / w.sum(1)


def _stack(samples: Sequence[SdfSamples]) -> tuple[torch.Tensor, torch.Tensor]:
    pts = torch.from_numpy(np.stack([s.points for s in samples]).astype(np.float32))
    sdf = torch.from_numpy(np.stack([s.sdf for s in samples]).astype(np.float32))
    return pts, sdf


def _optimise(
    decoder: SphereDecoder,
    latents: nn.Parameter,
    pts: torch.Tensor,
    sdf: torch.Tensor,
    cfg: FitPrimitivesConfig,
    rng: np.random.Generator,
    iterations: int,
    optimiser: torch.optim.Optimizer,
    batch_shapes: int,
    desc: str,
) -> list[float]:
    n, m = sdf.shape
    history: list[float] = []
    bad = 0
    for _ in tqdm(range(iterations), desc=desc, leave=False, mininterval=2.0):
        sel = np.sort(rng.choice(n, size=min(batch_shapes, n), replace=False))
        pick = torch.from_numpy(rng.integers(0, m, size=(len(sel), cfg.points_per_shape)))
        sel_t = torch.from_numpy(sel)
        x = torch.gather(pts[sel_t], 1, pick[..., None].expand(-1, -1, 3))
        y = torch.gather(sdf[sel_t], 1, pick)
        z = latents[sel_t]
        spheres = decoder(z)
        loss = sdf_loss(union_sdf(x, spheres, cfg.smooth_k), y, cfg).mean()
        loss = loss + cfg.latent_reg * (z * z).sum(1).mean()
        if cfg.radius_reg > 0 and any(p.requires_grad for p in decoder.parameters()):
            loss = loss + cfg.radius_reg * ((spheres[..., 3] - decoder.template_radii) ** 2).mean() / cfg.near_band**2
        optimiser.zero_grad(set_to_none=True)
        if not torch.isfinite(loss):
            bad += 1
            if bad > max(10, iterations // 20):
                raise FuncGraspError(f"fit_primitives: {desc} diverged ({bad} non-finite losses)")
            continue
        loss.backward()
        optimiser.step()
        history.append(float(loss.detach()))
    return history


def fit_autodecoder(
    samples: Sequence[SdfSamples], cfg: FitPrimitivesConfig, seed: int
) -> tuple[SphereDecoder, np.ndarray, list[float]]:
    """Fit the shared decoder and one latent code per training shape.

    Parameters
    ----------
    samples : SDF samples of the training shapes (equal sample counts).
    seed : seeds the template subsampling, weight init, latent init and batches.

    Returns
    -------
    decoder, latents (n_shapes, latent_dim) float32, loss history (one value per step).
    """
    rng = np.random.default_rng(seed)
    template = template_spheres(samples, cfg.n_spheres, rng)
    decoder = build_decoder(template, cfg, int(rng.integers(2**31)))
    gen = torch.Generator().manual_seed(int(rng.integers(2**31)))
    latents = nn.Parameter(torch.randn(len(samples), cfg.latent_dim, generator=gen) * 0.01)
    opt = torch.optim.Adam([
        {"params": decoder.parameters(), "lr": cfg.lr},
        {"params": [latents], "lr": cfg.lr_latent},
    ])
    pts, sdf = _stack(samples)
    history = _optimise(decoder, latents, pts, sdf, cfg, rng, cfg.iterations, opt, cfg.shapes_per_batch, "fit decoder")
    return decoder, latents.detach().numpy().copy(), history


def fit_latents(
    decoder: SphereDecoder, samples: Sequence[SdfSamples], cfg: FitPrimitivesConfig, seed: int
) -> tuple[np.ndarray, list[float]]:
    """Fit a latent code per (test) shape with the decoder frozen; returns (n, latent_dim) and history.

    Adam is element-wise and each code only enters its own shape's loss, so fitting all shapes in
    one batch equals fitting them one by one.
    """
    rng = np.random.default_rng(seed)
    for p in decoder.parameters():
        p.requires_grad_(False)
    latents = nn.Parameter(torch.zeros(len(samples), decoder.latent_dim))
    opt = torch.optim.Adam([latents], lr=cfg.test_lr)
    pts, sdf = _stack(samples)
    try:
        history = _optimise(decoder, latents, pts, sdf, cfg, rng, cfg.test_iterations, opt, len(samples), "fit test codes")
    finally:
        for p in decoder.parameters():
            p.requires_grad_(True)
    return latents.detach().numpy().copy(), history


@torch.no_grad()
def decode(decoder: SphereDecoder, latents: np.ndarray) -> np.ndarray:
    """(n, latent_dim) codes -> (n, S, 4) float64 spheres (normalised centres, radii)."""
    z = torch.as_tensor(np.asarray(latents, dtype=np.float32))
    return decoder(z).double().numpy()


@torch.no_grad()
def shape_errors(spheres: np.ndarray, samples: Sequence[SdfSamples], cfg: FitPrimitivesConfig) -> dict[str, np.ndarray]:
    """Per-shape fit quality of decoded spheres against held SDF samples.

    Returns
    -------
    dict of (n,) float64: ``near_l1`` mean |pred - true| (normalised) over samples with |true| <
    near_band, ``sign_acc`` share of the uniform samples with the right inside/outside sign,
    ``iou`` inside-IoU on the uniform samples.
    """
    out = {"near_l1": [], "sign_acc": [], "iou": []}
    for sph, s in zip(spheres, samples):
        x = torch.from_numpy(s.points[None].astype(np.float32))
        pred = union_sdf(x, torch.from_numpy(sph[None].astype(np.float32)), cfg.smooth_k)[0].numpy()
        near = np.abs(s.sdf) < cfg.near_band
        out["near_l1"].append(float(np.abs(pred[near] - s.sdf[near]).mean()) if near.any() else math.nan)
        uni = slice(len(s.sdf) - cfg.n_uniform, None)
        pi, gi = pred[uni] < 0, s.sdf[uni] < 0
        out["sign_acc"].append(float((pi == gi).mean()))
        union = (pi | gi).sum()
        out["iou"].append(float((pi & gi).sum() / union) if union else math.nan)
    return {k: np.asarray(v, dtype=np.float64) for k, v in out.items()}


def closest_primitive(points: np.ndarray, spheres: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Label surface points with their closest sphere primitive.

    Parameters
    ----------
    points : (N, 3) surface points (same frame and units as the spheres).
    spheres : (S, 4) centres and radii.

    Returns
    -------
    labels : (N,) int64 index of the sphere whose surface is nearest, | ||p - c_j|| - r_j |.
    distance : (N,) float64 that distance.
    """
    p = np.asarray(points, dtype=np.float64)
    sph = np.asarray(spheres, dtype=np.float64)
    d = np.abs(np.linalg.norm(p[:, None, :] - sph[None, :, :3], axis=-1) - sph[None, :, 3])
    labels = np.argmin(d, axis=1)
    return labels, d[np.arange(len(p)), labels]


def save_decoder(path, decoder: SphereDecoder, cfg: FitPrimitivesConfig, object_ids: Sequence[str], latents: np.ndarray) -> None:
    """Write the decoder state dict with its config, training ids and codes (atomic)."""
    blob = {
        "state_dict": decoder.state_dict(),
        "config": asdict(cfg),
        "template": torch.cat([decoder.template_centres, decoder.template_radii[:, None]], 1).clone(),
        "object_ids": list(object_ids),
        "latents": torch.from_numpy(np.asarray(latents, dtype=np.float32)),
    }
    save_checkpoint(path, blob)


def load_decoder(path) -> tuple[SphereDecoder, FitPrimitivesConfig, dict]:
    """Read a decoder written by ``save_decoder``; a bad file is a one-line ``FuncGraspError``."""
    made_by = "dvc repro fit_primitives"
    blob = load_checkpoint(path, "sphere decoder", made_by, ("state_dict", "config", "template", "object_ids", "latents"))
    cfg = from_dict(FitPrimitivesConfig, blob["config"], f"{path}:config")
    try:
        dec = SphereDecoder(blob["template"].double().numpy(), cfg.latent_dim, cfg.hidden, cfg.layers)
    except (AttributeError, TypeError, ValueError, RuntimeError) as exc:
        raise FuncGraspError(f"{path}: not a sphere decoder (bad template: {type(exc).__name__}); rebuild it with `{made_by}`") from None
    dec = restore(dec, blob["state_dict"], path, "sphere decoder", made_by)
    return dec, cfg, blob
