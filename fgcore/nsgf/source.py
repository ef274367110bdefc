"""The fit_source stage's logic: fit the source object's NSGF and measure it.

Inputs (per category): the source labels ``source_grasps.parquet`` (grasps/v1) and ``mesh.ply``
of annotate_source, and a geometry field for the source mesh: ``ShapeField.from_mesh`` with the
trained completion network (paper; features from the completion network) or, with
``geometry: mesh``, the voxelised source mesh with zero features (ablation / no completion model).

Metrics: validity accuracy and AUC, rotation and width errors on *held-out* labels (a fraction of
the grasps is withheld from the fit; their contacts are labelled with the full label set), the
same on the training points, and the simulator's success rate for the NSGF's inferred grasps
on the source mesh beside the labels' own success rate.
"""

from __future__ import annotations

import logging
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np
import pyarrow as pa
import torch
from sklearn.metrics import roc_auc_score

from fgcore.artifacts import SIDECARS, atomic_dir, require, write_json
from fgcore.config import BaseConfig, check, rng as make_rng, stage_seed
from fgcore.dataset.objects import load_mesh
from fgcore.errors import FuncGraspError
from fgcore.geometry.field import ShapeField
from fgcore.geometry.sampling import sample_surface
from fgcore.geometry.train import load_completion_model
from fgcore.grasps import keep_ranked, poses_and_widths, read_grasps, write_grasps
from fgcore.lazy import lazy
from fgcore.nsgf.fields import mesh_shape_field
from fgcore.nsgf.fit import FitConfig, evaluate_nsgf, fit_nsgf
from fgcore.nsgf.infer import InferConfig, infer_grasps
from fgcore.nsgf.model import NSGFConfig, build_model, run_field, save_nsgf
from fgcore.nsgf.targets import TargetConfig, build_targets, check_labels, contact_records, label_points
from fgcore.sim import make_runner, run_trials, start_free
from fgcore.sim.decompose import carry
from fgcore.sim.runner import decomposition_for
from fgcore.viz.scene import SceneWriter
from fgcore.viz.wire import success_colors

log = logging.getLogger(__name__)

plots = lazy("fgcore.viz.plots")


@dataclass(frozen=True)
class FitSourceConfig:
    """params.yaml ``fit_source``."""

    model: NSGFConfig = field(default_factory=NSGFConfig)
    """Network architecture."""
    targets: TargetConfig = field(default_factory=TargetConfig)
    """How per-point targets are built from the labels."""
    fit: FitConfig = field(default_factory=FitConfig)
    """Optimiser (paper: Adam 1e-4, 200 iterations, 2k points, lambda 0.1)."""
    infer: InferConfig = field(default_factory=InferConfig)
    """Dense inference (paper: 5k points)."""
    holdout_fraction: float = 0.2
    """Fraction of the label grasps withheld from the fit for the held-out metrics."""
    geometry: str = "completion_features"
    """``completion_features`` (default): the 16-d features of the trained completion net
    (ShapeField.from_mesh, as the paper's NSGF input) with the occupancy of the voxelised *true*
    source mesh for the width search, collision check and confidence (the source mesh is known,
    and grasps sampled on it must be checked against the same surface); ``completion``: features
    and occupancy both from the completion net; ``mesh``: voxelised mesh, zero features."""
    field_views: int = 1
    """Rendered views fused for ShapeField.from_mesh."""
    mesh_field_resolution: int = 64
    """Grid resolution of the ``geometry: mesh`` field."""
    sim_grasps: int = 300
    """Inferred grasps simulated (random, seeded, plus the best-ranked); 0 = all."""
    sim_start_filter: bool = True
    """Drop inferred grasps whose hand starts inside the simulator's object (``fgcore.sim.start_free``,
    the exact start test, ~1 ms a grasp), as the labeller does for its candidates: the source mesh
    is known, and the box/surface-point check misses some overlaps with the convex parts (default
    mug source: 133 of 368 inferred grasps dropped; bowl 0, bottle 1)."""
    sim_open_start: bool = True
    """Simulate (and start-filter) fully open, as the labels, the transfer filter and
    ``evaluate.open_start`` do; False starts at each grasp's width + ``sim.pre_open_margin`` (the
    old behaviour, under which 214 of 300 bowl-source grasps started in collision)."""
    sim_label_grasps: int = 100
    """Label grasps re-simulated with our simulator (seeded random subset, fully open start) for
    ``labels_sim_success_rate``, the like-for-like reference of ``sim_success_rate``; 0 = none."""
    plot_grasps: int = 150
    """Grasps drawn in field.png."""
    scene_grasps: int = 500
    """Grasps in field.mcap."""
    torch_threads: int = 1
    """torch threads for fitting / inference (0: base.threads). On a shared, loaded machine one
    thread is several times faster than two for these small matrices."""

    def validate(self) -> None:
        check(0.0 < self.holdout_fraction < 1.0, "holdout_fraction", "must be in (0, 1)")
        check(self.geometry in ("completion_features", "completion", "mesh"), "geometry", "must be 'completion_features', 'completion' or 'mesh'")
        check(self.field_views >= 1, "field_views", "must be >= 1")
        check(self.mesh_field_resolution >= 8, "mesh_field_resolution", "must be >= 8")
        check(self.sim_grasps >= 0, "sim_grasps", "must be >= 0")
        check(self.sim_label_grasps >= 0, "sim_label_grasps", "must be >= 0")
        check(self.torch_threads >= 0, "torch_threads", "must be >= 0")


@dataclass
class SourceFit:
    """Everything fit_source writes."""

    model: Any
    history: list[dict]
    grasps: pa.Table
    metrics: dict
    mesh: Any
    field: Any
    points: np.ndarray
    """(M, 3) inference points (for the MCAP validity cloud)."""
    logits: np.ndarray
    """(M,) their validity logits."""


def load_labels(grasps_path: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, str | None]:
    """(T (N,4,4), width (N,), success (N,) bool, object_id) from a grasps/v1 file; null verdicts are an error."""
    table = read_grasps(grasps_path)
    T, w = poses_and_widths(table)
    s = table.column("success").to_pylist()
    if any(v is None for v in s):
        raise FuncGraspError(f"{grasps_path}: {sum(v is None for v in s)} grasps have no success label")
    oid = table.column("object_id")[0].as_py() if table.num_rows else None
    return T, w, np.asarray(s, dtype=bool), oid


def split_grasps(n: int, fraction: float, rng: np.random.Generator) -> np.ndarray:
    """(N,) bool: True for the held-out grasps (round(fraction * n), at least 1 when n > 1)."""
    k = min(n - 1, max(1, int(round(fraction * n)))) if n > 1 else 0
    held = np.zeros(n, bool)
    held[rng.permutation(n)[:k]] = True
    return held


def _angle_metrics(prefix: str, res: dict) -> dict:
    return {f"{prefix}_{k}": v for k, v in res.items()}


def _fit_on_labels(mesh, T, width, success, held, geometry_field, cfg: FitSourceConfig, base: BaseConfig, category: str,
                   progress: bool):
    """Targets from the non-held-out labels and the NSGF fitted on them.

    T, width, success, held : (N, 4, 4) poses (metric canonical frame), (N,), (N,) bool, (N,) bool.
    Returns (targets with the field's features, model, history, ``time.perf_counter()`` after the
    targets and after the fit).
    """
    train = ~held
    if not success[train].any():
        raise FuncGraspError("source labels: no successful grasp left for fitting after the hold-out split")
    targets, _ = build_targets(mesh, T[train], width[train], success[train], cfg.targets, make_rng(base, "fit_source", category, "targets"), "source labels")
    targets = targets.with_features(geometry_field.features)
    model = build_model(cfg.model, stage_seed(base, "fit_source", category, "init"))
    t1 = time.perf_counter()
    model, history = fit_nsgf(model, targets, cfg.fit, make_rng(base, "fit_source", category, "fit"), progress=progress)
    t2 = time.perf_counter()
    return targets, model, history, t1, t2


def _label_metrics(category, object_id, T, success, held, targets, records, history, cfg: FitSourceConfig,
                   fit_seconds: float, targets_seconds: float) -> dict[str, Any]:
    """The label counts, fit summary and timings that open ``metrics.json`` (in this order)."""
    return {
        "category": category,
        "object_id": object_id,
        "n_labels": int(len(T)),
        "n_labels_success": int(success.sum()),
        "labels_success_rate": float(success.mean()),
        "n_heldout_grasps": int(held.sum()),
        "n_train_points": int(len(targets)),
        "train_valid_fraction": float(targets.valid.mean()),
        "label_contact_fraction": float(len(np.unique(records.grasp)) / len(T)),
        "fit_seconds": fit_seconds,
        "targets_seconds": targets_seconds,
        "iterations": cfg.fit.iterations,
        "loss_first": history[0]["total"] if history else None,
        "loss_last": history[-1]["total"] if history else None,
        "geometry": cfg.geometry,
    }


def _fit_metrics(metrics: dict, model, targets, records, held, geometry_field, cfg: FitSourceConfig, base: BaseConfig,
                 category: str) -> None:
    """Add the angle metrics on (a seeded subset of 5,000) training points and, when any label
    contact is held out, on the held-out contacts (labelled with the full set) and per grasp."""
    hold = records.subset(held[records.grasp])
    sub = np.random.default_rng(stage_seed(base, "fit_source", category, "trainsub")).permutation(len(targets))[:5000]
    metrics.update(_angle_metrics("train", evaluate_nsgf(model, targets.subset(np.sort(sub)), geometry_field.occupancy)))
    if len(hold):
        ev = label_points(hold.p, hold.normal, records, cfg.targets.radius, targets.scale).with_features(geometry_field.features)
        metrics.update(_angle_metrics("heldout", evaluate_nsgf(model, ev, geometry_field.occupancy)))
        metrics.update(_grasp_level(model, ev, hold))


def _infer_source(metrics: dict, model, mesh, geometry_field, cfg: FitSourceConfig, base: BaseConfig, category: str,
                  object_id, free_fn) -> pa.Table:
    """Dense inference on the source (grasps/v1 table, metric canonical frame), start-filtered
    with ``free_fn`` when given; adds the ``infer_*`` metrics."""
    table, stats = infer_grasps(
        model, mesh, geometry_field.features, geometry_field.occupancy, geometry_field.confidence, cfg.infer,
        make_rng(base, "fit_source", category, "infer"), object_id=object_id, origin="nsgf",
    )
    metrics.update({f"infer_{k}": v for k, v in stats.items()})
    if free_fn is not None and cfg.sim_start_filter and table.num_rows:
        table, metrics["infer_n_collision_sim"], metrics["infer_ms_sim_start"] = _start_filter(table, mesh, cfg, free_fn)
        metrics["infer_n_grasps"] = int(table.num_rows)
    return table


def _validity_cloud(model, mesh, geometry_field, scale: float, cfg: FitSourceConfig, base: BaseConfig,
                    category: str) -> tuple[np.ndarray, np.ndarray]:
    """(M, 3) surface points (metric canonical frame, the inference's seeded draw) and their (M,) validity logits."""
    pts, nrm = sample_surface(mesh, cfg.infer.n_points, make_rng(base, "fit_source", category, "infer"), np.float32)
    with torch.no_grad():
        p = torch.as_tensor(pts)
        logits = run_field(model, p, geometry_field.features(p), scale, torch.as_tensor(nrm)).logit.numpy()
    return pts, logits


def _simulate_labels(metrics: dict, mesh, T, success, cfg: FitSourceConfig, base: BaseConfig, category: str, trial_fn) -> None:
    """Re-simulate a seeded subset of the labels (T (N, 4, 4), success (N,)) fully open; adds ``labels_sim_*``."""
    r = make_rng(base, "fit_source", category, "sim_labels")
    idx = np.sort(r.choice(len(T), size=min(cfg.sim_label_grasps, len(T)), replace=False))
    res = trial_fn(mesh, T[idx], None)
    ok = np.array([bool(x.success) for x in res])
    metrics.update({
        "labels_sim_n_grasps": int(len(idx)),
        "labels_sim_success_rate": float(ok.mean()),
        "labels_sim_agreement": float(np.mean(ok == success[idx])),
    })


def fit_source(
    mesh,
    T: np.ndarray,
    width: np.ndarray,
    success: np.ndarray,
    geometry_field,
    cfg: FitSourceConfig,
    base: BaseConfig,
    category: str,
    *,
    trial_fn: Callable[[Any, np.ndarray, np.ndarray], list] | None = None,
    free_fn: Callable[[Any, np.ndarray, np.ndarray | None], np.ndarray] | None = None,
    object_id: str | None = None,
    progress: bool = True,
) -> SourceFit:
    """Fit, evaluate and run dense inference for one source object.

    Parameters
    ----------
    mesh : source mesh (metric canonical frame). T, width, success : (N, 4, 4), (N,), (N,) labels.
    geometry_field : object with ``features``, ``occupancy``, ``confidence`` (points (M,3) -> ...).
    trial_fn : ``(mesh, T (K,4,4), widths (K,) or None) -> list of results with .success / .reason``
        (the simulator); None skips the simulation metrics.
    free_fn : ``(mesh, T (K,4,4), widths (K,) or None) -> (K,) bool`` start-collision test (the
        simulator's, ``fgcore.sim.start_free``) applied to the inferred grasps when
        ``cfg.sim_start_filter``; None skips it.
    """
    check_labels(T, width, success, "source labels")
    t0 = time.perf_counter()
    held = split_grasps(len(T), cfg.holdout_fraction, make_rng(base, "fit_source", category, "split"))
    targets, model, history, t1, t2 = _fit_on_labels(mesh, T, width, success, held, geometry_field, cfg, base, category, progress)

    # held-out: contacts of the withheld grasps, labelled with the full label set
    records = contact_records(mesh, T, width, success, cfg.targets.contact_margin)
    metrics = _label_metrics(category, object_id, T, success, held, targets, records, history, cfg, t2 - t1, t1 - t0)
    _fit_metrics(metrics, model, targets, records, held, geometry_field, cfg, base, category)

    # dense inference on the source
    table = _infer_source(metrics, model, mesh, geometry_field, cfg, base, category, object_id, free_fn)
    pts, logits = _validity_cloud(model, mesh, geometry_field, targets.scale, cfg, base, category)

    if trial_fn is not None and table.num_rows:
        table, sim = _simulate(table, mesh, cfg, trial_fn, make_rng(base, "fit_source", category, "sim"))
        metrics.update(sim)
    if trial_fn is not None and cfg.sim_label_grasps:
        _simulate_labels(metrics, mesh, T, success, cfg, base, category, trial_fn)
    metrics["seconds"] = time.perf_counter() - t0
    return SourceFit(model, history, table, metrics, mesh, geometry_field, pts, logits)


def _grasp_level(model, ev, hold) -> dict:
    """Held-out grasp-level check: score = mean validity logit at a grasp's two contacts vs its label."""
    with torch.no_grad():
        logit = run_field(model, torch.as_tensor(ev.points), torch.as_tensor(ev.features), ev.scale).logit.numpy()
    g, inv = np.unique(hold.grasp, return_inverse=True)
    score = np.bincount(inv, weights=logit) / np.bincount(inv)
    label = np.zeros(len(g), bool)
    label[inv] = hold.success
    both = 0 < label.sum() < len(label)
    return {
        "heldout_grasp_n": int(len(g)),
        "heldout_grasp_accuracy": float(np.mean((score > 0) == label)),
        "heldout_grasp_auc": float(roc_auc_score(label, score)) if both else None,
    }


def _start_filter(table: pa.Table, mesh, cfg: FitSourceConfig, free_fn) -> tuple[pa.Table, int, float]:
    """(table without the grasps that start in collision, re-ranked; how many were dropped; ms)."""
    t = time.perf_counter()
    T, w = poses_and_widths(table)
    free = np.asarray(free_fn(mesh, T, None if cfg.sim_open_start else w), dtype=bool)
    return keep_ranked(table, free), int((~free).sum()), 1e3 * (time.perf_counter() - t)


def _simulate(table: pa.Table, mesh, cfg: FitSourceConfig, trial_fn, rng: np.random.Generator) -> tuple[pa.Table, dict]:
    """Simulate a seeded random subset of the inferred grasps (always including rank 0)."""
    n = table.num_rows
    if cfg.sim_grasps == 0 or cfg.sim_grasps >= n:
        idx = np.arange(n)
    else:
        idx = np.sort(np.concatenate([[0], 1 + rng.choice(n - 1, size=cfg.sim_grasps - 1, replace=False)]))
    T, w = poses_and_widths(table)
    results = trial_fn(mesh, T[idx], None if cfg.sim_open_start else w[idx])
    ok = np.array([bool(r.success) for r in results])
    succ = [None] * n
    reason = [None] * n
    for i, r in zip(idx, results):
        succ[i] = bool(r.success)
        reason[i] = None if r.success else str(r.reason)
    table = table.set_column(table.schema.get_field_index("success"), "success", pa.array(succ, pa.bool_()))
    table = table.set_column(table.schema.get_field_index("failure_reason"), "failure_reason", pa.array(reason, pa.string()))
    return table, {
        "sim_n_grasps": int(len(idx)),
        "sim_success_rate": float(ok.mean()) if len(ok) else None,
        "sim_best_grasp_success": bool(ok[0]) if len(ok) else None,
        "sim_reasons": dict(sorted(Counter(str(r.reason) for r in results).items())),
    }


def write_source_fit(fit: SourceFit, out_dir: str | Path, cfg: FitSourceConfig, category: str, carried: Sequence[Path] = ()) -> Path:
    """Write nsgf.pt, field.npz, grasps.parquet, metrics.json, history.csv, field.png, field.mcap
    and, under ``decomp/``, copies of the ``carried`` cached decompositions (atomic dir)."""
    with atomic_dir(out_dir, SIDECARS) as tmp:
        for path in carried:
            carry(path, tmp / "decomp")
        save_nsgf(fit.model, tmp / "nsgf.pt", {"category": category, "object_id": fit.metrics.get("object_id"),
                                               "scale": float(np.linalg.norm(fit.mesh.extents)), "geometry": cfg.geometry})
        write_grasps(fit.grasps, tmp / "grasps.parquet")
        if hasattr(fit.field, "save"):
            fit.field.save(tmp / "field.npz")  # the ShapeField the NSGF was fitted with (transfer reads it)
        write_json(fit.metrics, tmp / "metrics.json")
        keys = ["iteration", "total", "l_v", "l_r", "l_w", "l_reg"]
        lines = [",".join(keys)] + [",".join(f"{h[k]:.6g}" if k != "iteration" else str(h[k]) for k in keys) for h in fit.history]
        (tmp / "history.csv").write_text("\n".join(lines) + "\n")
        T, w = poses_and_widths(fit.grasps)
        s = fit.grasps.column("success").to_pylist()
        _plot(tmp / "field.png", fit, T, w, s, cfg, category)
        _scene(tmp / "field.mcap", fit, T, w, s, cfg, category)
    return Path(out_dir)


def _spread(n: int, k: int) -> np.ndarray:
    return np.arange(n) if n <= k else np.unique(np.linspace(0, n - 1, k).astype(int))


def _plot(path, fit: SourceFit, T, w, s, cfg: FitSourceConfig, category: str) -> None:
    idx = _spread(len(T), cfg.plot_grasps)
    m = fit.metrics
    rate = m.get("sim_success_rate")
    title = (f"{category} NSGF: {len(T)} grasps, sim success {rate:.2f} (labels {m['labels_success_rate']:.2f})"
             if rate is not None else f"{category} NSGF: {len(T)} grasps")
    plots.save_mesh_grasps(path, fit.mesh, T[idx], w[idx], [s[i] for i in idx], title=title)


def _scene(path, fit: SourceFit, T, w, s, cfg: FitSourceConfig, category: str) -> None:
    idx = _spread(len(T), cfg.scene_grasps)
    q = 1.0 / (1.0 + np.exp(-np.clip(fit.logits, -30, 30)))
    colors = np.stack([1.0 - q, q, np.full_like(q, 0.2), np.ones_like(q)], axis=1)  # red invalid -> green valid
    with SceneWriter(path, metadata={"category": category, "object_id": str(fit.metrics.get("object_id"))}) as scene:
        scene.mesh("/scene/object", "object", fit.mesh.vertices, fit.mesh.faces, frame_id="object")
        scene.point_cloud("/scene/validity", fit.points, colors=colors, frame_id="object")
        scene.grippers("/scene/grasps", "grasps", T[idx], w[idx], colors=success_colors(np.array([s[i] for i in idx], dtype=object), len(idx)),
                       frame_id="object", per_grasp=False)


def geometry_field_for(mesh, cfg: FitSourceConfig, base: BaseConfig, category: str, completion_path: str | Path):
    """The source's geometry field: ShapeField.from_mesh (completion) or a voxelised mesh field."""
    if cfg.geometry == "mesh":
        return mesh_shape_field(mesh, cfg.mesh_field_resolution, feature_dim=cfg.model.feature_dim)
    path = require(completion_path, f"train_completion@{category}")
    model, blob = load_completion_model(path)
    ccfg = blob.get("config", {})
    f = ShapeField.from_mesh(mesh, model, make_rng(base, "fit_source", category, "field"), n_views=cfg.field_views,
                             res=int(ccfg.get("resolution", 32)), trunc_voxels=float(ccfg.get("trunc_voxels", 3.0)))
    if f.feature_grid.shape[0] != cfg.model.feature_dim:
        raise FuncGraspError(f"{path}: completion features have {f.feature_grid.shape[0]} channels, fit_source.model.feature_dim is {cfg.model.feature_dim}")
    if cfg.geometry == "completion_features":
        exact = mesh_shape_field(mesh, cfg.mesh_field_resolution, feature_dim=cfg.model.feature_dim)
        return ShapeField(exact.occupancy_grid, f.feature_grid, f.scale, np.eye(4), T_cam_obj_true=np.eye(4), scale_true=f.scale)
    return f


def run_fit_source(category: str, base: BaseConfig, cfg: FitSourceConfig, sim_cfg, source_dir: str | Path,
                   completion_path: str | Path, out_dir: str | Path) -> dict:
    """The whole stage for one category: load, build the geometry field, fit, infer, simulate, write.

    ``sim_cfg``: a ``fgcore.sim.SimConfig`` (None: skip the simulation metrics). Returns the metrics.
    """
    torch.set_num_threads(cfg.torch_threads or base.threads)
    source_dir = Path(source_dir)
    grasps_path = require(source_dir / "source_grasps.parquet", f"annotate_source@{category}")
    mesh = load_mesh(require(source_dir / "mesh.ply", f"annotate_source@{category}"))
    T, w, s, oid = load_labels(grasps_path)
    field_ = geometry_field_for(mesh, cfg, base, category, completion_path)
    trial_fn = free_fn = None
    if sim_cfg is not None:
        runner = make_runner(base.threads)
        trial_fn = lambda m, TT, ww: run_trials(m, TT, ww, sim_cfg, runner)  # noqa: E731
        free_fn = lambda m, TT, ww: start_free(m, TT, ww, sim_cfg)  # noqa: E731
    fit = fit_source(mesh, T, w, s, field_, cfg, base, category, trial_fn=trial_fn, free_fn=free_fn, object_id=oid)
    # the source's simulator object travels with the fit: transfer and predict start-test the
    # source's grasps on it, and a cold CoACD run of a mug source takes ~30 s (seed_cache)
    write_source_fit(fit, out_dir, cfg, category, carried=[decomposition_for(mesh, sim_cfg)] if sim_cfg is not None else [])
    log.info("fit_source %s: %s", category, {k: fit.metrics.get(k) for k in ("heldout_validity_accuracy", "heldout_validity_auc",
                                                                             "sim_success_rate", "labels_success_rate")})
    return fit.metrics
