"""Shape completion: TSDF volume -> occupancy grid + 16-channel feature grid (after Xu et al. 2022).

A small 3D U-Net. Input (B, 2, R, R, R): TSDF and observed flag over the normalised canonical cube
(``fgcore.geometry.tsdf``). Encoder: three stride-2 convolutions (R -> R/8) with a 3x3x3 conv after
each; decoder: transposed convs with skip connections back to R. The last decoder layer (16
channels at R^3, concatenated with the input) is the feature grid that the grasp field samples
trilinearly; a 1x1x1 conv maps it to occupancy logits.

Loss: BCE + soft Dice; the output bias starts at the occupancy prior.
Targets: the true object's occupancy *in the frame the TSDF was built in* (a voxel is occupied if
at least ``threshold`` of its 4^3 sub-samples lie inside the mesh), so a network fed with an
estimated pose learns to put the surface where the observation says it is.
"""

from __future__ import annotations

import functools
import logging

import numpy as np
import torch
from torch import nn

from fgcore import transforms as tf
from fgcore.errors import FuncGraspError
from fgcore.geometry.tsdf import voxel_centres

log = logging.getLogger(__name__)

FEATURES = 16
"""Channels of the feature grid exposed to the grasp field."""


def _conv(i: int, o: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv3d(i, o, 3, 1, 1), nn.ReLU())


class CompletionNet(nn.Module):
    """(B, 2, R, R, R) TSDF -> (logits (B, 1, R, R, R), features (B, 16, R, R, R)); R divisible by 8."""

    def __init__(self, channels: int = 8, features: int = FEATURES):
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
        self.channels, self.features = channels, features

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        a = self.e1(x)
        b = self.e2(a)
        c = self.e3(b)
        b2 = self.d2(torch.cat([self.u2(c), b], 1))
        a2 = self.d1(torch.cat([self.u1(b2), a], 1))
        feat = self.d0(torch.cat([self.u0(a2), x], 1))
        return self.out(feat), feat


def fine_occupancy(mesh, scale: float, res: int = 64) -> np.ndarray:
    """(res, res, res) float32 0/1 occupancy of a canonical mesh at voxel centres of the cube
    [-0.5, 0.5]^3 * ``scale`` (open3d ray-parity occupancy; metres)."""
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(np.asarray(mesh.vertices, np.float32)),
                        o3d.core.Tensor(np.asarray(mesh.faces, np.uint32)))
    pts = (voxel_centres(res).reshape(-1, 3) * scale).astype(np.float32)
    occ = scene.compute_occupancy(o3d.core.Tensor(pts), nsamples=3).numpy()
    return occ.reshape(res, res, res).astype(np.float32)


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
    T = tf.invert(T_cam_obj_true) @ T_cam_obj
    # normalised (pose frame) -> metric -> camera -> true metric -> true normalised, as one affine map
    M = torch.from_numpy((T[:3, :3] * (scale / scale_true)).astype(np.float32))
    b = torch.from_numpy((T[:3, 3] / scale_true).astype(np.float32))
    p_true = pts @ M.T + b
    g = (2.0 * p_true[:, [2, 1, 0]]).reshape(1, 1, 1, -1, 3)
    vals = nn.functional.grid_sample(torch.from_numpy(np.ascontiguousarray(fine, np.float32))[None, None], g,
                                     mode="bilinear", padding_mode="zeros", align_corners=False).reshape(-1).numpy()
    frac = vals.reshape(-1, sub ** 3).mean(1)
    return (frac >= threshold).astype(np.float32).reshape(res, res, res)


def complete(model: CompletionNet, volume: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One (2, R, R, R) TSDF -> (occupancy probabilities (R, R, R) float32, features (16, R, R, R) float32)."""
    with torch.no_grad():
        logits, feat = model(torch.from_numpy(np.ascontiguousarray(volume, np.float32))[None])
    return torch.sigmoid(logits[0, 0]).numpy(), feat[0].numpy()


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
                         pos_weight: float = 3.0, live=None, log_every: int = 10) -> CompletionNet:
    """Train ``CompletionNet`` on (M, 2, R, R, R) float16/32 volumes and (M, R, R, R) 0/1 targets.

    BCE on logits (occupied voxels weighted by ``pos_weight``) + soft Dice, Adam with cosine decay. ``flip`` mirrors y (the canonical frame's y -> -y is a
    symmetry of every category's distribution: mugs have the handle along +x). ``live`` (dvclive)
    gets train/loss and train/voxel_iou every ``log_every`` iterations.
    """
    from tqdm import trange

    if len(volumes) == 0:
        raise FuncGraspError("train_completion: no training volumes")
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    model = CompletionNet(channels)
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, iterations)
    loss_fn = nn.BCEWithLogitsLoss(pos_weight=torch.tensor(float(pos_weight)))
    run_loss, run_iou = 0.0, 0.0
    for it in trange(iterations, desc="train_completion", mininterval=5):
        idx = rng.integers(0, len(volumes), batch_size)
        x = torch.from_numpy(volumes[idx].astype(np.float32))
        y = torch.from_numpy(targets[idx].astype(np.float32))[:, None]
        if flip and rng.random() < 0.5:
            x, y = x.flip(3), y.flip(3)
        logits, _ = model(x)
        loss = loss_fn(logits, y) + soft_dice_loss(logits, y)
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        with torch.no_grad():
            p, t = logits > 0, y > 0.5
            run_iou += float((p & t).sum() / max(int((p | t).sum()), 1))
        run_loss += float(loss.detach())
        if (it + 1) % log_every == 0:
            if live is not None:
                live.log_metric("train/loss", run_loss / log_every)
                live.log_metric("train/voxel_iou", run_iou / log_every)
                live.next_step()
            run_loss, run_iou = 0.0, 0.0
    model.eval()
    return model
