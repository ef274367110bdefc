"""Observation -> View: a user's depth frame (files or an MCAP recording) as a ``fgcore.views.View``
(segmentation and the table frame found when not given)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fgcore.errors import FuncGraspError

from fgcore.predict.settings import PredictConfig


@dataclass(frozen=True)
class Observation:
    """Where the frame comes from: files (``depth`` + ``intrinsics``) or an MCAP recording (``mcap``).

    Files: ``depth`` .png (uint16 mm) or .npy (float m); ``intrinsics`` JSON {fx, fy, cx, cy,
    width, height}; optional ``mask`` PNG (non-zero = object); optional ``T_world_cam`` JSON
    (a 4x4 nested list, or ``{"T_world_cam": ...}``) or .npy (4, 4).
    Recording: ``topic_prefix`` (or explicit ``depth_topic`` / ``mask_topic`` /
    ``calibration_topic``), ``frame`` = the world frame T_world_cam maps into, and the view by
    ``view_index`` (position among its depth frames) or ``log_time_ns`` (exact log time).
    ``mask`` and ``T_world_cam`` files also override the recording's.
    """

    depth: Path | None = None
    intrinsics: Path | None = None
    mask: Path | None = None
    T_world_cam: Path | None = None
    mcap: Path | None = None
    topic_prefix: str = "/camera"
    frame: str = "world"
    view_index: int = 0
    log_time_ns: int | None = None
    depth_topic: str | None = None
    mask_topic: str | None = None
    calibration_topic: str | None = None


@dataclass
class ObservedView:
    """The observation as a View plus how its mask and world frame were obtained.

    view : the View (mask set; ``T_world_cam`` maps the OpenCV camera into a world with the table
    at z = 0, z up). mask_source : "given" | "recording" | "segmented". world_source : "given" |
    "recording" | "table_plane". table_plane : (normal (3,), d) in the camera frame, or None.
    """

    view: Any
    mask_source: str
    world_source: str
    table_plane: tuple[np.ndarray, float] | None = None


def load_T_world_cam(path: str | Path) -> np.ndarray:
    """Read a rigid (4, 4) ``T_world_cam`` from JSON (nested list / 16 numbers / {"T_world_cam": ...}) or .npy."""
    from fgcore.transforms import is_rigid

    path = Path(path)
    if not path.is_file():
        raise FuncGraspError(f"{path}: T_world_cam file not found")
    try:
        if path.suffix.lower() == ".npy":
            T = np.load(path, allow_pickle=False)
        else:
            data = json.loads(path.read_text())
            if isinstance(data, dict):
                if "T_world_cam" not in data:
                    raise FuncGraspError(f"{path}: expected a 4x4 list or an object with key 'T_world_cam'")
                data = data["T_world_cam"]
            T = np.asarray(data, dtype=np.float64)
    except FuncGraspError:
        raise
    except Exception:
        raise FuncGraspError(f"{path}: not a readable 4x4 matrix (JSON or .npy)") from None
    T = np.asarray(T, dtype=np.float64)
    if T.size != 16:
        raise FuncGraspError(f"{path}: T_world_cam must be 4x4, got shape {T.shape}")
    T = T.reshape(4, 4)
    if not bool(is_rigid(T, atol=1e-3)):
        raise FuncGraspError(f"{path}: T_world_cam is not a rigid transform (orthonormal rotation, last row 0 0 0 1)")
    return T


def _pick_view(obs: Observation):
    """The chosen View of the recording (by index or log time) with a one-line error otherwise."""
    from fgcore.views import read_views

    it = read_views(obs.mcap, obs.topic_prefix, world_frame=obs.frame, depth_topic=obs.depth_topic,
                    mask_topic=obs.mask_topic, calibration_topic=obs.calibration_topic)
    n = 0
    for k, v in enumerate(it):
        n = k + 1
        if (obs.log_time_ns is not None and v.log_time_ns == obs.log_time_ns) or (obs.log_time_ns is None and k == obs.view_index):
            it.close()
            return v
    what = f"log time {obs.log_time_ns} ns" if obs.log_time_ns is not None else f"view index {obs.view_index}"
    raise FuncGraspError(f"{obs.mcap}: no view at {what} (the recording has {n} view(s))")


def _check_mask(mask: np.ndarray, depth: np.ndarray, cfg: PredictConfig, where: str) -> None:
    n = int(mask.sum())
    if n == 0:
        raise FuncGraspError(f"{where}: the object mask is empty")
    if n < cfg.segment.min_mask_pixels:
        raise FuncGraspError(f"{where}: the object mask has {n} pixels, fewer than the minimum {cfg.segment.min_mask_pixels} (predict.segment.min_mask_pixels)")
    valid = int((mask & (depth > 0)).sum())
    if valid < cfg.min_points:
        raise FuncGraspError(f"{where}: only {valid} mask pixels have a depth return, need >= {cfg.min_points} (predict.min_points)")


def observe(obs: Observation, cfg: PredictConfig, seed: int = 0) -> ObservedView:
    """Load the observation into a View with a mask and a table world frame.

    Raises a one-line ``FuncGraspError`` for: no or two observation sources, missing files, depth
    without valid pixels or at an impossible range, implausible focal lengths, intrinsics or mask
    of another size, an empty or too small mask, no
    object on the table, a non-rigid ``T_world_cam``, a view index / log time not in the recording.
    """
    from fgcore import observation as ob
    from fgcore.views import View

    if obs.mcap is not None and obs.depth is not None:
        raise FuncGraspError("observation: give either --depth (with --intrinsics) or --mcap, not both")
    if obs.mcap is None and obs.depth is None:
        raise FuncGraspError("observation: give --depth with --intrinsics, or --mcap")
    if obs.mcap is not None:
        v = _pick_view(obs)
        depth, K, frame_id = np.where(np.isfinite(v.depth) & (v.depth > 0), v.depth, 0).astype(np.float32), v.K, v.frame_id
        where = f"{obs.mcap} view {v.view_id}"
        if not (depth > 0).any():
            raise FuncGraspError(f"{where}: depth has no valid pixel (all zero or NaN)")
        ob.check_focal(K, depth.shape, where)
        mask, mask_source = (v.mask, "recording") if v.mask is not None else (None, None)
        has_tf = not np.array_equal(v.T_world_cam, np.eye(4))  # read_views gives identity without a /tf chain
        T_wc, world_source = (v.T_world_cam, "recording") if has_tf else (None, None)
        view_id, log_time, object_id = v.view_id, v.log_time_ns, v.object_id
    else:
        if obs.intrinsics is None:
            raise FuncGraspError(f"{obs.depth}: --intrinsics is required with --depth")
        depth = ob.load_depth(obs.depth)
        intr = ob.load_intrinsics(obs.intrinsics)
        ob.check_intrinsics(depth, intr, str(obs.intrinsics))
        K, frame_id, where = intr.K, "camera", str(obs.depth)
        mask = mask_source = T_wc = world_source = None
        view_id, log_time, object_id = Path(obs.depth).stem, 0, None
    ob.check_depth_range(depth, where)
    if obs.mask is not None:
        mask, mask_source = ob.load_mask(obs.mask, depth.shape), "given"
        where = str(obs.mask)
    if obs.T_world_cam is not None:
        T_wc, world_source = load_T_world_cam(obs.T_world_cam), "given"
    plane = None
    if mask is None:
        mask, n, d = ob.segment_object(depth, K, cfg.segment, seed)
        mask_source, plane = "segmented", (n, d)
        where = f"{where} (segmented mask)"
    _check_mask(np.asarray(mask, bool), depth, cfg, where)
    if T_wc is None:
        if plane is None:  # a mask without a world frame: fit the table to the pixels outside it
            pts, _ = ob.back_project(depth, K, ~np.asarray(mask, bool))
            plane = ob.fit_table_plane(pts, cfg.segment, seed)
        obj_pts, _ = ob.back_project(depth, K, np.asarray(mask, bool))
        T_wc, world_source = ob.table_frame(plane[0], plane[1], obj_pts), "table_plane"
    view = View(view_id=view_id, depth=depth, K=K, T_world_cam=T_wc, mask=mask, object_id=object_id,
                log_time_ns=int(log_time), frame_id=frame_id or "camera")
    return ObservedView(view, mask_source, world_source, plane)


