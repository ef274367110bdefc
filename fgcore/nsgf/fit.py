"""Fitting an NSGF to per-point targets (source fitting, and fine-tuning in transfer).

``fit_nsgf`` runs Adam on l = l_v + l_r + w_w l_w + lambda l_reg over random mini-batches of
target points (paper: Adam 1e-4, 200 iterations, 2k points; transfer: 40 iterations from the
source weights). ``evaluate_nsgf`` measures validity accuracy / AUC, rotation and width errors.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
import torch
from tqdm import tqdm

from fgcore.config import check
from fgcore.errors import FuncGraspError
from fgcore.lazy import lazy
from fgcore.nsgf import losses, optim
from fgcore.nsgf.model import NSGF, run_field
from fgcore.nsgf.targets import NSGFTargets
from fgcore.nsgf.width import refine_width

log = logging.getLogger(__name__)

sk_metrics = lazy("sklearn.metrics")


@dataclass(frozen=True)
class FitConfig:
    """Optimiser and loss settings of an NSGF fit."""

    iterations: int = 200
    """Adam steps (paper: 200 for the source, 40 for transfer)."""
    lr: float = 1e-4
    """Adam learning rate (paper: 1e-4)."""
    points_per_iteration: int = 2000
    """Target points per step (paper: 2k)."""
    lambda_reg: float = 0.1
    """Weight of the baseline regulariser l_reg (paper: 0.1)."""
    width_weight: float = 1.0
    """Weight of l_w (m^2; paper: 1)."""
    rotation_weight: float = 1.0
    """Weight of l_r (paper: 1)."""
    rotation_loss: str = "vector"
    """``vector`` (a and tangential t) or ``control_points`` (rotation part of ADD-S)."""
    balance_validity: bool = False
    """Weight the validity BCE so valid and invalid points of a batch count equally
    (``losses.validity_loss(..., balanced=True)``): a transfer target with few survivors among
    many rejected grasps otherwise turns the whole field invalid."""

    def validate(self) -> None:
        check(self.iterations >= 0, "iterations", "must be >= 0")
        check(self.lr > 0, "lr", "must be > 0")
        check(self.points_per_iteration >= 1, "points_per_iteration", "must be >= 1")
        check(self.lambda_reg >= 0, "lambda_reg", "must be >= 0")
        check(self.width_weight >= 0 and self.rotation_weight >= 0, "width_weight", "loss weights must be >= 0")
        check(self.rotation_loss in ("vector", "control_points"), "rotation_loss", "must be 'vector' or 'control_points'")


def _tensors(targets: NSGFTargets) -> dict[str, torch.Tensor]:
    if targets.features is None:
        raise FuncGraspError("targets: no features attached (call targets.with_features(feature_fn))")
    if len(targets) == 0:
        raise FuncGraspError("targets: no points")
    f = lambda x: torch.as_tensor(np.ascontiguousarray(x), dtype=torch.float32)  # noqa: E731
    return {
        "p": f(targets.points),
        "n": f(targets.normals),
        "feat": f(targets.features),
        "valid": torch.as_tensor(targets.valid),
        "a": f(targets.approach),
        "t": f(targets.tangential),
        "pp": f(targets.antipodal),
    }


def nsgf_loss(model: NSGF, batch: dict[str, torch.Tensor], scale: float, cfg: FitConfig) -> tuple[torch.Tensor, dict[str, float]]:
    """The fitting loss on one batch -> (total, {l_v, l_r, l_w, l_reg, total} as floats)."""
    out = run_field(model, batch["p"], batch["feat"], scale, normals=batch["n"])
    v = batch["valid"]
    l_v = losses.validity_loss(out.logit, v, balanced=cfg.balance_validity)
    l_r = losses.rotation_loss(out.approach[v], out.tangential[v], batch["a"][v], batch["t"][v], cfg.rotation_loss)
    l_w = losses.width_loss(batch["p"][v], out.width[v], out.baseline[v], batch["pp"][v])
    l_reg = losses.baseline_regulariser(out.baseline[v], batch["n"][v])
    total = l_v + cfg.rotation_weight * l_r + cfg.width_weight * l_w + cfg.lambda_reg * l_reg
    parts = {"l_v": l_v.item(), "l_r": l_r.item(), "l_w": l_w.item(), "l_reg": l_reg.item(), "total": total.item()}
    return total, parts


def fit_nsgf(
    model: NSGF,
    targets: NSGFTargets,
    cfg: FitConfig,
    rng: np.random.Generator,
    init_state: dict[str, torch.Tensor] | None = None,
    progress: bool = True,
) -> tuple[NSGF, list[dict[str, float]]]:
    """Fit ``model`` to ``targets`` (with features) in place -> (model, per-iteration loss history).

    ``init_state``: a state dict to start from (transfer fine-tunes from the source weights).
    A non-finite loss stops the fit with a one-line ``FuncGraspError``.
    """
    if init_state is not None:
        model.load_state_dict(init_state)
    data = _tensors(targets)
    n = len(targets)
    opt = optim.Adam(model.parameters(), lr=cfg.lr)  # torch.optim.Adam's updates without its torch._dynamo import
    model.train()
    history: list[dict[str, float]] = []
    for it in tqdm(range(cfg.iterations), desc="fit nsgf", disable=not progress, leave=False):
        idx = torch.as_tensor(rng.choice(n, size=min(cfg.points_per_iteration, n), replace=False))
        batch = {k: v[idx] for k, v in data.items()}
        total, parts = nsgf_loss(model, batch, targets.scale, cfg)
        if not math.isfinite(parts["total"]):
            raise FuncGraspError(f"fit: loss became non-finite at iteration {it} ({parts}); lower fit.lr or check the targets")
        opt.zero_grad(set_to_none=True)
        total.backward()
        opt.step()
        history.append({"iteration": it, **parts})
    model.eval()
    if history:
        log.info("fit: %d iterations, loss %.4f -> %.4f", len(history), history[0]["total"], history[-1]["total"])
    return model, history


def _angle_deg(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return np.degrees(np.arccos(np.clip(np.sum(u * v, axis=-1), -1.0, 1.0)))


def evaluate_nsgf(model: NSGF, targets: NSGFTargets, occupancy_fn=None) -> dict[str, float | int | None]:
    """Validity accuracy / AUC on all points, rotation and width errors on the valid ones.

    With ``occupancy_fn`` the geometry-aware width is measured too. Angles in degrees, widths
    in mm; the tangential error is after resolving the roll (a flipped t would be a wrong grasp).
    """
    data = _tensors(targets)
    with torch.no_grad():
        out = run_field(model, data["p"], data["feat"], targets.scale, normals=data["n"])
    logit = out.logit.numpy()
    valid = targets.valid
    res: dict[str, float | int | None] = {
        "n_points": int(len(valid)),
        "n_valid": int(valid.sum()),
        "validity_accuracy": float(np.mean((logit > 0) == valid)),
        "validity_auc": float(sk_metrics.roc_auc_score(valid, logit)) if 0 < valid.sum() < len(valid) else None,
        "predicted_valid_fraction": float(np.mean(logit > 0)),
    }
    v = np.nonzero(valid)[0]
    if len(v):
        a, t = out.approach.numpy()[v], out.tangential.numpy()[v]
        res["approach_error_deg_median"] = float(np.median(_angle_deg(a, targets.approach[v])))
        res["tangential_error_deg_median"] = float(np.median(_angle_deg(t, targets.tangential[v])))
        res["baseline_error_deg_median"] = float(np.median(_angle_deg(np.cross(t, a), np.cross(targets.tangential[v], targets.approach[v]))))
        res["coarse_width_error_mm_mean"] = float(1e3 * np.mean(np.abs(out.width.numpy()[v] - targets.width[v])))
        if occupancy_fn is not None:
            w, found = refine_width(occupancy_fn, data["p"][v], out.baseline[v], out.width[v])
            res["refined_width_error_mm_mean"] = float(1e3 * np.mean(np.abs(w.numpy() - targets.width[v])))
            res["refined_width_found_fraction"] = float(found.float().mean())
    return res
