"""Render benchmarks: views per second at 640x480 and augment+render time of the default profile.

``python -m benchmarks.bench_render [--quick]`` writes benchmarks/results/render.json.

1. ``views_per_s``: single views (ray cast + noise + checks, the stage's per-view work) of the
   default RenderConfig at 640x480, on the augment stage's meshes when artifacts/augment exists
   (else trimesh primitives): wall-clock rate with 1 process and with the stage's 2 worker
   processes, and the CPU-time rate (views per CPU-second), which is what a free core gives when
   the machine is shared. Target: >= 50 views/s on 2 cores.
2. ``default_profile``: ``funcgrasp augment`` then ``funcgrasp render`` on params.yaml into a
   temporary folder, wall and CPU seconds each. Target: <= 180 s together. Skipped with --quick.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "render.json"


def _meshes(n: int):
    import trimesh

    from fgcore.dataset.objects import accepted, load_mesh, read_objects

    path = ROOT / "artifacts" / "augment" / "objects.parquet"
    if path.is_file():
        rows = accepted(read_objects(path))
        idx = np.linspace(0, len(rows) - 1, min(n, len(rows))).astype(int)
        return [load_mesh(rows[i], root=ROOT) for i in idx], "artifacts/augment meshes"
    return [trimesh.creation.cylinder(0.04, 0.1, sections=48), trimesh.creation.box((0.07, 0.07, 0.25)),
            trimesh.creation.icosphere(3, 0.06)], "trimesh primitives"


def _job(args):
    mesh, seed = args
    from fgcore.render.config import RenderConfig
    from fgcore.render.render import render_object_views

    return len(render_object_views(mesh, 4, RenderConfig(), np.random.default_rng(seed), object_id=f"bench{seed}", nthreads=1))


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def bench_views(n_objects: int) -> dict:
    import multiprocessing

    import open3d  # noqa: F401  (import before timing: ~2-6 s once per process)

    meshes, what = _meshes(n_objects)
    jobs = [(m, i) for i, m in enumerate(meshes)]
    _job(jobs[0])  # warm up
    t, c = time.perf_counter(), time.process_time()
    n1 = sum(_job(j) for j in jobs)
    wall1, cpu1 = time.perf_counter() - t, time.process_time() - c
    ctx = multiprocessing.get_context("fork")
    with ctx.Pool(2) as pool:
        pool.map(_job, jobs[:2])  # warm the workers
        t = time.perf_counter()
        n2 = sum(pool.map(_job, jobs, chunksize=1))
        wall2 = time.perf_counter() - t
    return {
        "meshes": what,
        "n_views": n1,
        "resolution": "640x480",
        "views_per_s_wall_1_process": n1 / wall1,
        "views_per_s_per_cpu_second": n1 / cpu1,
        "views_per_s_wall_2_processes": n2 / wall2,
        "load_average_1min": os.getloadavg()[0],
    }


def _timed(cmd: list[str]) -> dict:
    c0 = _children_cpu()
    t = time.perf_counter()
    subprocess.run(cmd, cwd=ROOT, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return {"wall_s": time.perf_counter() - t, "cpu_s": _children_cpu() - c0}


def bench_profile() -> dict:
    exe = str(Path(sys.executable).with_name("funcgrasp"))
    with tempfile.TemporaryDirectory(prefix="bench_render_") as tmp:
        aug = _timed([exe, "augment", "--out", f"{tmp}/augment"])
        ren = _timed([exe, "render", "--objects", f"{tmp}/augment/objects.parquet", "--out", f"{tmp}/render"])
        with open(f"{tmp}/render/metrics.json") as fh:
            n_views = json.load(fh)["n_views"]
        size = os.path.getsize(f"{tmp}/render/views.mcap")
    return {
        "augment": aug,
        "render": ren,
        "total_wall_s": aug["wall_s"] + ren["wall_s"],
        "total_cpu_s": aug["cpu_s"] + ren["cpu_s"],
        "n_views": n_views,
        "views_mcap_mb": size / 1e6,
        "load_average_1min": os.getloadavg()[0],
        "target_total_s": 180,
    }


def main(argv: list[str] | None = None) -> dict:
    argv = sys.argv[1:] if argv is None else argv
    quick = "--quick" in argv
    result = {"views": bench_views(6 if quick else 24), "target_views_per_s": 50}
    if not quick:
        result["default_profile"] = bench_profile()
    from fgcore.artifacts import write_json

    write_json(result, OUT)
    print(json.dumps(result, indent=2))
    return result


if __name__ == "__main__":
    main()
