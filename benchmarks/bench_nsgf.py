"""NSGF speed: inference on 5k surface points (target <= 50 ms on 2 CPU cores) and fitting one
source NSGF (target <= 60 s), with the default (paper) architecture and fit settings.

Run: ``.venv/bin/python -m benchmarks.bench_nsgf [--threads 1 2] [--repeats 20]``; writes
benchmarks/results/nsgf.json. The geometry is a voxelised procedural cylinder (GridField, 64^3,
16 zero feature channels: the same trilinear cost as a ShapeField); labels are synthetic side
grasps. The machine's load average is recorded: on a shared machine timings are inflated.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from pathlib import Path

import numpy as np
import torch


def _median_ms(fn, repeats: int) -> float:
    fn()  # warm-up
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        ts.append(1e3 * (time.perf_counter() - t))
    return statistics.median(ts)


def bench(threads: int, repeats: int, fit_iterations: int) -> dict:
    import trimesh

    from fgcore import gripper
    from fgcore.nsgf.fields import GridField
    from fgcore.nsgf.fit import FitConfig, fit_nsgf
    from fgcore.geometry.sampling import sample_surface
    from fgcore.nsgf.infer import InferConfig, gripper_collisions, infer_grasps
    from fgcore.nsgf.model import NSGFConfig, build_model, run_field
    from fgcore.nsgf.targets import TargetConfig, build_targets, object_scale
    from fgcore.nsgf.width import refine_width

    torch.set_num_threads(threads)
    mesh = trimesh.creation.cylinder(radius=0.03, height=0.12, sections=64)
    field = GridField.from_mesh(mesh, 64)
    model = build_model(NSGFConfig(), 0).eval()
    scale = object_scale(mesh)
    pts, nrm = sample_surface(mesh, 5000, np.random.default_rng(0), np.float32)
    p, n = torch.as_tensor(pts), torch.as_tensor(nrm)
    feats = field.features(p)
    out = {}

    def forward():
        with torch.no_grad():
            run_field(model, p, feats, scale, normals=n)

    def sample_features_forward():
        q, m = sample_surface(mesh, 5000, np.random.default_rng(1), np.float32)
        q, m = torch.as_tensor(q), torch.as_tensor(m)
        with torch.no_grad():
            run_field(model, q, field.features(q), scale, normals=m)

    out["forward_5k_ms"] = _median_ms(forward, repeats)
    out["sample_features_forward_5k_ms"] = _median_ms(sample_features_forward, repeats)

    # width search and collision check on 2000 grasps (about the share a fitted NSGF keeps)
    k = 2000
    th = np.random.default_rng(2).uniform(0, 2 * np.pi, k)
    b = torch.as_tensor(np.stack([np.cos(th), np.sin(th), 0 * th], 1), dtype=torch.float32)
    p0 = -0.03 * b
    out["width_search_2k_ms"] = _median_ms(lambda: refine_width(field.occupancy, p0, b, torch.full((k,), 0.04)), max(3, repeats // 4))
    a = np.stack([-np.sin(th), np.cos(th), 0 * th], 1)
    T = gripper.grasp_pose(p0.numpy(), a, b.numpy(), np.full(k, 0.06))
    cfg = InferConfig()
    bounds = mesh.bounds + np.array([[-0.01], [0.01]])
    out["collision_check_2k_ms"] = _median_ms(lambda: gripper_collisions(T, np.full(k, 0.06), field.occupancy, -0.06, cfg, bounds=bounds), max(3, repeats // 4))
    # as inference calls it: 4,800 grasps around a cylinder standing on the table (about half reach
    # below it), the surface-point test included (4,096 points)
    stand = trimesh.creation.cylinder(radius=0.035, height=0.16, sections=64)
    stand.apply_translation([0.0, 0.0, 0.08])
    sfield = GridField.from_mesh(stand, 64)
    rng = np.random.default_rng(4)
    sp, sn = sample_surface(stand, 4800, rng, np.float64)
    sb = -sn + 0.2 * rng.normal(size=sn.shape)
    sb /= np.linalg.norm(sb, axis=1, keepdims=True)
    Ts = gripper.grasp_pose(sp, rng.normal(size=(4800, 3)), sb, np.full(4800, 0.07))
    ws = rng.uniform(0.02, 0.08, 4800)
    surf, _ = sample_surface(stand, 4096, np.random.default_rng(5), np.float32)
    scfg = InferConfig(penetration_tolerance=-0.002)
    sbounds = stand.bounds + np.array([[-0.01], [0.01]])
    out["collision_check_table_surface_4800_ms"] = _median_ms(
        lambda: gripper_collisions(Ts, ws, sfield.occupancy, 0.0, scfg, bounds=sbounds, surface=surf), max(3, repeats // 4))
    out["infer_grasps_total_5k_ms_untrained"] = _median_ms(
        lambda: infer_grasps(model, mesh, field.features, field.occupancy, field.confidence, cfg, np.random.default_rng(3)), max(3, repeats // 4)
    )

    # fitting: the paper's 200 iterations x 2k points
    rng = np.random.default_rng(0)
    n_l = 1500
    th = rng.uniform(0, np.pi, n_l)
    z = rng.uniform(-0.048, 0.048, n_l)
    bl = np.stack([np.cos(th), np.sin(th), 0 * th], 1)
    al = np.stack([-np.sin(th), np.cos(th), 0 * th], 1)
    Tl = gripper.grasp_pose(np.stack([0 * th, 0 * th, z], 1) - 0.03 * bl, al, bl, np.full(n_l, 0.06))
    t = time.perf_counter()
    targets, _ = build_targets(mesh, Tl, np.full(n_l, 0.08), z < 0, TargetConfig(), rng)
    targets = targets.with_features(field.features)
    out["targets_s"] = time.perf_counter() - t
    fcfg = FitConfig(iterations=fit_iterations)
    m = build_model(NSGFConfig(), 0)
    t = time.perf_counter()
    fit_nsgf(m, targets, fcfg, np.random.default_rng(1), progress=False)
    out["fit_s"] = time.perf_counter() - t
    out["fit_iterations"] = fit_iterations
    out["fit_ms_per_iteration"] = 1e3 * out["fit_s"] / max(1, fit_iterations)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--fit-iterations", type=int, default=200)
    ap.add_argument("--out", default="benchmarks/results/nsgf.json")
    args = ap.parse_args()
    res = {
        "machine": {
            "cpu_count": os.cpu_count(),
            "processor": platform.processor() or platform.machine(),
            "loadavg_before": os.getloadavg(),
            "torch": torch.__version__,
        },
        "targets": {"forward_5k_ms": 50.0, "fit_s": 60.0},
        "results": {},
    }
    for th in args.threads:
        res["results"][f"threads_{th}"] = bench(th, args.repeats, args.fit_iterations)
    res["machine"]["loadavg_after"] = os.getloadavg()
    path = Path(args.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    from fgcore.artifacts import write_json

    write_json(res, path)
    print(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
