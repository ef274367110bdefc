"""Predict benchmark: one frame end to end, simulator filtering included, per-step breakdown.

``python -m benchmarks.bench_predict [--bundle artifacts] [--params params.yaml] [--categories mug,bowl,bottle] [--repeats 2]``
writes benchmarks/results/predict.json.

For each category with a complete bundle (``fgcore.predict.Bundle``: by default the artifacts/
of a ``dvc repro`` run), a demo observation (``fgcore.predict_demo``: an unseen procedural object
on a table, ray cast, no mask and no camera pose given, so segmentation and the table fit run
too) goes through ``fgcore.predict.predict`` ``--repeats`` times in one process:

- ``cold``: the first call, including loading the networks and preparing the source (dense
  inference of the source NSGF and its primitive centres), which a long-running process does once;
- ``warm``: later calls on new frames (the object turned), the per-frame cost (observation, pose + completion, mesh, primitives,
  transfer, simulator filtering, fine-tuning, dense inference, table check), plus the output
  writing (grasps.parquet, scene.mcap, best.png) timed separately.

Target: a frame <= 3 s on 2 CPU cores in a warm process (the performance issue; 15 s until 17 Dec 2026,
which ``predict_17dec_c*.json`` and earlier results were checked against), writing included. Wall and process CPU seconds
(children included: the simulator runs in worker processes) and the machine's load average are
recorded, because the shared machine's load changes the wall times a lot. Also recorded: whether
the best grasp holds in the simulator on the true mesh.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import platform
import resource
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "predict.json"
TARGET_S = 3.0


def _cpu() -> float:
    s, c = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return s.ru_utime + s.ru_stime + c.ru_utime + c.ru_stime


def bench_category(category: str, bundle, settings, repeats: int, work: Path) -> dict:
    """Timings of ``repeats`` predict calls on the category's demo frame."""
    from fgcore.config import rng as make_rng
    from fgcore.predict import Observation, predict, write_outputs
    from fgcore.predict_demo import demo_scene, write_demo
    from fgcore.sim import SerialRunner, run_trials
    from fgcore.transforms import invert

    runs = []
    for k in range(repeats):
        # a new frame each time (the object turned by 0.5 rad): the completed mesh, and so the
        # simulator's convex decomposition of it, is new each time as for a real camera
        scene = demo_scene(category, yaw=0.7 + 0.5 * k)
        files = write_demo(work / f"{category}_in{k}", scene)
        obs = Observation(depth=files["depth"], intrinsics=files["intrinsics"])
        w0, c0 = time.perf_counter(), _cpu()
        res = predict(obs, category, bundle, settings, make_rng(settings.base, "predict", category))
        t = time.perf_counter()
        write_outputs(res, work / f"{category}_out", settings.predict)
        steps = dict(res.timings)
        steps["write"] = time.perf_counter() - t
        runs.append({"wall_s": time.perf_counter() - w0, "cpu_s": _cpu() - c0, "steps_s": steps, "n_grasps": res.n_grasps,
                     "load_avg_1min": os.getloadavg()[0]})
    _, T_cam, w = res.poses()
    T_true_cam_obj = invert(scene.T_world_cam) @ scene.T_world_obj
    best = None
    if len(T_cam):
        r = run_trials(scene.mesh, invert(T_true_cam_obj) @ T_cam[:10], w[:10], settings.sim, SerialRunner(), progress=False)
        best = {"best_success": bool(r[0].success), "best_reason": r[0].reason, "top10_success_rate": float(np.mean([x.success for x in r]))}
    warm = runs[1:] or runs
    return {
        "cold": runs[0],
        "warm": warm,
        "warm_wall_s_mean": float(np.mean([r["wall_s"] for r in warm])),
        "meets_target_warm": bool(max(r["wall_s"] for r in warm) <= TARGET_S),
        "n_grasps": res.n_grasps,
        "stats": res.stats,
        "true_mesh_check": best,
    }


def main(argv: list[str] | None = None) -> dict:
    from fgcore.artifacts import write_json
    from fgcore.errors import FuncGraspError
    from fgcore.predict import Bundle, load_settings

    ap = argparse.ArgumentParser(description="funcgrasp predict: one frame end to end")
    ap.add_argument("--bundle", default=str(ROOT / "artifacts"))
    ap.add_argument("--params", default=str(ROOT / "params.yaml"))
    ap.add_argument("--categories", default="mug,bowl,bottle")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--out", default=str(OUT))
    a = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    settings = load_settings(a.params)
    bundle = Bundle(Path(a.bundle))
    result = {"target_s": TARGET_S, "bundle": str(a.bundle), "params": str(a.params), "threads": settings.base.threads,
              "cpu_count": os.cpu_count(), "machine": platform.machine(), "categories": {}, "skipped": {}}
    with tempfile.TemporaryDirectory(prefix="bench_predict_") as tmp:
        for c in a.categories.split(","):
            try:
                bundle.require(c)
            except FuncGraspError as exc:
                result["skipped"][c] = str(exc)
                continue
            result["categories"][c] = bench_category(c, bundle, settings, max(1, a.repeats), Path(tmp))
            print(c, json.dumps({k: v for k, v in result["categories"][c].items()
                                 if k in ("warm_wall_s_mean", "meets_target_warm", "n_grasps", "true_mesh_check")}))
    write_json(result, a.out)
    print(f"wrote {a.out}")
    return result


if __name__ == "__main__":
    main()
