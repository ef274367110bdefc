"""Observation -> View: a user's depth frame (files or an MCAP recording) as a ``fgcore.views.View``
(segmentation and the table frame found when not given)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fgcore import observation as ob
from fgcore import views
from fgcore.errors import FuncGraspError
from fgcore.predict.settings import PredictConfig
from fgcore.transforms import is_rigid


@dataclass(frozen=True)
class Observation:
    """Where the frame comes from: files (``depth`` + ``intrinsics``), an MCAP recording
    (``mcap``) or a Contact-GraspNet style ``npz`` (``fgcore.observation.load_cgn_npz``).

    Files: ``depth`` .png (uint16 mm) or .npy (float m); ``intrinsics`` JSON {fx, fy, cx, cy,
    width, height}; optional ``mask`` PNG (non-zero = object); optional ``T_world_cam`` JSON
    (a 4x4 nested list, or ``{"T_world_cam": ...}``) or .npy (4, 4).
    Recording: ``topic_prefix`` (or explicit ``depth_topic`` / ``mask_topic`` /
    ``calibration_topic``), ``frame`` = the world frame T_world_cam maps into, and the view by
    ``view_index`` (position among its depth frames) or ``log_time_ns`` (exact log time).
    ``mask`` and ``T_world_cam`` files also override the recording's.
    """

    depth: Path | None = None
    depth_scale: float = 0.001
    """Metres per unit of a 16-bit depth PNG (0.001: millimetres; a ``.npy`` is always metres)."""
    intrinsics: Path | None = None
    mask: Path | None = None
    T_world_cam: Path | None = None
    mcap: Path | None = None
    npz: Path | None = None
    """A Contact-GraspNet style input ``.npz`` (depth, K[, segmap]) instead of files or a recording."""
    segment_id: int | None = None
    """The npz segmap's instance id of the object (default: its only one)."""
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
    it = views.read_views(obs.mcap, obs.topic_prefix, world_frame=obs.frame, depth_topic=obs.depth_topic,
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
    of another size, an empty or too small mask, no object on the table, a non-rigid
    ``T_world_cam``, a view index / log time not in the recording.
    """
    given = [name for name, v in (("--depth", obs.depth), ("--mcap", obs.mcap), ("--npz", obs.npz)) if v is not None]
    if len(given) > 1:
        raise FuncGraspError(f"observation: give one of --depth (with --intrinsics), --mcap or --npz, not both {' and '.join(given)}")
    if not given:
        raise FuncGraspError("observation: give --depth with --intrinsics, or --mcap, or --npz")
    if obs.segment_id is not None and obs.npz is None:
        raise FuncGraspError("--segment-id: only with --npz (a Contact-GraspNet segmap)")
    D: tuple[float, ...] = ()
    if obs.npz is not None:
        depth, K, mask = ob.load_cgn_npz(obs.npz, obs.segment_id)
        frame_id, where, mask_source = "camera", str(obs.npz), "given" if mask is not None else None
        T_wc = world_source = None
        view_id, log_time, object_id = Path(obs.npz).stem, 0, None
    elif obs.mcap is not None:
        v = _pick_view(obs)
        depth, K, frame_id = np.where(np.isfinite(v.depth) & (v.depth > 0), v.depth, 0).astype(np.float32), v.K, v.frame_id
        where = f"{obs.mcap} view {v.view_id}"
        mask, mask_source = (v.mask, "recording") if v.mask is not None else (None, None)
        has_tf = not np.array_equal(v.T_world_cam, np.eye(4))  # read_views gives identity without a /tf chain
        T_wc, world_source = (v.T_world_cam, "recording") if has_tf else (None, None)
        view_id, log_time, object_id, D = v.view_id, v.log_time_ns, v.object_id, v.D
    else:
        if obs.intrinsics is None:
            raise FuncGraspError(f"{obs.depth}: --intrinsics is required with --depth")
        depth = ob.load_depth(obs.depth, obs.depth_scale)
        intr = ob.load_intrinsics(obs.intrinsics)
        ob.check_intrinsics(depth, intr, str(obs.intrinsics))
        K, frame_id, where, D = intr.K, "camera", str(obs.depth), intr.D
        mask = mask_source = T_wc = world_source = None
        view_id, log_time, object_id = Path(obs.depth).stem, 0, None
    if obs.mask is not None:
        mask, mask_source = ob.load_mask(obs.mask, depth.shape), "given"
    if obs.T_world_cam is not None:
        T_wc, world_source = load_T_world_cam(obs.T_world_cam), "given"
    return observe_arrays(depth, K, cfg, mask=mask, T_world_cam=T_wc, dist_coeffs=D, seed=seed, view_id=view_id, where=where,
                          mask_where=str(obs.mask) if obs.mask is not None else None, frame_id=frame_id, log_time_ns=log_time,
                          object_id=object_id, mask_source=mask_source or "given", world_source=world_source or "given")


def _as_depth(depth, where: str) -> np.ndarray:
    d = np.asarray(depth)
    if d.ndim != 2 or not np.issubdtype(d.dtype, np.floating):
        raise FuncGraspError(f"{where}: depth must be an (H, W) float array in metres, got {d.dtype} {d.shape}")
    return np.where(np.isfinite(d) & (d > 0), d, 0).astype(np.float32)


def _as_K(K, where: str) -> np.ndarray:
    K = np.asarray(K, dtype=np.float64)
    if K.shape != (3, 3) or not np.isfinite(K).all() or K[2, 2] != 1 or K[0, 1] or K[1, 0] or K[2, 0] or K[2, 1]:
        raise FuncGraspError(f"{where}: K must be a finite pinhole matrix [[fx, 0, cx], [0, fy, cy], [0, 0, 1]], got {K.tolist()}")
    return K


def observe_arrays(depth: np.ndarray, K: np.ndarray, cfg: PredictConfig, *, mask: np.ndarray | None = None,
                   T_world_cam: np.ndarray | None = None, dist_coeffs=None, seed: int = 0, view_id: str = "frame",
                   where: str = "observation", mask_where: str | None = None, frame_id: str = "camera", log_time_ns: int = 0,
                   object_id: str | None = None, mask_source: str = "given", world_source: str = "given") -> ObservedView:
    """An ObservedView from arrays: depth (H, W) metres (0/NaN = no return), K (3, 3), optional mask
    (H, W) (non-zero = object; default: segmented from the table), ``T_world_cam`` (4, 4) rigid
    (default: the fitted table plane as the world, z up) and lens distortion ``dist_coeffs``
    (plumb_bob k1, k2, p1, p2[, k3]: depth and mask are undistorted first, ``observation.undistort``).
    One-line ``FuncGraspError`` naming ``where`` (the depth's source; ``mask_where`` the mask's)
    for impossible input."""
    depth, K = _as_depth(depth, where), _as_K(K, where)
    if not (depth > 0).any():
        raise FuncGraspError(f"{where}: depth has no valid pixel (all zero or NaN)")
    ob.check_focal(K, depth.shape, where)
    ob.check_depth_range(depth, where)
    if mask is not None:
        mask = np.asarray(mask)
        if mask.shape != depth.shape:
            raise FuncGraspError(f"{mask_where or where}: mask is {mask.shape[1]}x{mask.shape[0]} but depth is {depth.shape[1]}x{depth.shape[0]}")
        mask = mask.astype(bool)
    if T_world_cam is not None:
        T_world_cam = np.asarray(T_world_cam, dtype=np.float64)
        if T_world_cam.shape != (4, 4) or not bool(is_rigid(T_world_cam, atol=1e-3)):
            raise FuncGraspError(f"{where}: T_world_cam must be a rigid (4, 4) transform")
    if dist_coeffs is not None and len(dist_coeffs):
        depth, mask = ob.undistort(depth, K, tuple(float(x) for x in dist_coeffs), mask)
    plane = None
    if mask is None:
        mask, n, d = ob.segment_object(depth, K, cfg.segment, seed)
        mask_source, plane = "segmented", (n, d)
        mask_where = f"{where} (segmented mask)"
    _check_mask(np.asarray(mask, bool), depth, cfg, mask_where or where)
    if T_world_cam is None:
        if plane is None:  # a mask without a world frame: fit the table to the pixels outside it
            pts, _ = ob.back_project(depth, K, ~np.asarray(mask, bool))
            plane = ob.fit_table_plane(pts, cfg.segment, seed)
        obj_pts, _ = ob.back_project(depth, K, np.asarray(mask, bool))
        T_world_cam, world_source = ob.table_frame(plane[0], plane[1], obj_pts), "table_plane"
    view = views.View(view_id=view_id, depth=depth, K=K, T_world_cam=T_world_cam, mask=mask, object_id=object_id,
                         log_time_ns=int(log_time_ns), frame_id=frame_id or "camera")
    return ObservedView(view, mask_source, world_source, plane)
