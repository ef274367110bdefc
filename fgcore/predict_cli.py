"""The ``funcgrasp predict`` command (not a DVC stage): grasps for a user's own depth frame or recording.

Thin: parse options, load settings, call ``fgcore.predict.predict``, write, print the summary.
Heavy imports happen inside ``main`` so ``funcgrasp --help`` stays fast.
"""

from __future__ import annotations

from typing import Optional

import typer


def main(
    category: str = typer.Option(..., help="object category (a name under params.yaml categories: mug, bowl, bottle by default)"),
    out: str = typer.Option(..., help="output folder (created or replaced atomically): grasps.parquet, scene.mcap, best.png, summary.json"),
    depth: Optional[str] = typer.Option(None, help="depth image: 16-bit PNG in millimetres or float .npy in metres (0/NaN = no return)"),
    intrinsics: Optional[str] = typer.Option(None, help="intrinsics JSON {fx, fy, cx, cy, width, height} (with --depth)"),
    mask: Optional[str] = typer.Option(None, help="instance mask PNG, non-zero = object (default: segment the object from the table)"),
    T_world_cam: Optional[str] = typer.Option(None, "--T-world-cam", help="camera pose as JSON 4x4 or .npy (default: the table plane from the depth)"),
    mcap: Optional[str] = typer.Option(None, help="an MCAP recording with depth/calibration (and mask) topics instead of --depth"),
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
) -> None:
    """Dense grasps for one RGB-D frame (files or an MCAP recording) of an unseen object of a known category."""
    import dataclasses
    import logging
    import time
    from pathlib import Path

    from fgcore.config import rng as make_rng
    from fgcore.errors import FuncGraspError
    from fgcore.predict import Bundle, Observation, check_out_dir, format_summary, load_settings, predict, write_outputs

    check_out_dir(out)
    if view_index < 0:
        raise FuncGraspError(f"--view-index: must be >= 0, got {view_index}")
    if params and not Path(params).is_file():
        if params != "params.yaml":
            raise FuncGraspError(f"{params}: params file not found")
        params = None  # outside a checkout: all defaults
    settings = load_settings(params)
    settings.base.category(category)  # an unknown name is a one-line error naming the registry
    if seed is not None:
        settings = dataclasses.replace(settings, base=dataclasses.replace(settings.base, seed=int(seed)))
    p = lambda s: Path(s) if s else None  # noqa: E731
    obs = Observation(depth=p(depth), intrinsics=p(intrinsics), mask=p(mask), T_world_cam=p(T_world_cam), mcap=p(mcap),
                      topic_prefix=topic_prefix, frame=frame, view_index=view_index, log_time_ns=log_time_ns,
                      depth_topic=depth_topic, mask_topic=mask_topic, calibration_topic=calibration_topic)
    if not Path(bundle).is_dir():
        raise FuncGraspError(f"{bundle}: bundle folder not found (run `dvc repro` or pass --bundle)")
    logging.getLogger("fgcore").setLevel(logging.WARNING)
    result = predict(obs, category, Bundle(Path(bundle)), settings, make_rng(settings.base, "predict", category), progress=True)
    t = time.perf_counter()
    s = write_outputs(result, out, settings.predict)
    s["timings_s"]["write"] = time.perf_counter() - t
    typer.echo(format_summary(s))
    typer.echo(f"wrote {Path(out) / 'grasps.parquet'}, scene.mcap, best.png, summary.json")
