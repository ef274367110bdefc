"""The ``funcgrasp predict`` command (not a DVC stage): grasps for a user's own depth frame or recording.

Thin: parse options, load settings, call ``fgcore.predict.GraspPredictor`` (the Python API),
write, print the summary.
``fgcore.predict`` is imported when ``main`` runs (``fgcore.lazy``) so ``funcgrasp --help`` stays fast.
"""

from __future__ import annotations

import logging
import math
import time
from pathlib import Path
from typing import Optional

import typer

from fgcore.errors import FuncGraspError
from fgcore.lazy import blocked_import, lazy

fg_predict = lazy("fgcore.predict")
predict_outputs = lazy("fgcore.predict.outputs")
predict_settings = lazy("fgcore.predict.settings")


def main(
    category: str = typer.Option(..., help="object category (a name under params.yaml categories: mug, bowl, bottle by default)"),
    out: str = typer.Option(..., help="output folder (created or replaced atomically): grasps.parquet, scene.mcap, best.png, summary.json"),
    depth: Optional[str] = typer.Option(None, help="depth image: 16-bit PNG in millimetres (see --depth-scale) or float .npy in metres (0/NaN = no return)"),
    depth_scale: float = typer.Option(0.001, help="metres per unit of a 16-bit depth PNG (0.001 = millimetres)"),
    intrinsics: Optional[str] = typer.Option(None, help="intrinsics JSON {fx, fy, cx, cy, width, height[, D: plumb_bob k1 k2 p1 p2 k3]} (with --depth)"),
    mask: Optional[str] = typer.Option(None, help="instance mask PNG, non-zero = object (default: segment the object from the table)"),
    T_world_cam: Optional[str] = typer.Option(None, "--T-world-cam", help="camera pose as JSON 4x4 or .npy (default: the table plane from the depth)"),
    mcap: Optional[str] = typer.Option(None, help="an MCAP recording with depth/calibration (and mask) topics instead of --depth"),
    npz: Optional[str] = typer.Option(None, help="a Contact-GraspNet style .npz (depth in m, K, optional segmap) instead of --depth"),
    segment_id: Optional[int] = typer.Option(None, help="with --npz: the segmap's instance id of the object (default: its only one)"),
    topic_prefix: str = typer.Option("/camera", help="recording topics <prefix>/depth, <prefix>/mask, <prefix>/calibration"),
    depth_topic: Optional[str] = typer.Option(None, help="override the recording's depth topic"),
    mask_topic: Optional[str] = typer.Option(None, help="override the recording's mask topic"),
    calibration_topic: Optional[str] = typer.Option(None, help="override the recording's calibration topic"),
    frame: str = typer.Option("world", help="recording: the world frame on /tf that T_world_cam maps into"),
    view_index: int = typer.Option(0, help="recording: which depth frame (0 = first)"),
    log_time_ns: Optional[int] = typer.Option(None, help="recording: pick the view at this log time (ns) instead of --view-index"),
    bundle: str = typer.Option("artifacts", help="folder of trained artifacts in the artifacts/ layout"),
    params: Optional[str] = typer.Option("params.yaml", help="params file (sections base, predict, transfer, sim, infer_geometry); "
                                                             "missing sections take defaults"),
    seed: Optional[int] = typer.Option(None, help="random seed (default: base.seed of the params file)"),
    format: str = typer.Option("", "--format", help="extra exports, comma separated: acronym (grasps.h5 + mesh.ply), contact_graspnet (grasps_cgn.npz), "
                                                   "ros2 (grasps_ros2.mcap: PoseArray, MarkerArray, scores)"),
) -> None:
    """Dense grasps for one RGB-D frame (files or an MCAP recording) of an unseen object of a known category."""
    with blocked_import("pandas", "funcgrasp predict uses none; pyarrow would import it at its first array (0.3 s a frame)"):
        fg_predict.check_out_dir(out)
        formats = tuple(f.strip() for f in format.split(",") if f.strip())
        for f in formats:
            if f not in predict_outputs.EXPORTS:
                raise FuncGraspError(f"--format: unknown format {f!r} (known: {', '.join(predict_outputs.EXPORTS)})")
        if not (math.isfinite(depth_scale) and 0 < depth_scale < 1e3):
            raise FuncGraspError(f"--depth-scale: must be a positive number of metres per unit, got {depth_scale}")
        if view_index < 0:
            raise FuncGraspError(f"--view-index: must be >= 0, got {view_index}")
        settings = predict_settings.settings_for(params or None, seed)
        settings.base.category(category)  # an unknown name is a one-line error naming the registry
        p = lambda s: Path(s) if s else None  # noqa: E731
        obs = fg_predict.Observation(depth=p(depth), depth_scale=depth_scale, intrinsics=p(intrinsics), mask=p(mask), T_world_cam=p(T_world_cam),
                                     mcap=p(mcap), npz=p(npz), segment_id=segment_id,
                                     topic_prefix=topic_prefix, frame=frame, view_index=view_index, log_time_ns=log_time_ns,
                                     depth_topic=depth_topic, mask_topic=mask_topic, calibration_topic=calibration_topic)
        if not Path(bundle).is_dir():
            raise FuncGraspError(f"{bundle}: bundle folder not found (run `dvc repro` or pass --bundle)")
        logging.getLogger("fgcore").setLevel(logging.WARNING)
        result = fg_predict.GraspPredictor(fg_predict.Bundle(Path(bundle)), category, settings).predict_observation(obs, progress=True).result
        t = time.perf_counter()
        s = fg_predict.write_outputs(result, out, settings.predict, formats)
        s["timings_s"]["write"] = time.perf_counter() - t
        typer.echo(fg_predict.format_summary(s))
        typer.echo(f"wrote {Path(out) / 'grasps.parquet'}, scene.mcap, best.png, summary.json" + "".join(f", {predict_outputs.EXPORTS[f]}" for f in formats))
