"""Fixtures for the geometry tests: tiny procedural scenes and oracle test doubles."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import trimesh

from fgcore.geometry import pose as gpose
from fgcore.geometry import synth
from fgcore.render.camera import object_on_table
from fgcore.render.raycast import render_depth
from fgcore.transforms import look_at


class OraclePose(torch.nn.Module):
    """A stand-in pose model that returns the raw outputs decoding to a given (T_cam_obj, s)."""

    def __init__(self, T: np.ndarray, s: float, cloud: np.ndarray, n_points: int = 256):
        super().__init__()
        _, c, r = gpose.pose_net_input(cloud, n_points, np.random.default_rng(0))
        out = np.concatenate([T[:3, 2], T[:3, 0], (T[:3, 3] - c) / r, [np.log(s / r)]])
        self.out = torch.tensor(out, dtype=torch.float32)[None]

    def forward(self, points, ray):
        return self.out.repeat(points.shape[0], 1)


class HullCompletion(torch.nn.Module):
    """A stand-in completion model: occupied where the TSDF is negative or unobserved-behind."""

    out_resolution = 32

    @staticmethod
    def _logits(tsdf, obs):
        return torch.where(obs > 0.5, -8.0 * tsdf, torch.full_like(tsdf, 4.0))

    def forward(self, x):
        return self._logits(x[:, :1], x[:, 1:2]), torch.cat([x] * 8, dim=1)

    def decode(self, feat, points):
        """The same rule at (B, N, 3) points, on the nearest voxel's TSDF (as CompletionNet.decode's contract)."""
        g = (2.0 * points[..., [2, 1, 0]])[:, :, None, None, :]
        v = torch.nn.functional.grid_sample(feat[:, :2], g, mode="nearest", padding_mode="border", align_corners=False)
        return self._logits(v[:, 0, :, 0, 0], v[:, 1, :, 0, 0])


@pytest.fixture(scope="session")
def sphere_mesh() -> trimesh.Trimesh:
    return trimesh.creation.icosphere(subdivisions=4, radius=0.05)


@pytest.fixture(scope="session")
def sphere_view(sphere_mesh):
    K = synth.intrinsics(320, 240)
    T_world_obj = object_on_table(sphere_mesh.bounds, 0.3, np.zeros(2))
    T_world_cam = look_at(np.array([0.35, -0.2, 0.3]), T_world_obj[:3, 3])
    depth, mask = render_depth(sphere_mesh, K, 320, 240, T_world_cam, T_world_obj, table=None)
    from fgcore.views import View

    return View(view_id="sphere/0", depth=depth, K=K, T_world_cam=T_world_cam, mask=mask, T_world_obj=T_world_obj,
                object_id="sphere", category="bowl")
