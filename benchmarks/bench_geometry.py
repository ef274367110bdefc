"""Geometry benchmarks: training time of the default profile, inference time per view, metrics.

``python -m benchmarks.bench_geometry [--categories mug,bowl,bottle] [--objects 24] [--reuse]``
writes benchmarks/results/geometry.json and (when ../shared/data/acronym exists)
benchmarks/results/geometry_real.json.

1. ``training``: with the pipeline's models (artifacts/train_pose, artifacts/train_completion)
   the stages' own measured ``train_seconds`` + ``data_seconds``; without them (or with
   ``--procedural``) the default params.yaml profile is trained here on procedural objects of
   the dataset engineer's generator (``--objects`` per category, 1 in 6 held out) with views
   rendered here, wall and process CPU seconds. Target: both trainings <= 10 min.
2. ``inference``: per test view, pose + TSDF + completion + MISE mesh + confidence
   (``infer_view``), wall and CPU seconds, mean and max. Target: <= 0.5 s on 2 cores.
3. ``metrics``: infer_geometry's metrics on those test views (estimated and true pose).
4. ``geometry_real.json``: the same models on renders of the real ACRONYM meshes (``real_check``).

``--reuse`` keeps trained models in /tmp/funcgrasp_bench_geometry between runs.
"""

from __future__ import annotations

import argparse
import json
import logging
import resource
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "geometry.json"
OUT_REAL = ROOT / "benchmarks" / "results" / "geometry_real.json"
CACHE = Path(tempfile.gettempdir()) / "funcgrasp_bench_geometry"


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _objects(category: str, n: int, seed: int):
    from fgcore.dataset.procedural import generate
    from fgcore.geometry.data import make_record

    rng = np.random.default_rng([seed, sum(map(ord, category))])
    objs = [make_record(f"{category}_{i:03d}", generate(category, rng).mesh) for i in range(n)]
    n_test = max(1, n // 6)
    return objs[:-n_test], objs[-n_test:]


def bench_category(category: str, n_objects: int, reuse: bool, acronym: Path | None, procedural: bool = False,
                   max_views: int = 0, metrics: bool = True) -> tuple[dict, dict | None]:
    import torch

    from fgcore.config import load_stage, stage_seed
    from fgcore.geometry import data as gdata
    from fgcore.geometry.config import InferGeometryConfig, TrainCompletionConfig, TrainPoseConfig
    from fgcore.geometry.infer import infer_view, run_infer_geometry
    from fgcore.geometry.real import real_check
    from fgcore.geometry.train import load_completion_model, load_pose_model, run_train_completion, run_train_pose

    base, pcfg = load_stage(ROOT / "params.yaml", "train_pose", TrainPoseConfig)
    _, ccfg = load_stage(ROOT / "params.yaml", "train_completion", TrainCompletionConfig)
    _, icfg = load_stage(ROOT / "params.yaml", "infer_geometry", InferGeometryConfig)
    torch.set_num_threads(base.threads)
    art = ROOT / "artifacts"
    staged = all((art / st / category / "model.pt").exists() for st in ("train_pose", "train_completion"))
    if staged and not procedural:
        # the pipeline's models: training times are the stages' own measurements (metrics.json)
        d = art
        pose_path, comp_path = art / "train_pose" / category / "model.pt", art / "train_completion" / category / "model.pt"
        te = gdata.load_objects(art / "augment" / "objects.parquet", category, "test", ROOT)
        views_path = art / "render" / "views.mcap"
        res = {"category": category, "source": "pipeline artifacts (augment, render, train_pose, train_completion)",
               "n_test_objects": len(te)}
        for st in ("train_pose", "train_completion"):
            m = json.loads((art / st / f"{category}.metrics.json").read_text())
            res[st] = {"wall_s": m["train_seconds"] + m["data_seconds"], "train_s": m["train_seconds"], "data_s": m["data_seconds"],
                       "cpu_s": None, "metrics": m}
    else:
        tr, te = _objects(category, n_objects, base.seed)
        views_path = None
        d = CACHE / category
        (d / "pose").mkdir(parents=True, exist_ok=True)
        (d / "completion").mkdir(parents=True, exist_ok=True)
        pose_path, comp_path = d / "pose" / "model.pt", d / "completion" / "model.pt"
        res = {"category": category, "source": "procedural objects, views rendered here", "n_train_objects": len(tr),
               "n_test_objects": len(te)}
        if not (reuse and pose_path.exists()):
            w, c = time.perf_counter(), _cpu()
            mp = run_train_pose(base, pcfg, category, None, None, d / "pose", tr, te)
            res["train_pose"] = {"wall_s": time.perf_counter() - w, "cpu_s": _cpu() - c, "metrics": mp}
            (d / "pose_result.json").write_text(json.dumps(res["train_pose"]))
        else:
            res["train_pose"] = json.loads((d / "pose_result.json").read_text())
        if not (reuse and comp_path.exists()):
            w, c = time.perf_counter(), _cpu()
            mc = run_train_completion(base, ccfg, category, None, None, pose_path, d / "completion", tr, te)
            res["train_completion"] = {"wall_s": time.perf_counter() - w, "cpu_s": _cpu() - c, "metrics": mc}
            (d / "completion_result.json").write_text(json.dumps(res["train_completion"]))
        else:
            res["train_completion"] = json.loads((d / "completion_result.json").read_text())
    pose_model, pblob = load_pose_model(pose_path)
    comp_model, cblob = load_completion_model(comp_path)
    n_points, R, trunc = int(pblob["config"]["n_points"]), int(cblob["config"]["resolution"]), float(cblob["config"]["trunc_voxels"])
    views, _ = gdata.view_set(te, views_path, category, "test", ccfg.synth, stage_seed(base, "geometry_views", category) + 1)
    views = views[:max_views] if max_views else views
    walls, cpus = [], []
    infer_view(views[0], pose_model, comp_model, icfg, R, trunc, n_points)  # warm-up (lazy init), not timed
    for v in views:
        w, c = time.perf_counter(), _cpu()
        infer_view(v, pose_model, comp_model, icfg, R, trunc, n_points)
        walls.append(time.perf_counter() - w)
        cpus.append(_cpu() - c)
    res["inference"] = {"n_views": len(views), "wall_s_mean": float(np.mean(walls)), "wall_s_max": float(np.max(walls)),
                        "cpu_s_mean": float(np.mean(cpus)), "threads": base.threads}
    with tempfile.TemporaryDirectory() as tmp:
        if metrics:
            res["metrics"] = run_infer_geometry(views, {o.object_id: o.mesh for o in te}, pose_model, comp_model, icfg,
                                                category, Path(tmp), R, trunc, n_points)
        real = None
        if acronym is not None:
            real = real_check(acronym, category, pose_model, comp_model, icfg, ccfg.synth, Path(tmp) / "real", R, trunc, n_points,
                              n_views=4, seed=stage_seed(base, "geometry_real", category))
    return res, real


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--categories", default="mug,bowl,bottle")
    ap.add_argument("--objects", type=int, default=24)
    ap.add_argument("--reuse", action="store_true")
    ap.add_argument("--procedural", action="store_true", help="train here on procedural objects even if artifacts exist")
    ap.add_argument("--max-views", type=int, default=0, help="cap on timed test views (0 = all)")
    ap.add_argument("--no-metrics", action="store_true", help="skip the metrics pass (infer_geometry reports them)")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    acronym = ROOT.parent / "shared" / "data" / "acronym"
    acronym = acronym if (acronym / "grasps").is_dir() else None
    out = json.loads(OUT.read_text()) if OUT.exists() else {}
    out_real = json.loads(OUT_REAL.read_text()) if OUT_REAL.exists() else {}
    from fgcore.artifacts import write_json

    for cat in args.categories.split(","):
        res, real = bench_category(cat, args.objects, args.reuse, acronym, args.procedural, args.max_views, not args.no_metrics)
        out[cat] = res
        t = res["train_pose"]["wall_s"] + res["train_completion"]["wall_s"]
        out[cat]["training_wall_s_total"] = t
        write_json(out, OUT)
        if real is not None:
            out_real[cat] = real
            write_json(out_real, OUT_REAL)
        print(f"{cat}: train wall {t:.0f} s; infer {res['inference']['wall_s_mean']:.3f} s/view wall, "
              f"{res['inference']['cpu_s_mean']:.3f} cpu; {json.dumps(res.get('metrics', {}).get('estimated_pose'))}", flush=True)


if __name__ == "__main__":
    main()
