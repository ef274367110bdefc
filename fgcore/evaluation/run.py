"""The ``evaluate`` stage: score every method's grasps in simulation on the true meshes.

Reads ``artifacts/transfer/<c>/targets.parquet`` and ``grasps/<view>/<method>.parquet``, the true
meshes (``artifacts/augment/objects.parquet``) and true poses (``artifacts/render/views.parquet``);
writes ``artifacts/evaluate/``: ``results.parquet`` (``evaluation/v1``, one row per scored grasp),
``metrics.json`` (Table I: per method, mode and category), ``report.md`` (the paper's Table I
layout with our numbers), ``plots/success.json`` and ``plots/grasps.json`` (dvc plots) and
``success.png``. See ``fgcore.evaluation.protocol`` for the two evaluation frames.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
from tqdm import tqdm

from fgcore.artifacts import atomic_dir, beside, fixed_list_to_numpy, read_json, read_table, require, safe_name, write_json, write_table
from fgcore.config import BaseConfig, check, rng as make_rng
from fgcore.dataset.objects import load_mesh, read_objects
from fgcore.evaluation.protocol import EVAL_SCHEMA, executed_poses, score, scoring_sample, table_collisions
from fgcore.evaluation.real_summary import headline, report_section, rows_from_table, summarize_halves
from fgcore.evaluation.report import markdown_table, summarize
from fgcore.grasps import poses_and_widths, read_grasps
from fgcore.lazy import lazy
from fgcore.schemas import REAL_SCHEMA, TARGETS_SCHEMA
from fgcore.sim import make_runner
from fgcore.sim.runner import prefetch_decompositions
from fgcore.views import read_view_index

log = logging.getLogger(__name__)

plots = lazy("fgcore.viz.plots")
plt = lazy("matplotlib.pyplot")

MODES = ("executed", "canonical")


@dataclass(frozen=True)
class EvaluateConfig:
    """The ``evaluate`` section of params.yaml."""

    max_scored: int = 40
    """Grasps scored per object and method: a seeded uniform sample (always with the best one);
    0 scores them all (the paper profile)."""
    methods: tuple[str, ...] = ("funcgrasp", "fixed_transfer", "antipodal_cloud")
    """Methods to score (files grasps/<view>/<method>.parquet of the transfer stage)."""
    modes: tuple[str, ...] = MODES
    """"executed" (through the estimated pose onto the true object at its true pose, with the
    table) and/or "canonical" (against the true canonical mesh)."""
    open_start: bool = True
    """Trials start with the gripper fully open, the protocol the simulator was calibrated with
    against FleX (ACRONYM labels are judged that way); False starts at each grasp's predicted
    width + sim.pre_open_margin, which makes a wrong width an initial collision."""

    def validate(self) -> None:
        check(self.max_scored >= 0, "max_scored", "must be >= 0")
        for m in self.modes:
            check(m in MODES, "modes", f"unknown mode {m!r} (known: {', '.join(MODES)})")
        check(len(self.methods) >= 1, "methods", "must name at least one method")


def _view_poses(views_index: pa.Table) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    ids = views_index.column("view_id").to_pylist()
    Twc = fixed_list_to_numpy(views_index.column("T_world_cam"), 16).reshape(-1, 4, 4)
    Two = fixed_list_to_numpy(views_index.column("T_world_obj"), 16).reshape(-1, 4, 4)
    return {v: (a, b) for v, a, b in zip(ids, Twc, Two)}


def _targets(transfer_dir: Path, category: str) -> list[dict]:
    """The rows of a category's transfer ``targets.parquet``."""
    return read_table(require(transfer_dir / "targets.parquet", f"transfer@{category}"), TARGETS_SCHEMA).to_pylist()


def evaluate_category(base: BaseConfig, cfg: EvaluateConfig, sim_config, runner, category: str, transfer_dir: Path,
                      meshes: dict, poses: dict) -> list[dict]:
    """Rows of ``evaluation/v1`` for every target, method and mode of one category; ``meshes``: the
    true mesh of each target by object id (``_target_meshes``)."""
    rows: list[dict] = []
    for t in tqdm(_targets(transfer_dir, category), desc=f"evaluate {category}", unit="object"):
        vid, oid = t["view_id"], t["object_id"]
        true_mesh = meshes[oid]
        T_world_cam, T_world_obj = poses[vid]
        T_cam_obj_est = np.asarray(t["T_cam_obj_est"], dtype=np.float64).reshape(4, 4) if t["T_cam_obj_est"] is not None else np.eye(4)
        for method in cfg.methods:
            path = transfer_dir / "grasps" / safe_name(vid) / f"{method}.parquet"
            if path.is_file():
                grasps = read_grasps(path)
                T, w = poses_and_widths(grasps)
                ranks = np.asarray(grasps.column("rank").to_pylist(), dtype=object)
            else:  # the method produced nothing for this target (e.g. its geometry failed)
                T, w, ranks = np.zeros((0, 4, 4)), np.zeros(0), np.zeros(0, dtype=object)
            modes = [m for m in cfg.modes if not (method == "antipodal_cloud" and m == "canonical")]
            for mode in modes:
                common = {"method": method, "mode": mode, "category": category, "view_id": vid, "object_id": oid, "n_valid": len(T)}
                if len(T) == 0:
                    rows.append(common | {"grasp_index": -1, "rank": None, "success": False, "reason": "no_grasp"})
                    continue
                best = int(np.argmin([r if r is not None else np.inf for r in ranks]))
                idx = scoring_sample(len(T), cfg.max_scored, make_rng(base, "evaluate", category, vid, method), best=best)
                if mode == "executed":
                    T_true = executed_poses(T, T_cam_obj_est, T_world_cam, T_world_obj)
                    table_mask = table_collisions(T_true, w, T_world_obj)
                else:
                    T_true, table_mask = T, None
                res = score(true_mesh, T_true, None if cfg.open_start else w, idx, sim_config, runner, table_mask)
                for i, s, r in zip(res.index, res.success, res.reason):
                    rows.append(common | {"grasp_index": int(i), "rank": ranks[i], "success": bool(s), "reason": r})
    return rows


def _target_meshes(base: BaseConfig, artifacts: Path, objects: pa.Table) -> dict:
    """{object id: true mesh} of every category's transfer targets, in evaluation order, each loaded once."""
    by_id = {r["object_id"]: r for r in objects.to_pylist()}
    ids = [t["object_id"] for c in base.categories for t in _targets(artifacts / "transfer" / c, c)]
    return {oid: load_mesh(by_id[oid]) for oid in dict.fromkeys(ids)}


def run_evaluate(base: BaseConfig, cfg: EvaluateConfig, sim_config, artifacts: Path, out_dir: Path) -> dict:
    """Score all categories and write ``out_dir`` atomically -> the metrics dict. The true meshes'
    decompositions are made first, ``base.threads`` at a time (``prefetch_decompositions``; the
    same cache files as one by one)."""
    objects = read_objects(require(artifacts / "augment" / "objects.parquet", "augment"))
    poses = _view_poses(read_view_index(require(artifacts / "render" / "views.parquet", "render")))
    meshes = _target_meshes(base, artifacts, objects)
    prefetch_decompositions(list(meshes.values()), sim_config, base.threads)
    runner = make_runner(base.threads)
    rows: list[dict] = []
    for category in base.categories:
        rows += evaluate_category(base, cfg, sim_config, runner, category, artifacts / "transfer" / category, meshes, poses)
    table = pa.Table.from_pylist(rows, schema=EVAL_SCHEMA)
    summary = summarize(table, tuple(base.categories))
    real_rows, real_why = real_set(base, artifacts)
    real = summarize_halves(real_rows)
    with atomic_dir(out_dir) as tmp:
        write_table(table, EVAL_SCHEMA, tmp / "results.parquet")
        write_json(summary | {"real": headline(real) | {"available": bool(real_rows)}}, tmp / "metrics.json")
        report = ["# FuncGrasp evaluation (simulation, true meshes)", ""]
        for mode, title in (("executed", "Executed through the estimated pose (as a robot would)"),
                            ("canonical", "Canonical frame (transfer quality without pose error)")):
            if mode in cfg.modes:
                report.append(markdown_table(summary, mode, tuple(base.categories), title))
        report.append(report_section(real, " ".join(real_why)))
        (tmp / "report.md").write_text("\n".join(report))
        plot_rows = _plot_rows(summary)
        (tmp / "plots").mkdir()
        write_json(plot_rows["success"], tmp / "plots" / "success.json")
        write_json(plot_rows["grasps"], tmp / "plots" / "grasps.json")
        _bar_chart(summary, tuple(base.categories), tmp / "success.png")
    return summary


def real_set(base: BaseConfig, artifacts: Path) -> tuple[list[dict], list[str]]:
    """The ``evaluate_real`` rows of every category (``artifacts/evaluate_real/<c>/rows.parquet``)
    and, for the categories without any, why (their metrics' ``why_not``, or that the stage has not run)."""
    rows, why = [], []
    for category in base.categories:
        folder = artifacts / "evaluate_real" / category
        got = rows_from_table(read_table(folder / "rows.parquet", REAL_SCHEMA)) if (folder / "rows.parquet").is_file() else []
        rows += got
        if not got:
            m = beside(folder, "metrics.json")
            why.append(f"{category}: {read_json(m).get('why_not') or 'no objects'}" if m.is_file() else
                       f"{category}: not run (`dvc repro evaluate_real@{category}`).")
    return rows, why


def _plot_rows(summary: dict) -> dict:
    success, grasps = [], []
    for method, modes in summary.items():
        for mode, cats in modes.items():
            for cat, v in cats.items():
                if cat == "avg":
                    continue
                success.append({"method_mode": f"{method}/{mode}", "category": cat, "omni": v["omni"]["value"], "best": v["best"]["value"]})
                grasps.append({"method_mode": f"{method}/{mode}", "category": cat, "grasps_per_object": v["grasps_per_object"]})
    return {"success": success, "grasps": grasps}


def _bar_chart(summary: dict, categories: tuple[str, ...], path: Path) -> None:
    keys = [(m, mode) for m, modes in summary.items() for mode in modes]
    fig, axes = plt.subplots(1, 3, figsize=(15, 4))
    x = np.arange(len(categories))
    width = 0.8 / max(1, len(keys))
    for i, (m, mode) in enumerate(keys):
        cats = summary[m][mode]
        omni = [cats[c]["omni"]["value"] if c in cats else np.nan for c in categories]
        # error-bar lengths; never below 0 (matplotlib refuses them), whatever rounding the interval had
        lo = [max(0.0, cats[c]["omni"]["value"] - cats[c]["omni"]["lo"]) if c in cats else 0 for c in categories]
        hi = [max(0.0, cats[c]["omni"]["hi"] - cats[c]["omni"]["value"]) if c in cats else 0 for c in categories]
        best = [cats[c]["best"]["value"] if c in cats else np.nan for c in categories]
        n = [cats[c]["grasps_per_object"] if c in cats else np.nan for c in categories]
        axes[0].bar(x + i * width, omni, width, yerr=[lo, hi], label=f"{m} ({mode})", capsize=2)
        axes[1].bar(x + i * width, best, width)
        axes[2].bar(x + i * width, n, width)
    for ax, title in zip(axes, ("omni-grasp success", "best-grasp success", "valid grasps per object")):
        ax.set_xticks(x + 0.4 - width / 2, categories)
        ax.set_title(title)
    axes[0].set_ylim(0, 1)
    axes[1].set_ylim(0, 1)
    axes[0].legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    plots.save_figure(fig, path)
