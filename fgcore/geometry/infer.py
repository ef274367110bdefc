"""The infer_geometry stage body: per test view pose, completed mesh, confidence, metrics.

Outputs in ``out_dir`` (``artifacts/infer_geometry/<category>/``):

- ``geometry.parquet`` (``geometry/v1``, ``GEOMETRY_SCHEMA``): one row per view, failures included;
- ``meshes/<view>.ply``: completed mesh in the *estimated metric canonical* frame (map it into the
  camera with ``T_cam_obj_est``);
- ``fields/<view>.npz``: the ``ShapeField`` grids (``ShapeField.load``) plus ``surface_points``
  (V, 3) = the mesh vertices and ``surface_confidence`` (V,) = |dO/dp| at them (1/m);
- ``scene.mcap``: per view (log time k * 100 ms, frame "camera") the partial cloud (/partial), the
  completed mesh (/scene, entity "completed"), the true mesh ("truth"), the surface points coloured
  by confidence (/confidence, red = low, blue = high);
- ``completion.png``: partial input | completion | truth for the first views (world frame, z up);
- ``metrics.json``: means over successful views, failures counted by reason.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import torch
from tqdm import tqdm

from fgcore import transforms as tf
from fgcore.artifacts import atomic_path, read_table, write_json, write_table
from fgcore.config import stage_seed
from fgcore.errors import FuncGraspError
from fgcore.geometry import data as gdata, metrics as gm
from fgcore.geometry.config import InferGeometryConfig
from fgcore.geometry.field import ShapeField, write_npz
from fgcore.geometry.pose import BadViewError, PoseErrors, is_symmetric, pose_errors
from fgcore.geometry.train import load_completion_model, load_pose_model
from fgcore.geometry.tsdf import tsdf_volume
from fgcore.lazy import lazy
from fgcore.viz.scene import SceneWriter
from fgcore.artifacts import safe_name  # noqa: F401 (re-exported)
from fgcore.schemas import GEOMETRY_SCHEMA  # noqa: F401 (re-exported)

log = logging.getLogger(__name__)

plots = lazy("fgcore.viz.plots")
plt = lazy("matplotlib.pyplot")


METRIC_KEYS = ("iou", "chamfer_l1", "accuracy", "completeness", "normal_consistency")


def infer_view(view, pose_model, completion_model, cfg: InferGeometryConfig, res: int, trunc: float, n_points: int):
    """ShapeField, mesh (metric est. canonical) and vertex confidence (V,) of one view; timed."""
    t0 = time.perf_counter()
    field = ShapeField.from_view(view, pose_model, completion_model, n_points=n_points, min_points=cfg.min_points,
                                 res=res, trunc_voxels=trunc)
    mesh = field.mesh(cfg.mise_base_resolution, cfg.mise_steps, cfg.threshold)
    if len(mesh.faces) == 0:
        err = BadViewError(f"view {view.view_id}: completion is empty (no occupancy >= {cfg.threshold})", "empty completion")
        err.field = field  # the pose estimate is still reported
        raise err
    conf = field.confidence(mesh.vertices).numpy()
    return field, mesh, conf, time.perf_counter() - t0


def evaluate_view(field: ShapeField, mesh, true_mesh, T_true: np.ndarray, s_true: float, cfg: InferGeometryConfig) -> dict:
    """IoU and surface metrics (camera frame, see ``fgcore.geometry.metrics``) of one completion."""
    out = gm.surface_metrics(gm.to_camera(mesh, field.T_cam_obj), gm.to_camera(true_mesh, T_true), s_true, cfg.n_eval_points)
    out["iou"] = gm.iou(field, true_mesh, T_true, s_true, cfg.n_iou_points)
    return out


def _mean(rows: list[dict], key: str):
    vals = [r[key] for r in rows if r.get(key) is not None and np.isfinite(r[key])]
    return float(np.mean(vals)) if vals else None


def _conf_colors(conf: np.ndarray) -> np.ndarray:
    """(V,) confidence -> (V, 4) RGBA, red = lowest decile, blue = highest."""
    if len(conf) == 0:
        return np.zeros((0, 4))
    lo, hi = np.percentile(conf, 10), np.percentile(conf, 90)
    a = np.clip((conf - lo) / max(hi - lo, 1e-9), 0, 1)[:, None]
    return np.concatenate([1 - a, 0.2 * np.ones_like(a), a, np.ones_like(a)], axis=1)


def save_figure(path: Path, items: list[tuple]) -> None:
    """PNG with one row per (view, cloud_world, mesh_world, truth_world): partial | completion | truth."""
    fig = plt.figure(figsize=(9, 3 * max(len(items), 1)))
    for i, (name, cloud, mesh, truth) in enumerate(items):
        pts = np.concatenate([cloud, truth.vertices])
        for j, title in enumerate(("partial input", "completion (est. pose)", "ground truth")):
            ax = fig.add_subplot(len(items), 3, 3 * i + j + 1, projection="3d")
            if j == 0:
                plots.draw_points(ax, cloud, size=1.5)
            elif j == 1:
                plots.draw_mesh(ax, mesh, color=(0.35, 0.65, 0.35, 1.0))
                plots.draw_points(ax, cloud, size=0.5, color=(0.2, 0.45, 1.0, 0.5))
            else:
                plots.draw_mesh(ax, truth)
            plots.set_equal(ax, pts)
            ax.view_init(elev=25, azim=-60)
            ax.set_title(f"{name}\n{title}" if j == 1 else title, fontsize=8)
            ax.tick_params(labelsize=5)
    fig.tight_layout()
    plots.save_figure(fig, path)


def _new_row(view, category: str, true_mesh) -> tuple[dict, np.ndarray | None, float | None]:
    """(a ``geometry/v1`` row of ``view`` marked failed, T_cam_obj_true (4, 4) or None, true bbox diagonal (m) or None)."""
    row = {f.name: None for f in GEOMETRY_SCHEMA}
    row.update(view_id=view.view_id, object_id=view.object_id, category=category, status="failed")
    T_true = view.T_cam_obj
    s_true = float(np.linalg.norm(true_mesh.extents)) if true_mesh is not None else None
    row["T_cam_obj_true"] = T_true.reshape(-1).tolist() if T_true is not None else None
    row["scale_true"] = s_true
    return row, T_true, s_true


def _pose_fields(field: ShapeField, T_true: np.ndarray, s_true: float, sym: bool) -> dict:
    """Pose-error columns of a view: the estimate ``field.T_cam_obj`` (4, 4) vs the true T_cam_obj (4, 4)."""
    e = pose_errors(field.T_cam_obj[None], np.array([field.scale]), T_true[None], np.array([s_true]), sym)
    return dict(rot_err_deg=float(e.rot_deg[0]), trans_err_cm=float(e.trans_cm[0]), scale_err_pct=float(e.scale_pct[0]),
                up_err_deg=float(e.up_deg[0]))


def _record_failure(row: dict, exc: FuncGraspError, T_true, true_mesh, s_true, sym: bool, failures: dict) -> None:
    """Fill a failed view's row (with the pose errors when the pose was estimated) and count its reason."""
    field = getattr(exc, "field", None)
    if field is not None and T_true is not None and true_mesh is not None:  # the pose was estimated
        row.update(T_cam_obj_est=field.T_cam_obj.reshape(-1).tolist(), scale_est=field.scale, **_pose_fields(field, T_true, s_true, sym))
    key = getattr(exc, "reason", "error")
    failures[key] = failures.get(key, 0) + 1
    row["error"] = str(exc)
    log.warning("%s", exc)


def _write_view_files(out_dir: Path, view, field: ShapeField, mesh, conf: np.ndarray, T_true, s_true) -> tuple[Path, Path]:
    """Write ``meshes/<view>.ply`` (est. metric canonical frame) and ``fields/<view>.npz`` -> their paths.

    conf : (V,) confidence at the mesh vertices; T_true (4, 4) / s_true: NaN in the npz when unknown.
    """
    name = safe_name(view.view_id)
    mesh_path, field_path = out_dir / "meshes" / f"{name}.ply", out_dir / "fields" / f"{name}.npz"
    with atomic_path(mesh_path) as tmp:
        mesh.export(tmp, file_type="ply")
    nan44 = np.full((4, 4), np.nan)
    write_npz(field_path, {"occupancy": field.occupancy_grid.numpy(), "features": field.feature_grid.numpy().astype(np.float16),
                           "scale": np.float64(field.scale), "T_cam_obj": field.T_cam_obj,
                           "T_cam_obj_true": T_true if T_true is not None else nan44,
                           "scale_true": np.float64(s_true if s_true is not None else np.nan),
                           "surface_points": np.asarray(mesh.vertices, np.float32), "surface_confidence": conf.astype(np.float32)})
    return mesh_path, field_path


def _evaluate_known(row: dict, view, field: ShapeField, mesh, true_mesh, T_true, s_true, completion_model,
                    cfg: InferGeometryConfig, res: int, trunc: float, sym: bool, oracle: list) -> None:
    """Pose errors and completion metrics of a view with a known true pose and mesh; with
    ``cfg.oracle_pose`` also the completion from the true pose (appended to ``oracle``)."""
    row.update(_pose_fields(field, T_true, s_true, sym))
    row.update(evaluate_view(field, mesh, true_mesh, T_true, s_true, cfg))
    if cfg.oracle_pose:
        vol = tsdf_volume(view.depth, view.mask, view.K, T_true, s_true, res, trunc)
        f_o = ShapeField.from_volume(vol, completion_model, s_true, T_true)
        m_o = f_o.mesh(cfg.mise_base_resolution, cfg.mise_steps, cfg.threshold)
        oracle.append(evaluate_view(f_o, m_o, true_mesh, T_true, s_true, cfg) if len(m_o.faces) else {})


def _log_view(scene, k: int, view, field: ShapeField, mesh, conf: np.ndarray, T_true, true_mesh, cfg: InferGeometryConfig,
              fig_items: list) -> None:
    """View k in scene.mcap at k * 100 ms (camera frame); the first ``cfg.figure_views`` with a
    truth also go to ``fig_items`` as (view id, cloud, completion, truth) in the world frame."""
    t_ns = k * 100_000_000
    cloud = view.partial_cloud()
    scene.point_cloud("/partial", cloud, frame_id="camera", log_time_ns=t_ns)
    vc = tf.apply(field.T_cam_obj, np.asarray(mesh.vertices))
    scene.mesh("/scene", "completed", vc, mesh.faces, color=(0.35, 0.75, 0.35, 0.8), frame_id="camera", log_time_ns=t_ns)
    scene.point_cloud("/confidence", vc, colors=_conf_colors(conf), frame_id="camera", log_time_ns=t_ns)
    if T_true is not None and true_mesh is not None:
        scene.mesh("/scene", "truth", tf.apply(T_true, np.asarray(true_mesh.vertices)), true_mesh.faces,
                   color=(0.7, 0.7, 0.7, 0.4), frame_id="camera", log_time_ns=t_ns)
        if len(fig_items) < cfg.figure_views:
            Twc = view.T_world_cam
            fig_items.append((view.view_id, tf.apply(Twc, cloud), gm.to_camera(mesh, Twc @ field.T_cam_obj),
                              gm.to_camera(true_mesh, Twc @ T_true)))


def _summarize(rows: list[dict], failures: dict, oracle: list) -> dict:
    """metrics.json: counts, failures by reason, means over the evaluated views, pose error summary."""
    ok = [r for r in rows if r["status"] == "ok"]
    evaluated = [r for r in ok if r["rot_err_deg"] is not None]
    posed = [r for r in rows if r["rot_err_deg"] is not None]  # pose estimated, completion may have failed
    pose = {}
    if posed:
        pose = PoseErrors(np.array([r["rot_err_deg"] for r in posed]), np.array([r["trans_err_cm"] for r in posed]),
                          np.array([r["scale_err_pct"] for r in posed]), np.array([r["up_err_deg"] for r in posed])).summary()
    metrics = {"n_views": len(rows), "n_ok": len(ok), "n_failed": len(rows) - len(ok), "failures": failures,
               "n_evaluated": len(evaluated), "seconds_per_view": _mean(ok, "seconds"),
               "estimated_pose": {k: _mean(evaluated, k) for k in METRIC_KEYS}, "pose": pose}
    if oracle:
        metrics["true_pose"] = {k: _mean(oracle, k) for k in METRIC_KEYS}
    return metrics


def run_infer_geometry(views: list, true_meshes: dict, pose_model, completion_model, cfg: InferGeometryConfig,
                       category: str, out_dir: Path, res: int, trunc: float, n_points: int, rel_root: Path | None = None,
                       symmetric: bool | None = None) -> dict:
    """Infer every view; write the artifacts listed in the module docstring into ``out_dir``.

    ``symmetric``: compare poses by the up axis only (default: the built-in registry's entry).

    ``true_meshes``: {object_id: canonical mesh} for the metrics (views of other objects get none).
    ``rel_root``: paths in the table are relative to it (the repo root) when given.
    """
    torch.set_grad_enabled(True)
    (out_dir / "meshes").mkdir(parents=True, exist_ok=True)
    (out_dir / "fields").mkdir(parents=True, exist_ok=True)
    rel = (lambda p: str(p.relative_to(rel_root))) if rel_root is not None else str
    rows, failures, fig_items, oracle = [], {}, [], []
    sym = is_symmetric(category) if symmetric is None else symmetric
    scene = SceneWriter(out_dir / "scene.mcap", metadata={"category": category, "frame": "camera"})
    for k, view in enumerate(tqdm(views, desc=f"infer_geometry {category}", mininterval=5)):
        true_mesh = true_meshes.get(view.object_id)
        row, T_true, s_true = _new_row(view, category, true_mesh)
        try:
            field, mesh, conf, secs = infer_view(view, pose_model, completion_model, cfg, res, trunc, n_points)
        except FuncGraspError as exc:
            _record_failure(row, exc, T_true, true_mesh, s_true, sym, failures)
            rows.append(row)
            continue
        mesh_path, field_path = _write_view_files(out_dir, view, field, mesh, conf, T_true, s_true)
        row.update(status="ok", T_cam_obj_est=field.T_cam_obj.reshape(-1).tolist(), scale_est=field.scale,
                   mesh_path=rel(mesh_path), field_path=rel(field_path), n_vertices=len(mesh.vertices),
                   confidence_mean=float(conf.mean()), seconds=secs)
        if T_true is not None and true_mesh is not None:
            _evaluate_known(row, view, field, mesh, true_mesh, T_true, s_true, completion_model, cfg, res, trunc, sym, oracle)
        _log_view(scene, k, view, field, mesh, conf, T_true, true_mesh, cfg, fig_items)
        rows.append(row)
    scene.close()
    table = {f.name: pa.array([r[f.name] for r in rows], type=f.type) for f in GEOMETRY_SCHEMA}
    write_table(pa.table(table, schema=GEOMETRY_SCHEMA), GEOMETRY_SCHEMA, out_dir / "geometry.parquet")
    if fig_items:
        save_figure(out_dir / "completion.png", fig_items)
    metrics = _summarize(rows, failures, oracle)
    write_json(metrics, out_dir / "metrics.json")
    return metrics


def run_stage(base, cfg: InferGeometryConfig, comp_cfg, category: str, objects_path, views_path, pose_path,
              comp_path, tmp_dir: Path, final_dir: Path, root=".") -> dict:
    """The infer_geometry stage: test-split views of ``category`` from the render stage (or, when it
    has none, views rendered here of the test objects, as in training), trained models, artifacts
    written into ``tmp_dir`` with table paths pointing at ``final_dir`` (the folder after the rename)."""
    torch.set_num_threads(base.threads)
    pose_model, pose_blob = load_pose_model(pose_path)
    comp_model, comp_blob = load_completion_model(comp_path)
    ccfg = comp_blob["config"]
    test = gdata.require_objects(gdata.load_objects(objects_path, category, "test", root), category, "test", objects_path)
    views, source = gdata.view_set(test, views_path, category, "test", comp_cfg.synth, stage_seed(base, "geometry_views", category) + 1)
    if cfg.max_views:
        views = views[: cfg.max_views]
    metrics = run_infer_geometry(views, {o.object_id: o.mesh for o in test}, pose_model, comp_model, cfg, category, tmp_dir,
                                 int(ccfg["resolution"]), float(ccfg["trunc_voxels"]), int(pose_blob["config"]["n_points"]),
                                 symmetric=base.category(category).symmetric)
    metrics["views_source"] = source
    write_json(metrics, tmp_dir / "metrics.json")
    _relocate(tmp_dir, final_dir)
    return metrics


def _relocate(tmp_dir: Path, final_dir: Path) -> None:
    """Rewrite geometry.parquet's mesh/field paths from ``tmp_dir`` to ``final_dir`` (relative, posix)."""
    t = read_table(tmp_dir / "geometry.parquet", GEOMETRY_SCHEMA)
    cols = {}
    for name in ("mesh_path", "field_path"):
        vals = t.column(name).to_pylist()
        cols[name] = [None if v is None else (final_dir / Path(v).relative_to(tmp_dir)).as_posix() for v in vals]
    for name, vals in cols.items():
        t = t.set_column(t.schema.get_field_index(name), GEOMETRY_SCHEMA.field(name), pa.array(vals, pa.string()))
    write_table(t, GEOMETRY_SCHEMA, tmp_dir / "geometry.parquet")
