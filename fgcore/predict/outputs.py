"""``predict``'s outputs: summary, best.png, scene.mcap, grasps.parquet (``write_outputs``)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from fgcore import transforms as tf
from fgcore.artifacts import atomic_dir, write_json
from fgcore.errors import FuncGraspError
from fgcore.grasps import write_grasps
from fgcore.lazy import lazy
from fgcore.predict.api import Grasps
from fgcore.predict.core import PredictResult
from fgcore.predict.settings import PredictConfig
from fgcore.transforms import matrix_to_quat
from fgcore.viz.wire import gripper_segments

plots = lazy("fgcore.viz.plots")
plt = lazy("matplotlib.pyplot")
viz_scene = lazy("fgcore.viz.scene")


def _spread(n: int, k: int) -> np.ndarray:
    """Up to ``k`` indices evenly spread over range(n), always including 0."""
    return np.unique(np.linspace(0, n - 1, min(n, k)).astype(int)) if n else np.zeros(0, int)


def _is_timing(stat: str) -> bool:
    """Whether a transfer statistic is a wall-clock timing (``infer_ms_collision``, ...)."""
    return "_ms_" in stat


def summary(result: PredictResult) -> dict:
    """A JSON-able summary: counts, sources, estimated pose, the best grasp, timings (``timings_s``:
    the steps' seconds and the transfer's own millisecond timings, ``*_ms_*``; wall-clock, so they
    go to timings.json, not to the deterministic summary.json)."""
    T_obj, T_cam, w = result.poses()
    out = {
        "category": result.category,
        "view_id": result.observed.view.view_id,
        "mask_source": result.observed.mask_source,
        "world_source": result.observed.world_source,
        "n_mask_pixels": int(result.observed.view.mask.sum()),
        "n_grasps": result.n_grasps,
        "T_world_cam": result.observed.view.T_world_cam,
        "T_cam_obj_est": result.T_cam_obj,
        "scale_est": result.scale,
        "stats": {k: v for k, v in result.stats.items() if not _is_timing(k)},
        "timings_s": {**result.timings, **{k: v for k, v in result.stats.items() if _is_timing(k)}},
        "best": None,
    }
    if len(T_cam):
        conf = result.grasps.column("confidence").to_numpy()
        Tb = T_cam[0]
        out["best"] = {"T_cam_gripper": Tb, "T_world_gripper": result.T_world_gripper[0], "T_obj_gripper": T_obj[0],
                       "position_cam": Tb[:3, 3], "quaternion_xyzw_cam": matrix_to_quat(Tb[:3, :3]),
                       "width": float(w[0]), "confidence": float(conf[0])}
    return out


def format_summary(s: dict) -> str:
    """Human-readable lines of ``summary``."""
    lines = [f"{s['n_grasps']} grasps for a {s['category']} (view {s['view_id']}; mask {s['mask_source']}, "
             f"{s['n_mask_pixels']} px; world frame {s['world_source']}; estimated size {100 * s['scale_est']:.1f} cm)"]
    b = s["best"]
    if b is not None:
        p, q = np.asarray(b["position_cam"]), np.asarray(b["quaternion_xyzw_cam"])
        lines.append(f"best grasp (camera frame): position [{p[0]:.4f}, {p[1]:.4f}, {p[2]:.4f}] m, "
                     f"quaternion xyzw [{q[0]:.4f}, {q[1]:.4f}, {q[2]:.4f}, {q[3]:.4f}], width {b['width']:.4f} m, "
                     f"confidence {b['confidence']:.2f}")
        lines.append("T_cam_gripper = " + json.dumps(np.round(np.asarray(b["T_cam_gripper"]), 5).tolist()))
    st = s["stats"]
    lines.append(f"transfer: {st.get('n_transferred', 0)} transferred, {st.get('n_survived', 0)} survived the simulator, "
                 f"{st.get('n_below_table', 0)} below the table dropped")
    if st.get("transfer_error"):
        lines.append(f"no grasps: {st['transfer_error']}")
    lines.append("time per step (s): " + ", ".join(f"{k} {v:.2f}" for k, v in s["timings_s"].items() if not _is_timing(k)))
    return "\n".join(lines)


def save_best_png(path: str | Path, result: PredictResult, n_best: int = 10, max_faces: int = 6000, max_points: int = 4000) -> Path:
    """PNG: the completed mesh with the best ``n_best`` grasps (green, the best thicker) over the
    whole input cloud (object blue, rest grey), world frame (table z = 0, z up), two views.

    At most ``max_faces`` of the mesh's faces (every k-th: fewer leave visible holes) and
    ``max_points`` of each cloud are drawn (evenly spread): matplotlib's 3D drawing cost grows with
    them, and it is part of every frame."""
    view = result.observed.view
    Twc = view.T_world_cam
    obj = tf.apply(Twc, view.partial_cloud().astype(np.float64))
    full = view.depth > 0
    v, u = np.nonzero(full & ~view.mask)
    z = view.depth[v, u].astype(np.float64)
    rest = np.stack([(u - view.K[0, 2]) * z / view.K[0, 0], (v - view.K[1, 2]) * z / view.K[1, 1], z], 1)
    rest = tf.apply(Twc, rest)
    lo, hi = obj.min(0), obj.max(0)
    pad = 0.08
    near = (rest >= lo - pad).all(1) & (rest <= hi + pad).all(1)
    rest = rest[near]
    T_wo = Twc @ result.T_cam_obj
    mesh = result.mesh.copy()
    mesh.apply_transform(T_wo)
    _, _, w = result.poses()
    Tw = result.T_world_gripper[:n_best]
    fig = plt.figure(figsize=(10, 5))
    pts = [obj, np.asarray(mesh.vertices)] + ([gripper_segments(Tw, w[: len(Tw)]).reshape(-1, 3)] if len(Tw) else [])
    allp = np.concatenate(pts)
    for i, (elev, azim) in enumerate(((30, -60), (65, 30))):
        ax = fig.add_subplot(1, 2, i + 1, projection="3d")
        plots.draw_points(ax, rest, color=(0.6, 0.6, 0.6, 0.35), size=0.5, max_points=max_points)
        plots.draw_mesh(ax, mesh, color=(0.4, 0.75, 0.45, 0.55), max_faces=max_faces)
        plots.draw_points(ax, obj, color=(0.2, 0.45, 1.0, 0.8), size=0.8, max_points=max_points)
        if len(Tw) > 1:
            plots.draw_grippers(ax, Tw[1:], w[1 : len(Tw)], colors=[(0.1, 0.6, 0.1, 1.0)] * (len(Tw) - 1), linewidth=0.8)
        if len(Tw):
            plots.draw_grippers(ax, Tw[:1], w[:1], colors=[(0.85, 0.1, 0.1, 1.0)], linewidth=2.0)
        plots.set_equal(ax, allp)
        ax.view_init(elev=elev, azim=azim)
        ax.set_axis_off()
    fig.suptitle(f"{result.category}: {result.n_grasps} grasps; best {min(n_best, result.n_grasps)} "
                 "(red = best) on the completed shape (green) over the input cloud (blue)", fontsize=9)
    fig.tight_layout()
    return plots.save_figure(fig, path)


def write_scene(path: str | Path, result: PredictResult, cfg: PredictConfig) -> Path:
    """scene.mcap: /tf world->camera->object, /input (object cloud, camera), /scene_cloud (all depth
    points), /scene (completed mesh), /primitives (centres as spheres), /grasps (spread over the
    ranking) and /best (the 10 best, one entity each, with rank/width/confidence), log time 0."""
    view = result.observed.view
    T_obj, _, w = result.poses()
    conf = result.grasps.column("confidence").to_numpy() if result.n_grasps else np.zeros(0)
    meta = {"category": result.category, "view_id": view.view_id, "n_grasps": str(result.n_grasps),
            "frames": "world -> camera (OpenCV) -> object (estimated canonical)"}
    sw = viz_scene.SceneWriter(path, metadata=meta)
    sw.transform("world", "camera", view.T_world_cam)
    sw.transform("camera", "object", result.T_cam_obj)
    sw.point_cloud("/input", view.partial_cloud(), frame_id="camera", colors=(0.2, 0.45, 1.0, 1.0))
    valid = np.isfinite(view.depth) & (view.depth > 0)
    v, u = np.nonzero(valid)
    keep = _spread(len(v), cfg.max_cloud_points)
    v, u = v[keep], u[keep]
    z = view.depth[v, u].astype(np.float64)
    K = view.K
    allp = np.stack([(u - K[0, 2]) * z / K[0, 0], (v - K[1, 2]) * z / K[1, 1], z], 1)
    sw.point_cloud("/scene_cloud", allp, frame_id="camera", colors=(0.6, 0.6, 0.6, 0.6))
    sw.mesh("/scene", "completed", result.mesh.vertices, result.mesh.faces, color=(0.35, 0.75, 0.4, 0.7), frame_id="object")
    ok = np.isfinite(result.centres).all(axis=1)
    if ok.any():
        sw.spheres("/primitives", "centres", result.centres[ok], 0.004, frame_id="object")
    if len(T_obj):
        idx = _spread(len(T_obj), cfg.scene_grasps)
        sw.grippers("/grasps", "grasps", T_obj[idx], w[idx], colors=(0.55, 0.55, 0.55, 0.8), frame_id="object")
        nb = min(10, len(T_obj))
        cols = np.array([(0.9, 0.1, 0.1, 1.0)] + [(0.1, 0.7, 0.1, 1.0)] * (nb - 1))
        md = [{"rank": str(i), "width": f"{w[i]:.4f}", "confidence": f"{conf[i]:.3f}"} for i in range(nb)]
        sw.grippers("/best", "best", T_obj[:nb], w[:nb], colors=cols, frame_id="object", per_grasp=True, metadata=md, thickness=3.0)
    return sw.close()


def check_out_dir(out_dir: str | Path) -> Path:
    """``out_dir`` if ``write_outputs`` may replace it: new, empty, or an earlier predict output in
    a writable folder; else a one-line ``FuncGraspError`` (checked before any computation)."""
    out_dir = Path(out_dir)
    if out_dir.exists() and (not out_dir.is_dir() or (any(out_dir.iterdir()) and not (out_dir / "summary.json").is_file())):
        raise FuncGraspError(f"{out_dir}: exists and is not an earlier predict output; choose a new or empty --out folder")
    parent = out_dir.absolute().parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise FuncGraspError(f"{out_dir}: cannot be created ({parent} is not a folder)")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise FuncGraspError(f"{out_dir}: cannot be written (no write permission in {parent})")
    return out_dir


EXPORTS = {"acronym": "grasps.h5", "contact_graspnet": "grasps_cgn.npz", "ros2": "grasps_ros2.mcap"}
"""``--format`` names -> the extra file written beside grasps.parquet (``Grasps.to_*``)."""


def write_outputs(result: PredictResult, out_dir: str | Path, cfg: PredictConfig, formats: tuple[str, ...] = ()) -> dict:
    """Write grasps.parquet, scene.mcap, best.png, summary.json (byte-identical for the same
    inputs), timings.json and the ``formats`` exports (``EXPORTS``: ``acronym`` -> grasps.h5 and
    mesh.ply, ``contact_graspnet`` -> grasps_cgn.npz, ``ros2`` -> grasps_ros2.mcap) into ``out_dir`` (replaced atomically as a
    whole) -> the summary dict."""
    out_dir = check_out_dir(out_dir)
    s = summary(result)
    with atomic_dir(out_dir) as tmp:
        write_grasps(result.grasps, tmp / "grasps.parquet")
        write_scene(tmp / "scene.mcap", result, cfg)
        save_best_png(tmp / "best.png", result, cfg.figure_grasps)
        write_json({k: v for k, v in s.items() if k != "timings_s"}, tmp / "summary.json")  # deterministic
        write_json(s["timings_s"], tmp / "timings.json")  # wall-clock seconds: differs run to run
        if formats:
            grasps = Grasps.from_result(result)
            if "acronym" in formats:
                grasps.to_acronym_h5(tmp / EXPORTS["acronym"])
            if "contact_graspnet" in formats:
                grasps.to_contact_graspnet_npz(tmp / EXPORTS["contact_graspnet"])
            if "ros2" in formats:
                grasps.to_ros2_mcap(tmp / EXPORTS["ros2"])
    return s
