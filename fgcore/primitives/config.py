"""Typed configs of the ``fit_primitives`` and ``train_segmentation`` params.yaml sections.

Lengths marked *normalised* are in the normalised canonical frame ``x_norm = x_canon / s``
(s = bbox diagonal, so a shape has unit diagonal); everything else is metres or a count.
Load with ``fgcore.config.load_stage("params.yaml", "fit_primitives", FitPrimitivesConfig)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

from fgcore.config import check


@dataclass(frozen=True)
class FitPrimitivesConfig:
    """The sphere auto-decoder (DualSDF-style coarse model) fitted per category."""

    n_spheres: int = 256
    """Sphere primitives per shape N_S (paper: 256)."""
    latent_dim: int = 32
    """Size of the per-shape latent code (nn.Embedding row)."""
    hidden: int = 256
    """Width of the decoder MLP's hidden layers."""
    layers: int = 3
    """Hidden layers of the decoder MLP."""
    smooth_k: float = 0.004
    """Smooth-minimum temperature k (normalised): d = -k logsumexp(-d_i / k)."""
    clamp: float = 0.1
    """SDF values are clamped to [-clamp, clamp] (normalised) in the L1 loss."""
    near_band: float = 0.02
    """Samples with |true SDF| below this (normalised) count as near the surface."""
    near_weight: float = 4.0
    """Loss weight of near-surface samples (others weigh 1)."""
    latent_reg: float = 1.0e-3
    """Weight of the latent-code prior ||z||^2 (auto-decoder regulariser)."""
    radius_reg: float = 1.0e-3
    """Weight pulling each sphere's radius towards its template radius (keeps unused spheres sane)."""
    iterations: int = 600
    """Optimiser steps of the category fit (decoder and training latents together)."""
    shapes_per_batch: int = 8
    """Training shapes per step."""
    points_per_shape: int = 1024
    """SDF samples per shape per step."""
    lr: float = 3.0e-3
    """Adam learning rate of the decoder."""
    lr_latent: float = 5.0e-3
    """Adam learning rate of the latent codes."""
    test_iterations: int = 150
    """Steps of the frozen-decoder latent fit of each test shape."""
    test_lr: float = 1.0e-2
    """Adam learning rate of the test latent fit."""
    n_near: int = 6000
    """Near-surface SDF samples per shape (surface points plus Gaussian offsets)."""
    n_uniform: int = 3000
    """SDF samples uniform in the cube [-cube, cube]^3 (normalised) per shape."""
    cube: float = 0.55
    """Half-size of the sampling cube (normalised; the shape's bbox fits in [-0.5, 0.5]^3)."""
    sigma_near: float = 0.005
    """Std of the small Gaussian surface offsets (normalised); half the near samples."""
    sigma_far: float = 0.03
    """Std of the large Gaussian surface offsets (normalised); the other half."""
    bandwidth: float = 0.06
    """Mean Shift bandwidth (normalised) of the stored ``surface_centre`` of each primitive."""
    label_points: int = 4096
    """Surface points per shape labelled with their closest primitive (segmentation data)."""
    max_error: float = 0.03
    """A shape whose mean near-surface |SDF error| (normalised) exceeds this counts as diverged."""
    min_area: float = 1.0e-5
    """Meshes with less surface area (m^2) are too small to sample and are skipped."""
    plot_instances: int = 8
    """Instances shown in the colour-coded primitives PNG."""
    max_train_shapes: Optional[int] = None
    """Use at most this many training shapes (None: all)."""

    def validate(self) -> None:
        check(self.n_spheres >= 1, "n_spheres", "must be >= 1")
        check(self.latent_dim >= 1, "latent_dim", "must be >= 1")
        check(self.hidden >= 8, "hidden", "must be >= 8")
        check(self.layers >= 1, "layers", "must be >= 1")
        check(self.smooth_k > 0, "smooth_k", "must be > 0")
        check(self.clamp > 0, "clamp", "must be > 0")
        check(self.near_band > 0, "near_band", "must be > 0")
        check(self.near_weight > 0, "near_weight", "must be > 0")
        check(self.latent_reg >= 0, "latent_reg", "must be >= 0")
        check(self.radius_reg >= 0, "radius_reg", "must be >= 0")
        check(self.iterations >= 1, "iterations", "must be >= 1")
        check(self.shapes_per_batch >= 1, "shapes_per_batch", "must be >= 1")
        check(self.points_per_shape >= 16, "points_per_shape", "must be >= 16")
        check(self.lr > 0, "lr", "must be > 0")
        check(self.lr_latent > 0, "lr_latent", "must be > 0")
        check(self.test_iterations >= 1, "test_iterations", "must be >= 1")
        check(self.test_lr > 0, "test_lr", "must be > 0")
        check(self.n_near >= 16, "n_near", "must be >= 16")
        check(self.n_uniform >= 16, "n_uniform", "must be >= 16")
        check(self.cube >= 0.5, "cube", "must be >= 0.5 (the normalised bbox half-size)")
        check(self.sigma_near > 0 and self.sigma_far > 0, "sigma_near", "sigmas must be > 0")
        check(self.bandwidth > 0, "bandwidth", "must be > 0")
        check(self.label_points >= 64, "label_points", "must be >= 64")
        check(self.max_error > 0, "max_error", "must be > 0")
        check(self.min_area >= 0, "min_area", "must be >= 0")
        check(self.plot_instances >= 1, "plot_instances", "must be >= 1")
        check(self.max_train_shapes is None or self.max_train_shapes >= 1, "max_train_shapes", "must be >= 1 or null")


@dataclass(frozen=True)
class TrainSegmentationConfig:
    """The point part-segmentation network predicting primitive labels (paper: modified 3D-GCN)."""

    iterations: int = 400
    """Adam steps (paper profile: 10000)."""
    batch_size: int = 8
    """Shapes per step (paper profile: 12)."""
    lr: float = 5.0e-4
    """Adam learning rate (paper: 0.0005)."""
    n_points: int = 2048
    """Surface points per input cloud (paper: 2048)."""
    k: int = 10
    """Neighbours of each point in the EdgeConv layers."""
    width: int = 32
    """Channels of the EdgeConv layers (the global feature has 4x this)."""
    noise: float = 0.004
    """Std of the Gaussian jitter added to training inputs (normalised)."""
    bandwidth: float = 0.06
    """Mean Shift bandwidth (normalised: multiplied by the cloud's bbox diagonal)."""
    log_every: int = 20
    """Steps between dvclive log points of the training loss."""
    eval_every: int = 100
    """Steps between evaluations on the test shapes (dvclive curves)."""

    def validate(self) -> None:
        check(self.iterations >= 1, "iterations", "must be >= 1")
        check(self.batch_size >= 1, "batch_size", "must be >= 1")
        check(self.lr > 0, "lr", "must be > 0")
        check(self.n_points >= 32, "n_points", "must be >= 32")
        check(1 <= self.k < self.n_points, "k", "must be in [1, n_points)")
        check(self.width >= 8, "width", "must be >= 8")
        check(self.noise >= 0, "noise", "must be >= 0")
        check(self.bandwidth > 0, "bandwidth", "must be > 0")
        check(self.log_every >= 1, "log_every", "must be >= 1")
        check(self.eval_every >= 1, "eval_every", "must be >= 1")
