"""Category-level 7-DoF pose (R, t, s) from the segmented partial cloud (stands in for GenPose).

A PointNet regresses the pose directly. The cloud (camera frame, metres) is centred at its
centroid ``c`` and divided by its RMS radius ``r``; the network also sees the viewing direction
``c / |c|``. Its 10 outputs are the canonical up axis z and front axis x in the camera (6-D
rotation, Gram-Schmidt with z first), the object centre offset ``(t - c) / r`` and ``log(s / r)``.

Symmetry: bowls and bottles are (nearly) rotation-symmetric about their canonical z axis, so their
rotation loss and error compare only the up axis; mugs (handle along +x) compare the full
rotation. The pose maps metric canonical points into the camera: ``x_cam = R x_canon + t``, and
``s`` is the bbox diagonal (m).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import torch
from scipy.spatial.transform import Rotation
from torch import nn
from tqdm import trange

from fgcore import transforms as tf
from fgcore.categories import BUILTIN, Category
from fgcore.errors import FuncGraspError

log = logging.getLogger(__name__)

class BadViewError(FuncGraspError):
    """A view the geometry cannot use; ``reason`` is a short key for counting failures."""

    def __init__(self, message: str, reason: str) -> None:
        super().__init__(message)
        self.reason = reason


def is_symmetric(category: str, registry: Mapping[str, Category] | None = None) -> bool:
    """The registry's ``symmetric`` (rotation about the canonical z axis is ambiguous: compared
    only by the up axis); ``registry`` None: the built-ins; a category not in it is not."""
    spec = (BUILTIN if registry is None else registry).get(category)
    return bool(spec is not None and spec.symmetric)


class PoseNet(nn.Module):
    """PointNet: (B, N, 3) normalised points + (B, 3) view ray -> (B, 10) raw pose outputs."""

    def __init__(self, width: int = 64):
        super().__init__()
        self.point_mlp = nn.Sequential(
            nn.Conv1d(3, width // 2, 1), nn.ReLU(), nn.Conv1d(width // 2, width, 1), nn.ReLU(),
            nn.Conv1d(width, 2 * width, 1), nn.ReLU())
        self.head = nn.Sequential(nn.Linear(2 * width + 3, 2 * width), nn.ReLU(),
                                  nn.Linear(2 * width, width), nn.ReLU(), nn.Linear(width, 10))
        self.width = width

    def forward(self, points: torch.Tensor, ray: torch.Tensor) -> torch.Tensor:
        feat = self.point_mlp(points.transpose(1, 2)).max(dim=2).values
        return self.head(torch.cat([feat, ray], dim=1))


def pose_net_input(cloud: np.ndarray, n_points: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, float]:
    """The pose network's input: (M, 3) camera points -> ((n_points, 3) float32 centred / r,
    centroid (3,), radius r (m)); not the bbox normaliser of ``primitives.segnet.normalise_cloud``.

    Points are drawn with replacement only when M < n_points.
    """
    idx = rng.choice(len(cloud), n_points, replace=len(cloud) < n_points)
    pts = np.asarray(cloud, np.float64)[idx]
    c = np.asarray(cloud, np.float64).mean(axis=0)
    r = float(np.sqrt(((pts - c) ** 2).sum(axis=1).mean())) + 1e-9
    return ((pts - c) / r).astype(np.float32), c, r


def rot6d_to_matrix(z_raw: torch.Tensor, x_raw: torch.Tensor) -> torch.Tensor:
    """(B, 3) raw up axis and (B, 3) raw front axis -> (B, 3, 3) rotations with columns (x, y, z)."""
    z = nn.functional.normalize(z_raw, dim=1)
    x = nn.functional.normalize(x_raw - (x_raw * z).sum(1, keepdim=True) * z, dim=1)
    y = torch.cross(z, x, dim=1)
    return torch.stack([x, y, z], dim=2)


def decode(out: torch.Tensor, centroid: torch.Tensor, radius: torch.Tensor):
    """(B, 10) outputs, (B, 3) centroids, (B,) radii -> R (B, 3, 3), t (B, 3) m, s (B,) m."""
    R = rot6d_to_matrix(out[:, 0:3], out[:, 3:6])
    t = centroid + radius[:, None] * out[:, 6:9]
    s = radius * torch.exp(out[:, 9])
    return R, t, s


def pose_loss(R: torch.Tensor, t: torch.Tensor, s: torch.Tensor, R_true: torch.Tensor, t_true: torch.Tensor,
              s_true: torch.Tensor, radius: torch.Tensor, symmetric: bool) -> torch.Tensor:
    """Symmetry-aware pose loss, a scalar.

    Rotation: squared distance of the up axes (column 2), plus of the front axes (column 0) unless
    ``symmetric``; so for a symmetric category it is invariant to ``R_true @ Rz(theta)``.
    Translation: L1 of the centre error in units of the cloud radius. Scale: |log s - log s_true|.
    """
    rot = ((R[:, :, 2] - R_true[:, :, 2]) ** 2).sum(1)
    if not symmetric:
        rot = rot + ((R[:, :, 0] - R_true[:, :, 0]) ** 2).sum(1)
    trans = ((t - t_true).abs().sum(1)) / radius
    scale = (torch.log(s) - torch.log(s_true)).abs()
    return (rot + trans + scale).mean()


def rotation_error_deg(R: np.ndarray, R_true: np.ndarray, symmetric: bool) -> np.ndarray:
    """(B, 3, 3) x2 -> (B,) degrees: up-axis angle if ``symmetric`` else the geodesic angle."""
    R, R_true = np.asarray(R, float).reshape(-1, 3, 3), np.asarray(R_true, float).reshape(-1, 3, 3)
    if symmetric:
        cos = np.einsum("bi,bi->b", R[:, :, 2], R_true[:, :, 2])
    else:
        cos = (np.einsum("bij,bij->b", R, R_true) - 1) / 2
    return np.degrees(np.arccos(np.clip(cos, -1, 1)))


@dataclass
class PoseErrors:
    """Per-view pose errors: rotation (deg, symmetry-aware), translation (cm), scale (%)."""

    rot_deg: np.ndarray
    trans_cm: np.ndarray
    scale_pct: np.ndarray
    up_deg: np.ndarray | None = None
    """Angle between the estimated and true up axes (deg): the tilt part, for every category."""

    def summary(self) -> dict:
        """Means, medians and the share within 5 deg and 5 cm (``within_5deg_5cm``)."""
        ok = (self.rot_deg <= 5) & (self.trans_cm <= 5)
        return {"rot_deg_mean": float(np.mean(self.rot_deg)), "rot_deg_median": float(np.median(self.rot_deg)),
                "trans_cm_mean": float(np.mean(self.trans_cm)), "trans_cm_median": float(np.median(self.trans_cm)),
                "scale_pct_mean": float(np.mean(self.scale_pct)), "within_5deg_5cm": float(np.mean(ok)),
                "within_10deg_2cm": float(np.mean((self.rot_deg <= 10) & (self.trans_cm <= 2))),
                "up_deg_mean": float(np.mean(self.up_deg)) if self.up_deg is not None else None,
                "n_views": int(len(self.rot_deg))}


def pose_errors(T: np.ndarray, s: np.ndarray, T_true: np.ndarray, s_true: np.ndarray, symmetric: bool) -> PoseErrors:
    """(B, 4, 4) estimated / true T_cam_obj and (B,) scales -> ``PoseErrors``."""
    T, T_true = np.asarray(T).reshape(-1, 4, 4), np.asarray(T_true).reshape(-1, 4, 4)
    rot = rotation_error_deg(T[:, :3, :3], T_true[:, :3, :3], symmetric)
    trans = 100 * np.linalg.norm(T[:, :3, 3] - T_true[:, :3, 3], axis=1)
    scale = 100 * np.abs(np.asarray(s) / np.asarray(s_true) - 1)
    up = rotation_error_deg(T[:, :3, :3], T_true[:, :3, :3], True)
    return PoseErrors(rot, trans, scale, up)


def check_cloud(cloud: np.ndarray, min_points: int, name: str) -> np.ndarray:
    """Return ``cloud`` as (N, 3) float64 or raise ``FuncGraspError`` naming the view ``name``."""
    cloud = np.asarray(cloud, dtype=np.float64)
    if cloud.ndim != 2 or cloud.shape[1:] != (3,):
        raise BadViewError(f"{name}: partial cloud must be (N, 3), got {cloud.shape}", "bad shape")
    if not np.isfinite(cloud).all():
        raise BadViewError(f"{name}: partial cloud has {int((~np.isfinite(cloud)).any(1).sum())} NaN/inf points", "NaN")
    if len(cloud) == 0:
        raise BadViewError(f"{name}: empty partial cloud (empty mask or no valid depth)", "empty cloud")
    if len(cloud) < min_points:
        raise BadViewError(f"{name}: partial cloud has {len(cloud)} points, need >= {min_points}", "too few points")
    return cloud


@torch.no_grad()
def estimate_pose(model: PoseNet, cloud: np.ndarray, n_points: int = 256, seed: int = 0) -> tuple[np.ndarray, float]:
    """One cloud (N, 3) camera frame -> (T_cam_obj (4, 4) rigid, s (m)); deterministic for a seed."""
    pts, c, r = pose_net_input(cloud, n_points, np.random.default_rng(seed))
    ray = c / np.linalg.norm(c)
    out = model(torch.from_numpy(pts)[None], torch.tensor(ray, dtype=torch.float32)[None])
    R, t, s = decode(out.double(), torch.tensor(c)[None], torch.tensor([r], dtype=torch.float64))
    return tf.make_transform(R[0].numpy(), t[0].numpy()), float(s[0])


def random_rotations(rng: np.random.Generator, n: int, max_deg: float) -> np.ndarray:
    """(n, 3, 3) rotations about random axes by angles uniform in [0, max_deg] degrees."""
    axes = rng.normal(size=(n, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    ang = np.radians(rng.uniform(0, max_deg, n))
    return Rotation.from_rotvec(axes * ang[:, None]).as_matrix()


def make_batch(samples: list[dict], idx: np.ndarray, n_points: int, rng: np.random.Generator,
               aug_deg: float = 0.0, jitter: float = 0.0) -> dict:
    """Stack samples[idx] (dicts with cloud (M, 3), T_cam_obj (4, 4), scale) into torch tensors.

    ``aug_deg`` rotates each cloud and its pose about the camera centre (an exact augmentation:
    the visible surface stays the visible surface); ``jitter`` adds Gaussian noise (m) to points.
    """
    Q = random_rotations(rng, len(idx), aug_deg) if aug_deg > 0 else np.repeat(np.eye(3)[None], len(idx), 0)
    pts, cs, rs, Rs, ts, ss = [], [], [], [], [], []
    for q, i in zip(Q, idx):
        smp = samples[i]
        cloud = smp["cloud"] @ q.T
        if jitter > 0:
            cloud = cloud + rng.normal(0, jitter, cloud.shape)
        p, c, r = pose_net_input(cloud, n_points, rng)
        pts.append(p), cs.append(c), rs.append(r)
        Rs.append(q @ smp["T_cam_obj"][:3, :3]), ts.append(q @ smp["T_cam_obj"][:3, 3]), ss.append(smp["scale"])
    c = np.stack(cs)
    return {"points": torch.from_numpy(np.stack(pts)), "ray": torch.tensor(c / np.linalg.norm(c, axis=1, keepdims=True), dtype=torch.float32),
            "centroid": torch.tensor(c, dtype=torch.float32), "radius": torch.tensor(rs, dtype=torch.float32),
            "R": torch.tensor(np.stack(Rs), dtype=torch.float32), "t": torch.tensor(np.stack(ts), dtype=torch.float32),
            "s": torch.tensor(ss, dtype=torch.float32)}


def train_pose_net(samples: list[dict], symmetric: bool, seed: int, iterations: int = 600, batch_size: int = 32,
                   n_points: int = 256, width: int = 64, lr: float = 1e-3, aug_deg: float = 15.0,
                   jitter: float = 0.001, live=None, log_every: int = 50) -> PoseNet:
    """Train a ``PoseNet`` on samples (dicts: cloud (M, 3) camera m, T_cam_obj (4, 4), scale s).

    Adam with cosine decay; ``live`` (a dvclive.Live or None) receives train/loss every
    ``log_every`` iterations and at the last (the mean loss since the previous point).
    """
    if not samples:
        raise FuncGraspError("train_pose: no training views")
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    model = PoseNet(width)
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, iterations)
    running = 0.0
    for it in trange(iterations, desc="train_pose", mininterval=5):
        idx = rng.integers(0, len(samples), batch_size)
        b = make_batch(samples, idx, n_points, rng, aug_deg, jitter)
        R, t, s = decode(model(b["points"], b["ray"]), b["centroid"], b["radius"])
        loss = pose_loss(R, t, s, b["R"], b["t"], b["s"], b["radius"], symmetric)
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        running += float(loss.detach())
        if (it + 1) % log_every == 0 or it + 1 == iterations:  # the last step too: every run has a curve
            if live is not None:
                live.log_metric("train/loss", running / (it % log_every + 1))
                live.next_step()
            running = 0.0
    model.eval()
    return model


def evaluate_pose(model: PoseNet, samples: list[dict], symmetric: bool, n_points: int = 256) -> PoseErrors:
    """Pose errors of ``model`` on samples (dicts as in ``train_pose_net``)."""
    Ts, ss = zip(*[estimate_pose(model, smp["cloud"], n_points) for smp in samples]) if samples else ((), ())
    return pose_errors(np.array(Ts).reshape(-1, 4, 4), np.array(ss), np.array([smp["T_cam_obj"] for smp in samples]).reshape(-1, 4, 4),
                       np.array([smp["scale"] for smp in samples]), symmetric)
