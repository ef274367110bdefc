"""Shape completion: TSDF volume -> occupancy + 16-channel feature grid (after Xu et al. 2022).

A small 3D U-Net. Input (B, 2, R, R, R): TSDF and observed flag over the normalised canonical cube
(``fgcore.geometry.tsdf``). Encoder: three stride-2 convolutions (R -> R/8) with a 3x3x3 conv after
each; decoder: transposed convs with skip connections back to R. The last decoder layer (16
channels at R^3, concatenated with the input) is the feature grid that the grasp field samples
trilinearly. Two occupancy outputs read it:

- a 1x1x1 conv to coarse voxel logits at R^3 (an auxiliary loss: BCE + soft Dice against the
  voxelised target, bias at the occupancy prior);
- an implicit decoder (Convolutional Occupancy Networks style): an MLP from the trilinearly
  interpolated feature and the point's normalised coordinates to the occupancy logit at *any*
  point, trained with BCE on points sampled near the true surface and uniformly in the cube, with
  exact inside/outside labels. Mug and bowl walls (2.5-9 mm) are thinner than a 32^3 voxel of the
  normalised cube (5-11 mm), so the voxel head alone loses them; the decoder does not.

``complete`` evaluates the decoder at the voxel centres of an ``out_resolution``^3 grid (default
64): that probability grid is what ``ShapeField`` interpolates, meshes and differentiates.

Targets are the true object's occupancy *in the frame the TSDF was built in*, so a network fed
with an estimated pose learns to put the surface where the observation says it is.
"""

from __future__ import annotations

import functools
import logging

import numpy as np
import torch
from torch import nn
from tqdm import trange

from fgcore import transforms as tf
from fgcore.errors import FuncGraspError
from fgcore.geometry.metrics import occupancy_of_mesh
from fgcore.geometry.sampling import sample_surface
from fgcore.geometry.tsdf import voxel_centres

log = logging.getLogger(__name__)

FEATURES = 16
"""Channels of the feature grid exposed to the grasp field."""


def _conv(i: int, o: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv3d(i, o, 3, 1, 1), nn.ReLU())


class CompletionNet(nn.Module):
    """(B, 2, R, R, R) TSDF -> (logits (B, 1, R, R, R), features (B, 16, R, R, R)); R divisible by 8.

    ``decode(features, points)`` gives occupancy logits at (B, N, 3) normalised points.
    """

    def __init__(self, channels: int = 8, features: int = FEATURES, decoder_hidden: int = 64, out_resolution: int = 64):
        super().__init__()
        c = channels
        self.e1 = nn.Sequential(nn.Conv3d(2, c, 4, 2, 1), nn.ReLU(), _conv(c, c))
        self.e2 = nn.Sequential(nn.Conv3d(c, 2 * c, 4, 2, 1), nn.ReLU(), _conv(2 * c, 2 * c))
        self.e3 = nn.Sequential(nn.Conv3d(2 * c, 4 * c, 4, 2, 1), nn.ReLU(), _conv(4 * c, 4 * c))
        self.u2, self.d2 = nn.ConvTranspose3d(4 * c, 2 * c, 2, 2), _conv(4 * c, 2 * c)
        self.u1, self.d1 = nn.ConvTranspose3d(2 * c, c, 2, 2), _conv(2 * c, c)
        self.u0 = nn.ConvTranspose3d(c, features, 2, 2)
        self.d0 = nn.Sequential(nn.Conv3d(features + 2, features, 1), nn.ReLU())
        self.out = nn.Conv3d(features, 1, 1)
        nn.init.constant_(self.out.bias, -3.0)  # start at the occupancy prior (~5 %), not 50 %
        h = decoder_hidden
        self.decoder = nn.Sequential(nn.Linear(features + 3, h), nn.ReLU(), nn.Linear(h, h), nn.ReLU(),
                                     nn.Linear(h, h), nn.ReLU(), nn.Linear(h, 1))
        self.channels, self.features, self.out_resolution = channels, features, int(out_resolution)

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        a = self.e1(x)
        b = self.e2(a)
        c = self.e3(b)
        b2 = self.d2(torch.cat([self.u2(c), b], 1))
        a2 = self.d1(torch.cat([self.u1(b2), a], 1))
        feat = self.d0(torch.cat([self.u0(a2), x], 1))
        return self.out(feat), feat

    def decode(self, feat: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
        """(B, C, R, R, R) features, (B, N, 3) normalised points (x, y, z in the cube) -> (B, N) logits."""
        g = (2.0 * points[..., [2, 1, 0]])[:, :, None, None, :]  # grid_sample wants (z, y, x) order
        f = nn.functional.grid_sample(feat, g, mode="bilinear", padding_mode="border", align_corners=False)
        f = f[:, :, :, 0, 0].transpose(1, 2)  # (B, N, C)
        return self.decoder(torch.cat([f, 2.0 * points], -1))[..., 0]


def fine_occupancy(mesh, scale: float, res: int = 64) -> np.ndarray:
    """(res, res, res) float32 0/1 occupancy of a canonical mesh at voxel centres of the cube
    [-0.5, 0.5]^3 * ``scale`` (open3d ray-parity occupancy; metres)."""
    pts = (voxel_centres(res).reshape(-1, 3) * scale).astype(np.float32)
    return occupancy_of_mesh(mesh, pts).reshape(res, res, res).astype(np.float32)


@functools.lru_cache(maxsize=4)
def _subsample_points(res: int, sub: int) -> torch.Tensor:
    """(res^3 * sub^3, 3) float32 sub-sample points of every voxel (voxel-major) in the normalised cube."""
    off = (np.arange(sub) + 0.5) / sub - 0.5
    offs = np.stack(np.meshgrid(off, off, off, indexing="ij"), -1).reshape(-1, 3) / res
    return torch.from_numpy((voxel_centres(res).reshape(-1, 1, 3) + offs[None]).reshape(-1, 3).astype(np.float32))


def target_occupancy(fine: np.ndarray, scale_true: float, T_cam_obj_true: np.ndarray, T_cam_obj: np.ndarray,
                     scale: float, res: int = 32, threshold: float = 0.3, sub: int = 4) -> np.ndarray:
    """(res,)^3 float32 0/1 target occupancy of the true object in the frame of pose (T_cam_obj, scale).

    ``fine`` is ``fine_occupancy(mesh, scale_true)``; each target voxel averages ``sub``^3
    trilinear samples of it and is occupied when the average is >= ``threshold``.
    """
    pts = _subsample_points(res, sub)  # (res^3 * sub^3, 3) float32 normalised, cached
    A = torch.from_numpy(pose_to_true_affine(scale_true, T_cam_obj_true, T_cam_obj, scale))
    p_true = pts @ A[:, :3].T + A[:, 3]
    g = (2.0 * p_true[:, [2, 1, 0]]).reshape(1, 1, 1, -1, 3)
    vals = nn.functional.grid_sample(torch.from_numpy(np.ascontiguousarray(fine, np.float32))[None, None], g,
                                     mode="bilinear", padding_mode="zeros", align_corners=False).reshape(-1).numpy()
    frac = vals.reshape(-1, sub ** 3).mean(1)
    return (frac >= threshold).astype(np.float32).reshape(res, res, res)


def complete(model: CompletionNet, volume: np.ndarray, out_resolution: int | None = None,
             chunk: int = 65536) -> tuple[np.ndarray, np.ndarray]:
    """One (2, R, R, R) TSDF -> (occupancy probabilities (Q, Q, Q) float32 from the implicit decoder at
    the voxel centres of a Q^3 grid over the normalised cube, Q = ``out_resolution`` or the model's;
    features (16, R, R, R) float32)."""
    q = int(out_resolution or model.out_resolution)
    with torch.no_grad():
        _, feat = model(torch.from_numpy(np.ascontiguousarray(volume, np.float32))[None])
        pts = torch.from_numpy(voxel_centres(q).reshape(-1, 3).astype(np.float32))
        prob = torch.cat([torch.sigmoid(model.decode(feat, c[None])[0]) for c in pts.split(chunk)])
    return prob.reshape(q, q, q).numpy(), feat[0].numpy()


def object_points(mesh, scale: float, rng: np.random.Generator, n_near: int = 6000, n_uniform: int = 2000,
                  sigma: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    """Query points of one canonical mesh for the decoder loss, in its *true normalised* frame.

    Returns ((n_near + n_uniform, 3) float32 points: surface samples plus Gaussian noise (half of
    them ``sigma``, half ``4 sigma``, normalised units), then uniform points in the cube; and
    (n_near + n_uniform,) uint8 exact inside labels, open3d ray-parity occupancy).
    """
    surf, _ = sample_surface(mesh, n_near, int(rng.integers(2**31)))
    sig = np.where(np.arange(n_near) < n_near // 2, sigma, 4 * sigma)[:, None]
    near = surf / scale + rng.normal(size=(n_near, 3)) * sig
    pts = np.concatenate([near, rng.uniform(-0.5, 0.5, (n_uniform, 3))]).astype(np.float32)
    return pts, occupancy_of_mesh(mesh, pts * scale).astype(np.uint8)


def pose_to_true_affine(scale_true: float, T_cam_obj_true: np.ndarray, T_cam_obj: np.ndarray, scale: float) -> np.ndarray:
    """(3, 4) float32 [M | b]: pose-frame normalised points x -> true normalised M x + b."""
    T = tf.invert(T_cam_obj_true) @ T_cam_obj
    return np.concatenate([T[:3, :3] * (scale / scale_true), (T[:3, 3] / scale_true)[:, None]], 1).astype(np.float32)


def true_to_pose(points_true: np.ndarray, affine: np.ndarray) -> np.ndarray:
    """(N, 3) true normalised points -> the pose frame of ``affine`` ((3, 4) from ``pose_to_true_affine``)."""
    M, b = affine[:, :3].astype(np.float64), affine[:, 3].astype(np.float64)
    return ((points_true - b) @ np.linalg.inv(M).T).astype(np.float32)


def point_iou(model: CompletionNet, volume: np.ndarray, points: np.ndarray, inside: np.ndarray) -> float:
    """IoU of decoder occupancy (p >= 0.5) and ``inside`` at (N, 3) normalised points of the volume's frame."""
    with torch.no_grad():
        _, feat = model(torch.from_numpy(np.ascontiguousarray(volume, np.float32))[None])
        pred = model.decode(feat, torch.from_numpy(points)[None])[0].numpy() >= 0
    t = inside > 0
    union = (pred | t).sum()
    return float((pred & t).sum() / union) if union else float("nan")


def voxel_iou(prob: np.ndarray, target: np.ndarray) -> float:
    """IoU of (prob >= 0.5) and target > 0.5 over the grid (NaN if both empty)."""
    p, t = prob >= 0.5, target > 0.5
    union = (p | t).sum()
    return float((p & t).sum() / union) if union else float("nan")


def soft_dice_loss(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """1 - soft Dice of sigmoid(logits) and the 0/1 target, averaged over the batch (rewards overlap,
    so the network cannot settle on the all-empty grid of an imbalanced target)."""
    p = torch.sigmoid(logits).flatten(1)
    t = target.flatten(1)
    return (1 - (2 * (p * t).sum(1) + 1) / (p.sum(1) + t.sum(1) + 1)).mean()


def train_completion_net(volumes: np.ndarray, targets: np.ndarray, seed: int, iterations: int = 300,
                         batch_size: int = 6, channels: int = 8, lr: float = 3e-3, flip: bool = True,
                         pos_weight: float = 3.0, live=None, log_every: int = 10, points=None,
                         decoder_hidden: int = 64, out_resolution: int = 64, query_points: int = 2048,
                         point_weight: float = 1.0) -> CompletionNet:
    """Train ``CompletionNet`` on (M, 2, R, R, R) float16/32 volumes and (M, R, R, R) 0/1 targets.

    Voxel loss: BCE on logits (occupied voxels weighted by ``pos_weight``) + soft Dice. Decoder loss
    (when ``points`` is given): ``point_weight`` x BCE at ``query_points`` random query points per
    volume. ``points`` = (obj_points, obj_inside, example_object (M,) int, example_affine (M, 3, 4)):
    per object (P, 3) true-normalised points and (P,) 0/1 labels (``object_points``), and per
    example its object and its ``pose_to_true_affine``. Adam with cosine decay. ``flip`` mirrors y
    (the canonical frame's y -> -y is a symmetry of every category's distribution: mugs have the
    handle along +x). ``live`` (dvclive) gets train/loss, train/voxel_iou and train/point_iou
    every ``log_every`` iterations and at the last.
    """
    if len(volumes) == 0:
        raise FuncGraspError("train_completion: no training volumes")
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    model = CompletionNet(channels, decoder_hidden=decoder_hidden, out_resolution=out_resolution)
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, iterations)
    loss_fn = nn.BCEWithLogitsLoss(pos_weight=torch.tensor(float(pos_weight)))
    if points is not None:
        obj_pts, obj_in, ex_obj, ex_aff = points
        inv = [np.linalg.inv(a[:, :3].astype(np.float64)) for a in ex_aff]
    run = {"loss": 0.0, "voxel_iou": 0.0, "point_iou": 0.0}
    for it in trange(iterations, desc="train_completion", mininterval=5):
        idx = rng.integers(0, len(volumes), batch_size)
        x = torch.from_numpy(volumes[idx].astype(np.float32))
        y = torch.from_numpy(targets[idx].astype(np.float32))[:, None]
        flipped = flip and rng.random() < 0.5
        if flipped:
            x, y = x.flip(3), y.flip(3)
        logits, feat = model(x)
        loss = loss_fn(logits, y) + soft_dice_loss(logits, y)
        if points is not None:
            q, lab = [], []
            for i in idx:
                o = ex_obj[i]
                sel = rng.integers(0, len(obj_pts[o]), query_points)
                q.append((obj_pts[o][sel] - ex_aff[i][:, 3]) @ inv[i].T)
                lab.append(obj_in[o][sel])
            q = torch.from_numpy(np.stack(q).astype(np.float32))
            lab = torch.from_numpy(np.stack(lab).astype(np.float32))
            if flipped:
                q = q * torch.tensor([1.0, -1.0, 1.0])
            plog = model.decode(feat, q)
            loss = loss + point_weight * nn.functional.binary_cross_entropy_with_logits(plog, lab)
            with torch.no_grad():
                pp, tt = plog > 0, lab > 0.5
                run["point_iou"] += float((pp & tt).sum() / max(int((pp | tt).sum()), 1))
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        with torch.no_grad():
            p, t = logits > 0, y > 0.5
            run["voxel_iou"] += float((p & t).sum() / max(int((p | t).sum()), 1))
        run["loss"] += float(loss.detach())
        if (it + 1) % log_every == 0 or it + 1 == iterations:  # the last step too: every run has a curve
            if live is not None:
                for k, v in run.items():
                    if k != "point_iou" or points is not None:
                        live.log_metric(f"train/{k}", v / (it % log_every + 1))
                live.next_step()
            run = dict.fromkeys(run, 0.0)
    model.eval()
    return model
