"""The ``transfer`` stage for one category: read upstream artifacts, transfer to each target, write.

Inputs (default locations under ``artifacts/``):
``infer_geometry/<c>/geometry.parquet`` + ``meshes/`` + ``fields/`` (the targets' completed shapes),
``render/views.parquet`` + ``views.mcap`` (test views; the partial clouds for the antipodal baseline),
``annotate_source/<c>/mesh.ply`` + ``source_grasps.parquet`` (the source and its labels),
``fit_source/<c>/nsgf.pt`` + ``field.npz`` (the source NSGF and the shape field it was fitted with),
``train_segmentation/<c>/model.pt`` (the primitive segmentation net).

Outputs in ``artifacts/transfer/<c>/`` (atomic): ``targets.parquet`` (``transfer_targets/v1``: one
row per target with counts and timings), ``grasps/<view>/<method>.parquet`` (``grasps/v1``, poses in
the *estimated* metric canonical frame with ``T_cam_gripper`` filled), ``nsgf/<view>.pt`` (the
target's NSGF), ``figures/<view>.png``, ``scene.mcap`` (each target at its own log time) and
``metrics.json`` (means of the counts and timings).
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import torch
import trimesh
from tqdm import tqdm

from fgcore.artifacts import POSE_TYPE, SIDECARS, atomic_dir, poses_to_arrow, read_table, require, safe_name, write_json, write_table
from fgcore.baselines.antipodal_cloud import AntipodalCloudConfig, sample_antipodal_cloud
from fgcore.config import BaseConfig, rng as make_rng
from fgcore.dataset.objects import load_mesh
from fgcore.errors import FuncGraspError
from fgcore.geometry.field import ShapeField
from fgcore.grasps import make_grasps_table, poses_and_widths, read_grasps, write_grasps
from fgcore.lazy import lazy
from fgcore.nsgf.model import NSGF, load_nsgf, save_nsgf
from fgcore.primitives.segnet import load_segnet
from fgcore.schemas import GEOMETRY_SCHEMA, TARGETS_SCHEMA  # noqa: F401 (re-exported)
from fgcore.sim import make_runner
from fgcore.sim.decompose import seed_cache
from fgcore.transfer.fanout import map_targets
from fgcore.transfer.pipeline import Source, TransferConfig, observed_in, prepare_source, transfer_target
from fgcore.transforms import invert, table_plane
from fgcore.views import read_views
from fgcore.viz.scene import SceneWriter

log = logging.getLogger(__name__)

plots = lazy("fgcore.viz.plots")

METHODS = ("funcgrasp", "fixed_transfer", "antipodal_cloud")
"""Grasp sets written per target: ours and the two baselines."""


@dataclass(frozen=True)
class TransferInputs:
    """Upstream artifact folders of one category."""

    geometry: Path
    views_index: Path
    views_mcap: Path
    source: Path
    fit_source: Path
    segmentation: Path

    @classmethod
    def default(cls, category: str, root: str | Path = "artifacts") -> "TransferInputs":
        r = Path(root)
        return cls(r / "infer_geometry" / category, r / "render" / "views.parquet", r / "render" / "views.mcap",
                   r / "annotate_source" / category, r / "fit_source" / category, r / "train_segmentation" / category / "model.pt")


def choose_targets(geometry: pa.Table, max_targets: int) -> list[dict]:
    """The first view (by view id) of each test object; at most ``max_targets`` objects, evenly
    spaced over the sorted object ids (so augmented siblings of one base shape do not fill the set).

    A view whose geometry failed stays a target: FuncGrasp then has no grasp for that object,
    which the evaluation counts as a failure (a robot would get nothing either).
    """
    rows = sorted(geometry.to_pylist(), key=lambda r: r["view_id"])
    first: dict[str, dict] = {}
    for r in rows:
        first.setdefault(r["object_id"], r)
    chosen = [first[k] for k in sorted(first)]
    if not max_targets or max_targets >= len(chosen):
        return chosen
    idx = np.unique(np.round(np.linspace(0, len(chosen) - 1, max_targets)).astype(int))
    return [chosen[i] for i in idx]


def _load_source(inp: TransferInputs, cfg: TransferConfig, seg, rng, sim_config=None, prepared=None):
    """The prepared ``Source`` of a category (``prepare_source``), its start test on the source's
    simulator object that fit_source carries (``decomp/``, into this machine's cache first).

    ``prepared``: None, or ``prepared(compute, assemble) -> Source`` (``fgcore.predict.source_cache``),
    which either calls ``compute()`` (the preparation) or hands the arrays it computes, stored
    earlier, to ``assemble(centres, T, width)``."""
    seed_cache(inp.fit_source / "decomp")
    mesh = load_mesh(require(inp.source / "mesh.ply", "annotate_source"))
    labels = read_grasps(require(inp.source / "source_grasps.parquet", "annotate_source"))
    T, w = poses_and_widths(labels)
    ok = np.array([bool(s) for s in labels.column("success").to_pylist()])
    model, _ = load_nsgf(require(inp.fit_source / "nsgf.pt", "fit_source"))
    field = ShapeField.load(require(inp.fit_source / "field.npz", "fit_source"))
    labels_T, labels_w = T[ok], w[ok]
    if prepared is None:
        return prepare_source(mesh, field, model, seg, labels_T, labels_w, cfg, rng, sim_config)
    return prepared(lambda: prepare_source(mesh, field, model, seg, labels_T, labels_w, cfg, rng, sim_config),
                    lambda centres, T, width: Source(mesh, field, model, centres, T, width, labels_T, labels_w))


def _antipodal(view, T_cam_obj_est: np.ndarray, rng):
    """Baseline (ii) on the view's partial cloud -> (T in the estimated canonical frame, T_cam, w, score)."""
    cloud = view.partial_cloud().astype(np.float64)
    T_cam_world = invert(view.T_world_cam)
    table_point = T_cam_world[:3, 3]
    table_normal = T_cam_world[:3, 2]
    T_cam, w, s = sample_antipodal_cloud(cloud, np.zeros(3), table_point, table_normal, AntipodalCloudConfig(), rng)
    return invert(T_cam_obj_est) @ T_cam if len(T_cam) else T_cam, T_cam, w, s


@dataclass(frozen=True)
class TransferShared:
    """What every target's computation reads: configs, the category, the prepared source, the segnet."""

    base: BaseConfig
    cfg: TransferConfig
    sim_config: object
    category: str
    source: object
    seg: object


@dataclass(frozen=True)
class TargetJob:
    """One target, loaded by the driver: its geometry row, test view (or None), completed mesh and
    ShapeField (None when ``error``: the geometry failed or did not load)."""

    row: dict
    view: object
    mesh: object = None
    field: object = None
    error: str | None = None


@dataclass(frozen=True)
class TargetOutcome:
    """One target's grasps before any file is written: the antipodal baseline on the view
    (``(T, T_cam, w, score)`` or None), the transfer result and the completed mesh it ran on (None
    with ``error``)."""

    antipodal: tuple | None
    result: object = None
    mesh: object = None
    error: str | None = None


def target_jobs(targets: list[dict], views: dict):
    """Yield a ``TargetJob`` per target row, loading its completed mesh and field (lazily, in order)."""
    for row in targets:
        view = views.get(row["view_id"])
        if row["status"] != "ok":
            yield TargetJob(row, view, error=f"geometry failed: {row['error']}")
            continue
        try:
            yield TargetJob(row, view, trimesh.load(Path(row["mesh_path"]), force="mesh", process=False), ShapeField.load(Path(row["field_path"])))
        except FuncGraspError as exc:
            yield TargetJob(row, view, error=str(exc))


def compute_target(shared: TransferShared, job: TargetJob, runner) -> TargetOutcome:
    """The antipodal baseline (model-free: needs only the view) and FuncGrasp's transfer for one
    target; a ``FuncGraspError`` of the transfer becomes ``TargetOutcome.error``. Writes nothing."""
    base, cfg, category, row = shared.base, shared.cfg, shared.category, job.row
    vid = row["view_id"]
    anti = None
    if cfg.baselines and job.view is not None:
        T_ref = np.asarray(row["T_cam_obj_est"], dtype=np.float64).reshape(4, 4) if row["T_cam_obj_est"] is not None else np.eye(4)
        anti = _antipodal(job.view, T_ref, make_rng(base, "transfer", category, vid, "antipodal"))
    if job.error is not None:
        return TargetOutcome(anti, error=job.error)
    try:
        plane = table_plane(job.view.T_world_cam @ job.field.T_cam_obj) if job.view is not None else None
        seen = observed_in(job.view, job.field.T_cam_obj) if job.view is not None else None
        res = transfer_target(shared.source, job.mesh, job.field, shared.seg, cfg, shared.sim_config, runner,
                              make_rng(base, "transfer", category, vid), object_id=row["object_id"], table=plane, observed=seen)
    except FuncGraspError as exc:
        return TargetOutcome(anti, error=str(exc))
    return TargetOutcome(anti, res, job.mesh)


def _read_targets(inp: TransferInputs, cfg: TransferConfig, category: str) -> list[dict]:
    """The chosen geometry rows (``choose_targets``) of the category; none is a one-line error."""
    geometry = read_table(require(inp.geometry / "geometry.parquet", f"infer_geometry@{category}"), GEOMETRY_SCHEMA)
    targets = choose_targets(geometry, cfg.max_targets)
    if not targets:
        raise FuncGraspError(f"{inp.geometry / 'geometry.parquet'}: no test view to transfer to")
    return targets


def _target_views(inp: TransferInputs, category: str, targets: list[dict]) -> dict:
    """{view_id: View} of the targets' test views in the render stage's views.mcap."""
    wanted = {r["view_id"] for r in targets}
    return {v.view_id: v for v in read_views(require(inp.views_mcap, "render"), categories=[category], splits=["test"]) if v.view_id in wanted}


def run_transfer(base: BaseConfig, cfg: TransferConfig, sim_config, category: str, inp: TransferInputs, out_dir: Path) -> dict:
    """Transfer to every chosen target of ``category`` and write ``out_dir`` atomically -> metrics.

    Targets are computed by ``map_targets`` (here one after another, or as Ray tasks with
    ``$FUNCGRASP_RUNNER=ray``) and written in target order.
    """
    torch.set_num_threads(base.threads)
    targets = _read_targets(inp, cfg, category)
    seg = load_segnet(inp.segmentation)
    runner = make_runner(base.threads)
    source = _load_source(inp, cfg, seg, make_rng(base, "transfer", category, "source"), sim_config)
    views = _target_views(inp, category, targets)
    shared = TransferShared(base, cfg, sim_config, category, source, seg)
    outcomes = map_targets(compute_target, shared, target_jobs(targets, views), runner, base.threads)  # lazy: computed as written
    return _write_transfer(out_dir, category, targets, outcomes, source)


def _write_transfer(out_dir: Path, category: str, targets: list[dict], outcomes, source) -> dict:
    """Write every target's outputs in target order, then targets.parquet and metrics.json (atomic dir) -> metrics."""
    rows, stats_all = [], []
    with atomic_dir(out_dir, SIDECARS) as tmp:
        scene = SceneWriter(tmp / "scene.mcap", metadata={"category": category, "frame": "estimated canonical object frame"})
        for k, (row, out) in enumerate(tqdm(zip(targets, outcomes), total=len(targets), desc=f"transfer {category}", unit="target")):
            record, stats = _write_target(tmp, scene, k, row, out, category, source)
            if stats is not None:
                stats_all.append(stats)
            rows.append(record)
        scene.close()
        table = pa.Table.from_pylist(rows, schema=TARGETS_SCHEMA)
        write_table(table, TARGETS_SCHEMA, tmp / "targets.parquet")
        metrics = summarize_stats(rows, stats_all)
        write_json(metrics, tmp / "metrics.json")
    return metrics


def _write_target(tmp: Path, scene, k: int, row: dict, out: TargetOutcome, category: str, source) -> tuple[dict, dict | None]:
    """Write target k's grasp sets, NSGF, figure and scene entries -> (its targets.parquet row,
    its step statistics or None when it failed)."""
    vid, name = row["view_id"], safe_name(row["view_id"])
    record = {"view_id": vid, "object_id": row["object_id"], "category": category, "status": "ok", "error": None,
              "T_cam_obj_est": row["T_cam_obj_est"], "scale_est": row["scale_est"]}
    gdir = tmp / "grasps" / name
    gdir.mkdir(parents=True, exist_ok=True)
    n_anti = _write_antipodal(gdir, row, out.antipodal)
    if out.error is not None:
        log.warning("target %s failed: %s", vid, out.error)
        return record | {"status": "failed", "error": out.error, "n_grasps": 0, "n_fixed_transfer": 0, "n_antipodal_cloud": n_anti,
                         "stats_json": "{}"}, None
    res, mesh = out.result, out.mesh
    T_cam_obj = np.asarray(row["T_cam_obj_est"], dtype=np.float64).reshape(4, 4)
    T, w = poses_and_widths(res.funcgrasp)
    write_grasps(with_camera(res.funcgrasp, T_cam_obj), gdir / "funcgrasp.parquet")
    n_fixed = 0
    if res.fixed_transfer is not None:
        write_grasps(with_camera(res.fixed_transfer, T_cam_obj), gdir / "fixed_transfer.parquet")
        n_fixed = res.fixed_transfer.num_rows
    _save_target_nsgf(tmp / "nsgf", name, res.model_state, source, {"category": category, "view_id": vid, "object_id": row["object_id"]})
    _draw_target(tmp, scene, k, name, vid, mesh, T, w)
    stats = dict(res.stats)
    return record | {"n_grasps": len(T), "n_fixed_transfer": n_fixed, "n_antipodal_cloud": n_anti,
                     "stats_json": json.dumps(stats, sort_keys=True, default=float)}, stats


def _write_antipodal(gdir: Path, row: dict, antipodal: tuple | None) -> int:
    """Write the antipodal baseline's grasps (T (K, 4, 4) est. canonical, T_cam (K, 4, 4) camera
    frame, widths, scores) when there are any -> their number (0 without)."""
    if antipodal is None:
        return 0
    Ta, Ta_cam, wa, sa = antipodal
    anti = make_grasps_table(Ta.reshape(-1, 4, 4), wa, object_id=row["object_id"], origin="antipodal_cloud", confidence=sa,
                             rank=np.arange(len(wa)), T_cam_gripper=Ta_cam.reshape(-1, 4, 4))
    write_grasps(anti, gdir / "antipodal_cloud.parquet")
    return len(wa)


def _save_target_nsgf(nsgf_dir: Path, name: str, model_state: dict, source, meta: dict) -> None:
    """Save the target's fine-tuned NSGF (the source's architecture) as ``nsgf/<name>.pt``."""
    model = NSGF(source.model.cfg)
    model.load_state_dict(model_state)
    nsgf_dir.mkdir(exist_ok=True)
    save_nsgf(model, nsgf_dir / f"{name}.pt", meta)


def _draw_target(tmp: Path, scene, k: int, name: str, vid: str, mesh, T: np.ndarray, w: np.ndarray) -> None:
    """figures/<name>.png (the top 200 grasps) and target k in scene.mcap at k s: the completed
    mesh and at most ~300 of the grasps T (N, 4, 4), w (N,) (est. canonical object frame)."""
    (tmp / "figures").mkdir(exist_ok=True)
    top = slice(0, 200)
    plots.save_mesh_grasps(tmp / "figures" / f"{name}.png", mesh, T[top], w[top], title=f"{vid}: {len(T)} grasps (top 200 by rank)")
    t_ns = k * 1_000_000_000
    scene.mesh("/completed", f"{name}/mesh", mesh.vertices, mesh.faces, frame_id="object", log_time_ns=t_ns)
    scene.grippers("/grasps", f"{name}/grasps", T[::max(1, len(T) // 300)], w[::max(1, len(T) // 300)], frame_id="object", log_time_ns=t_ns)


def with_camera(table: pa.Table, T_cam_obj: np.ndarray) -> pa.Table:
    """Fill ``T_cam_gripper = T_cam_obj @ T_obj_gripper`` of a grasps table."""
    T, _ = poses_and_widths(table)
    col = poses_to_arrow(T_cam_obj @ T) if len(T) else pa.array([], type=POSE_TYPE)
    return table.set_column(table.schema.get_field_index("T_cam_gripper"), table.schema.field("T_cam_gripper"), col)


def summarize_stats(rows: list[dict], stats: list[dict]) -> dict:
    """Means of counts and timings over the successful targets, and the failure count."""
    out = {"targets": len(rows), "failed": sum(r["status"] != "ok" for r in rows)}
    keys = sorted({k for s in stats for k, v in s.items() if isinstance(v, (int, float)) and v is not None})
    for k in keys:
        vals = [s[k] for s in stats if isinstance(s.get(k), (int, float))]
        if vals:
            out[f"mean_{k}"] = float(np.mean(vals))
    if stats:
        out["max_s_total"] = float(max(s["s_total"] for s in stats))
    return out
