"""Primitives benchmarks: per-object segmentation + Mean Shift time, and the cost of fitting/training.

``python -m benchmarks.bench_primitives [--category mug] [--repeats 10] [--skip-steps] [--model PATH]`` writes
benchmarks/results/primitives.json:

1. ``primitive_centres``: seconds per object of ``fgcore.primitives.infer.primitive_centres`` on
   2,048 surface points of a test mesh (median / max over repeats, torch threads = base.threads),
   split into the network and Mean Shift; target <= 0.3 s on 2 cores. Uses the trained model
   artifacts/train_segmentation/<category>/model.pt when present (else an untrained net of the
   same default architecture: the same cost) and records which.
2. ``mean_shift_engines``: the numpy engine vs scikit-learn's MeanShift per label on the same
   labels (same centres; the speed-up is why the numpy engine is the default).
3. ``steps``: seconds (wall and CPU) per optimiser step of the decoder fit, the frozen-decoder test
   fit (batch = the category's test shapes) and the segmentation net at the default params, and
   the projected stage compute = steps x time per step. The measured whole-stage times are in
   docs/primitives.md (``/usr/bin/time funcgrasp ...``).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

from fgcore.geometry.sampling import sample_surface

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "primitives.json"


def _timed(fn, repeats):
    wall, cpu = [], []
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    return {"median_s": float(np.median(wall)), "max_s": float(np.max(wall)), "cpu_median_s": float(np.median(cpu))}


def _test_points(category: str, n: int, seed: int) -> tuple[np.ndarray, str]:
    objects = ROOT / "artifacts" / "augment" / "objects.parquet"
    if objects.is_file():
        from fgcore.dataset.objects import accepted, load_mesh, read_objects

        rows = accepted(read_objects(objects), category, "test") or accepted(read_objects(objects), category)
        mesh = load_mesh(rows[0], ROOT)
        name = rows[0]["object_id"]
    else:  # a procedural stand-in: a cylinder
        import trimesh

        mesh, name = trimesh.creation.cylinder(radius=0.04, height=0.1), "cylinder"
    pts, _ = sample_surface(mesh, n, seed)
    return pts, name


def bench_centres(category: str, repeats: int, threads: int, model_path: str = "") -> dict:
    import torch

    from fgcore.config import load_stage
    from fgcore.primitives.config import TrainSegmentationConfig
    from fgcore.primitives.infer import label_mean_shift, primitive_centres
    from fgcore.primitives.segnet import SegNetSpec, build_segnet, load_segnet, predict_labels

    torch.set_num_threads(threads)
    _, cfg = load_stage(ROOT / "params.yaml", "train_segmentation", TrainSegmentationConfig)
    path = Path(model_path) if model_path else ROOT / "artifacts" / "train_segmentation" / category / "model.pt"
    if path.is_file():
        model, source = load_segnet(path), str(path)
    else:
        spec = SegNetSpec(width=cfg.width, k=cfg.k, n_points=cfg.n_points, bandwidth=cfg.bandwidth)
        model, source = build_segnet(spec, 0).eval(), "untrained net, default architecture"
    pts, name = _test_points(category, model.spec.n_points, 0)
    primitive_centres(model, pts)  # warm-up
    total = _timed(lambda: primitive_centres(model, pts), repeats)
    net = _timed(lambda: predict_labels(model, pts), repeats)
    labels = predict_labels(model, pts)
    scale = float(np.linalg.norm(pts.max(0) - pts.min(0)))
    bw = model.spec.bandwidth * scale
    ms = _timed(lambda: label_mean_shift(pts, labels, model.spec.n_labels, bw), repeats)
    sk = _timed(lambda: label_mean_shift(pts, labels, model.spec.n_labels, bw, engine="sklearn"), 1)
    a, _ = label_mean_shift(pts, labels, model.spec.n_labels, bw)
    b, _ = label_mean_shift(pts, labels, model.spec.n_labels, bw, engine="sklearn")
    return {
        "primitive_centres": {"object": name, "points": len(pts), "model": source, "threads": threads, **total,
                              "target_s": 0.3, "meets_target": total["median_s"] <= 0.3},
        "segnet_forward": net,
        "mean_shift_engines": {
            "labels_present": int(len(np.unique(labels))),
            "numpy": ms,
            "sklearn": sk,
            "max_centre_difference_m": float(np.nanmax(np.abs(a - b))) if np.isfinite(a).any() else None,
        },
    }


def bench_steps(category: str, threads: int) -> dict:
    import torch

    from fgcore.config import load_stage
    from fgcore.primitives import model as M
    from fgcore.primitives.config import FitPrimitivesConfig, TrainSegmentationConfig
    from fgcore.primitives.sdf import sample_sdf
    from fgcore.primitives.segnet import LabelledCloud, SegNetSpec, train_segnet

    torch.set_num_threads(threads)
    _, fit = load_stage(ROOT / "params.yaml", "fit_primitives", FitPrimitivesConfig)
    _, seg = load_stage(ROOT / "params.yaml", "train_segmentation", TrainSegmentationConfig)
    import trimesh
    from dataclasses import replace

    mesh = trimesh.creation.cylinder(radius=0.04, height=0.1)
    samples = [sample_sdf(mesh, np.random.default_rng(i), fit.n_near, fit.n_uniform) for i in range(fit.shapes_per_batch)]
    n_test = 18
    out = {}
    k = 20
    t, c = time.perf_counter(), time.process_time()
    dec, _, _ = M.fit_autodecoder(samples, replace(fit, iterations=k), 0)
    out["decoder_step"] = {"wall_s": (time.perf_counter() - t) / k, "cpu_s": (time.process_time() - c) / k}
    test = (samples * ((n_test // len(samples)) + 1))[:n_test]
    t, c = time.perf_counter(), time.process_time()
    M.fit_latents(dec, test, replace(fit, test_iterations=k), 0)
    out["test_fit_step"] = {"wall_s": (time.perf_counter() - t) / k, "cpu_s": (time.process_time() - c) / k, "test_shapes": n_test}
    pts, _ = sample_surface(mesh, 4096, 0, np.float32)
    clouds = [LabelledCloud("c", pts, np.random.default_rng(0).integers(0, 256, 4096))]
    spec = SegNetSpec(width=seg.width, k=seg.k, n_points=seg.n_points, bandwidth=seg.bandwidth)
    k = 5
    t, c = time.perf_counter(), time.process_time()
    train_segnet(clouds, spec, k, seg.batch_size, seg.lr, seg.noise, 0)
    out["segnet_step"] = {"wall_s": (time.perf_counter() - t) / k, "cpu_s": (time.process_time() - c) / k, "batch": seg.batch_size}
    out["projected_fit_compute_s"] = fit.iterations * out["decoder_step"]["wall_s"] + fit.test_iterations * out["test_fit_step"]["wall_s"]
    out["projected_train_compute_s"] = seg.iterations * out["segnet_step"]["wall_s"]
    out["iterations"] = {"fit": fit.iterations, "test_fit": fit.test_iterations, "segmentation": seg.iterations}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--category", default="mug")
    ap.add_argument("--repeats", type=int, default=10)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--skip-steps", action="store_true", help="only time primitive_centres (keeps earlier step timings)")
    ap.add_argument("--model", default="", help="segmentation model.pt to time (default: the category's artifact)")
    args = ap.parse_args()
    result = {
        "category": args.category,
        "cpu_count": os.cpu_count(),
        "load_average_1min": os.getloadavg()[0],
        **bench_centres(args.category, args.repeats, args.threads, args.model),
    }
    if args.skip_steps and OUT.is_file():
        result["steps"] = json.loads(OUT.read_text()).get("steps")
    else:
        result["steps"] = bench_steps(args.category, args.threads)
    OUT.parent.mkdir(parents=True, exist_ok=True)
    from fgcore.artifacts import write_json

    write_json(result, OUT)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
