"""Geometry fields for the NSGF: the callables it needs, without the geometry package.

The NSGF consumes three callables on (N, 3) float32 metric canonical points:
``features -> (N, F)``, ``occupancy -> (N,)`` in [0, 1], ``confidence -> (N,)``. The geometry
engineer's ``fgcore.geometry.field.ShapeField`` provides them from the completion network;
here are analytic fields (sphere, box: known answers for tests) and ``GridField`` (trilinear
occupancy / feature grids, e.g. a voxelised known mesh with zero features: the "no learned
features" ablation, and a stand-in when no completion model exists).
"""

from __future__ import annotations

import abc

import numpy as np
import torch
from scipy import ndimage
from torch.nn import functional as F

from fgcore.geometry.field import ShapeField


def occupancy_gradient_norm(occupancy_fn, points: torch.Tensor) -> torch.Tensor:
    """||d occupancy / d p||_2 at (N, 3) points -> (N,): the paper's shape-aware confidence."""
    with torch.enable_grad():
        x = points.detach().clone().requires_grad_(True)
        (g,) = torch.autograd.grad(occupancy_fn(x).sum(), x)
    return g.norm(dim=-1).detach()


class _Analytic(abc.ABC):
    """Occupancy sigmoid(-sdf / eps) of an analytic signed distance; fixed features."""

    def __init__(self, feature_dim: int = 16, eps: float = 5e-4, feature_seed: int | None = None) -> None:
        self.feature_dim = feature_dim
        self.eps = eps
        self._proj = None
        if feature_seed is not None:
            g = torch.Generator().manual_seed(feature_seed)
            self._proj = torch.randn(3, feature_dim, generator=g)

    @abc.abstractmethod
    def sdf(self, p: torch.Tensor) -> torch.Tensor:
        """(N, 3) points -> (N,) signed distance (negative inside)."""

    def occupancy(self, p: torch.Tensor) -> torch.Tensor:
        return torch.sigmoid(-self.sdf(p) / self.eps)

    def features(self, p: torch.Tensor) -> torch.Tensor:
        """Zeros, or a fixed random smooth function of p (``feature_seed``): (N, F)."""
        if self._proj is None:
            return torch.zeros(len(p), self.feature_dim, dtype=p.dtype)
        return torch.sin(10.0 * p @ self._proj.to(p.dtype))

    def confidence(self, p: torch.Tensor) -> torch.Tensor:
        return occupancy_gradient_norm(self.occupancy, p)


class SphereField(_Analytic):
    """A sphere of ``radius`` (m) at ``centre``."""

    def __init__(self, radius: float, centre=(0.0, 0.0, 0.0), **kw) -> None:
        super().__init__(**kw)
        self.radius = float(radius)
        self.centre = torch.as_tensor(centre, dtype=torch.float32)

    def sdf(self, p: torch.Tensor) -> torch.Tensor:
        return (p - self.centre.to(p.dtype)).norm(dim=-1) - self.radius


class BoxField(_Analytic):
    """An axis-aligned box with ``extents`` (m) centred at the origin."""

    def __init__(self, extents, **kw) -> None:
        super().__init__(**kw)
        self.half = 0.5 * torch.as_tensor(extents, dtype=torch.float32)

    def sdf(self, p: torch.Tensor) -> torch.Tensor:
        q = p.abs() - self.half.to(p.dtype)
        return q.clamp(min=0).norm(dim=-1) + q.max(dim=-1).values.clamp(max=0)


class CylinderField(_Analytic):
    """An upright (z) cylinder of ``radius`` and ``height`` (m) centred at the origin."""

    def __init__(self, radius: float, height: float, **kw) -> None:
        super().__init__(**kw)
        self.radius, self.half_h = float(radius), 0.5 * float(height)

    def sdf(self, p: torch.Tensor) -> torch.Tensor:
        d = torch.stack([p[:, :2].norm(dim=-1) - self.radius, p[:, 2].abs() - self.half_h], dim=-1)
        return d.clamp(min=0).norm(dim=-1) + d.max(dim=-1).values.clamp(max=0)


class GridField:
    """Trilinear occupancy (R, R, R) and feature (F, R, R, R) grids over the box [lo, hi] (m).

    Grids are indexed [x, y, z]; queries outside the box read occupancy 0 and zero features.
    """

    def __init__(self, occupancy: np.ndarray, features: np.ndarray | None, lo, hi) -> None:
        occ = torch.as_tensor(np.asarray(occupancy, dtype=np.float32))
        self._occ = occ.permute(2, 1, 0)[None, None].contiguous()  # (1, 1, Z, Y, X)
        feat = np.zeros((0,) + occ.shape, np.float32) if features is None else np.asarray(features, np.float32)
        self._feat = torch.as_tensor(feat).permute(0, 3, 2, 1)[None].contiguous()
        self.lo = torch.as_tensor(np.asarray(lo, np.float32))
        self.hi = torch.as_tensor(np.asarray(hi, np.float32))
        self.feature_dim = int(feat.shape[0])

    def _sample(self, grid: torch.Tensor, p: torch.Tensor) -> torch.Tensor:
        u = 2.0 * (p - self.lo) / (self.hi - self.lo) - 1.0
        out = F.grid_sample(grid, u.to(grid.dtype)[None, None, None], mode="bilinear", padding_mode="zeros", align_corners=True)
        return out[0, :, 0, 0].T  # (N, C)

    def occupancy(self, p: torch.Tensor) -> torch.Tensor:
        return self._sample(self._occ, p)[:, 0]

    def features(self, p: torch.Tensor) -> torch.Tensor:
        if self.feature_dim == 0:
            return torch.zeros(len(p), 0)
        return self._sample(self._feat, p)

    def confidence(self, p: torch.Tensor) -> torch.Tensor:
        return occupancy_gradient_norm(self.occupancy, p)

    @classmethod
    def from_mesh(cls, mesh, resolution: int = 64, padding: float = 0.1, feature_dim: int = 16) -> "GridField":
        """Voxelise a watertight-ish mesh (``mesh_occupancy_grid`` on the padded bounds); zero features."""
        lo, hi = mesh.bounds
        pad = padding * (hi - lo).max()
        lo, hi = lo - pad, hi + pad
        occ = mesh_occupancy_grid(mesh, lo, hi, resolution, centres=False)
        feat = np.zeros((feature_dim,) + occ.shape, np.float32)
        return cls(occ, feat, lo, hi)


def mesh_occupancy_grid(mesh, lo: np.ndarray, hi: np.ndarray, resolution: int, centres: bool) -> np.ndarray:
    """(R, R, R) smoothed occupancy of ``mesh`` on a grid over [lo, hi], indexed [x, y, z].

    Inside test at the grid points, then a signed distance transform: occupancy =
    sigmoid(-sdf / (0.5 voxel)), so 0.5 lies on the surface to about half a voxel.
    ``centres``: points at voxel centres (grid_sample align_corners=False) instead of corners.
    """
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    if centres:
        axes = [lo[i] + (np.arange(resolution) + 0.5) * (hi[i] - lo[i]) / resolution for i in range(3)]
    else:
        axes = [np.linspace(lo[i], hi[i], resolution) for i in range(3)]
    g = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    inside = mesh.contains(g).reshape((resolution,) * 3)
    vox = np.array([a[1] - a[0] for a in axes])
    d_out = ndimage.distance_transform_edt(~inside, sampling=vox)
    d_in = ndimage.distance_transform_edt(inside, sampling=vox)
    h = 0.5 * vox.min()
    sdf = np.where(inside, h - d_in, d_out - h)
    return (1.0 / (1.0 + np.exp(np.clip(sdf / h, -50, 50)))).astype(np.float32)


def mesh_shape_field(mesh, resolution: int = 64, feature_dim: int = 16):
    """A ``fgcore.geometry.field.ShapeField`` of a known mesh without the completion network:
    voxelised occupancy over the normalised cube, zero features (the ``geometry: mesh`` ablation;
    it saves / loads like any ShapeField, so transfer can use it)."""
    s = float(np.linalg.norm(mesh.extents))
    occ = mesh_occupancy_grid(mesh, np.full(3, -0.5 * s), np.full(3, 0.5 * s), resolution, centres=True)
    feat = np.zeros((feature_dim,) + occ.shape, np.float32)
    return ShapeField(occ, feat, s, np.eye(4), T_cam_obj_true=np.eye(4), scale_true=s)
