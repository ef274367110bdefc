"""The NSGF network (paper Sec. III-B / implementation details).

An 8-layer SIREN trunk maps (normalised canonical point (3,) + geometric feature (16,)) to a
128-d feature; two 4-layer SIREN heads give the 6-D rotation (Zhou et al. 2019: two 3-vectors,
Gram-Schmidt -> approach a and tangential t, baseline b = t x a) and the coarse width; a third
4-layer SIREN head gives the validity logit q (q > 0: valid).

Inputs are in the *normalised* canonical frame ``x_norm = x_canon / scale`` (scale = bbox
diagonal, docs/DESIGN.md); widths are metric (m). Saved as a ``.pt`` dict holding the state dict
and the ``NSGFConfig`` it was built from.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import torch
from torch import nn

from fgcore.checkpoint import load_checkpoint, restore, save_checkpoint
from fgcore.config import check, from_dict
from fgcore.nsgf.siren import OMEGA_0, siren_mlp

FORMAT = "funcgrasp.nsgf/v1"


@dataclass(frozen=True)
class NSGFConfig:
    """Architecture of the NSGF (the paper's sizes are the defaults where it gives them)."""

    feature_dim: int = 16
    """Size of the geometric feature interpolated from the completion network."""
    trunk_layers: int = 8
    """SIREN layers of the trunk."""
    trunk_hidden: int = 128
    """Hidden width of the trunk (the paper gives only its 128-d output)."""
    trunk_out: int = 128
    """Size of the trunk's output feature."""
    head_layers: int = 4
    """SIREN layers of each head (rotation, width, validity)."""
    head_hidden: int = 64
    """Hidden width of the heads (not given in the paper)."""
    omega_0: float = OMEGA_0
    """SIREN frequency factor."""
    max_width: float = 0.08
    """Coarse width = max_width * sigmoid(raw) (m): the gripper's maximum opening."""

    def validate(self) -> None:
        check(self.feature_dim >= 0, "feature_dim", "must be >= 0")
        check(self.trunk_layers >= 1, "trunk_layers", "must be >= 1")
        check(self.head_layers >= 1, "head_layers", "must be >= 1")
        check(self.trunk_hidden >= 1 and self.trunk_out >= 1 and self.head_hidden >= 1, "trunk_hidden", "widths must be >= 1")
        check(self.omega_0 > 0, "omega_0", "must be > 0")
        check(self.max_width > 0, "max_width", "must be > 0")


class NSGFOutput(NamedTuple):
    """Per-point NSGF outputs, all (N, ...) float32 tensors in the canonical frame."""

    logit: torch.Tensor
    """(N,) validity logit q."""
    approach: torch.Tensor
    """(N, 3) unit approach a (gripper +z)."""
    tangential: torch.Tensor
    """(N, 3) unit tangential t (gripper +y), orthogonal to a."""
    baseline: torch.Tensor
    """(N, 3) unit baseline b = t x a (gripper +x, from the left contact p towards p')."""
    width: torch.Tensor
    """(N,) coarse width w_coarse (m)."""


def rotation_6d_to_frame(x6: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Zhou et al.'s 6-D representation -> orthonormal (a, t, b).

    Parameters
    ----------
    x6 : (N, 6) two 3-vectors (approach first, tangential second); need not be unit or orthogonal.

    Returns
    -------
    a, t, b : (N, 3) each: a = x6[:, :3] normalised, t = Gram-Schmidt of x6[:, 3:] against a,
    b = t x a, so (b, t, a) are the columns of a rotation (gripper x, y, z).
    """
    a = nn.functional.normalize(x6[:, :3], dim=-1, eps=1e-8)
    v = x6[:, 3:]
    t = nn.functional.normalize(v - (a * v).sum(-1, keepdim=True) * a, dim=-1, eps=1e-8)
    b = torch.cross(t, a, dim=-1)
    return a, t, b


def frame_to_rotation_6d(a: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    """(N, 3) approach and tangential -> (N, 6) representation (inverse of ``rotation_6d_to_frame``)."""
    return torch.cat([a, t], dim=-1)


def frame_matrix(a: torch.Tensor, t: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """(N, 3) a, t, b -> (N, 3, 3) rotation R_obj_gripper with columns (b, t, a)."""
    return torch.stack([b, t, a], dim=-1)


class NSGF(nn.Module):
    """The Neural Surface Grasping Field network.

    ``forward(points_norm (N, 3), features (N, feature_dim)) -> NSGFOutput``.
    """

    def __init__(self, cfg: NSGFConfig = NSGFConfig(), generator: torch.Generator | None = None) -> None:
        super().__init__()
        self.cfg = cfg
        k = dict(omega_0=cfg.omega_0, generator=generator)
        self.trunk = siren_mlp(3 + cfg.feature_dim, cfg.trunk_hidden, cfg.trunk_out, cfg.trunk_layers, first=True, last_activation=True, **k)
        self.rotation_head = siren_mlp(cfg.trunk_out, cfg.head_hidden, 6, cfg.head_layers, first=False, last_activation=False, **k)
        self.width_head = siren_mlp(cfg.trunk_out, cfg.head_hidden, 1, cfg.head_layers, first=False, last_activation=False, **k)
        self.validity_head = siren_mlp(cfg.trunk_out, cfg.head_hidden, 1, cfg.head_layers, first=False, last_activation=False, **k)

    def forward(self, points_norm: torch.Tensor, features: torch.Tensor) -> NSGFOutput:
        if features.shape[-1] != self.cfg.feature_dim:
            raise ValueError(f"features must be (N, {self.cfg.feature_dim}), got {tuple(features.shape)}")
        h = self.trunk(torch.cat([points_norm, features], dim=-1))
        a, t, b = rotation_6d_to_frame(self.rotation_head(h))
        w = self.cfg.max_width * torch.sigmoid(self.width_head(h)[:, 0])
        return NSGFOutput(self.validity_head(h)[:, 0], a, t, b, w)


def build_model(cfg: NSGFConfig, seed: int) -> NSGF:
    """A freshly initialised NSGF whose weights depend only on ``cfg`` and ``seed``."""
    g = torch.Generator().manual_seed(int(seed))
    return NSGF(cfg, generator=g)


def save_nsgf(model: NSGF, path: str | Path, meta: dict[str, Any] | None = None) -> None:
    """Write ``{format, config, state_dict, meta}`` atomically as a ``.pt`` file."""
    blob = {
        "format": FORMAT,
        "config": dataclasses.asdict(model.cfg),
        "state_dict": {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()},
        "meta": dict(meta or {}),
    }
    save_checkpoint(path, blob)


def load_nsgf(path: str | Path) -> tuple[NSGF, dict[str, Any]]:
    """Read a ``.pt`` written by ``save_nsgf`` -> (model in eval mode, meta)."""
    made_by = "dvc repro fit_source"
    blob = load_checkpoint(path, "NSGF", made_by, ("config", "state_dict"), accept=lambda b: b.get("format") == FORMAT)
    cfg = from_dict(NSGFConfig, blob["config"], f"{path}:config")
    model = restore(NSGF(cfg), blob["state_dict"], path, "NSGF", made_by)
    meta = blob.get("meta", {})
    return model.eval(), dict(meta) if isinstance(meta, dict) else {}


def orient_inward(out: NSGFOutput, normals: torch.Tensor) -> NSGFOutput:
    """Resolve the 180-degree roll: flip (t, b) where b points out of the surface.

    A grasp and its roll are the same grasp; with p the *left* contact the baseline must point
    into the object (b . n <= 0 for the outward normal n), towards the antipodal contact.
    ``normals`` (N, 3) outward normals at the points; a stays, b = t x a still holds.
    """
    s = torch.where((out.baseline * normals).sum(-1, keepdim=True) > 0, -1.0, 1.0)
    return out._replace(tangential=out.tangential * s, baseline=out.baseline * s)


def run_field(model: NSGF, points_canon: torch.Tensor, features: torch.Tensor, scale: float, normals: torch.Tensor | None = None) -> NSGFOutput:
    """NSGF outputs at (N, 3) metric canonical points with (N, F) features.

    Points are normalised by ``scale`` (bbox diagonal) before the network; with ``normals``
    (N, 3) the roll is resolved by ``orient_inward``.
    """
    out = model(points_canon / float(scale), features)
    return orient_inward(out, normals) if normals is not None else out
