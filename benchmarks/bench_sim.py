"""Simulator benchmarks: trials/s on a decomposed mug and the time to label 2,000 grasps.

Run: ``nice .venv/bin/python -m benchmarks.bench_sim [--trials 400] [--label 2000]``; writes
benchmarks/results/sim.json. Reports wall-clock rates and CPU seconds per trial (this process
plus its worker processes), and the 1-minute load average, because the machine is shared.
"""

from __future__ import annotations

import argparse
import os
import resource
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _cpu() -> float:
    s, c = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return s.ru_utime + s.ru_stime + c.ru_utime + c.ru_stime


def _mug():
    """(name, mesh, poses or None): the ACRONYM mug with its grasps if present, else the first
    procedural train mug of artifacts/augment."""
    from fgcore.acronym import load_acronym_mesh, read_acronym

    h5 = ROOT.parent / "shared" / "data" / "acronym" / "grasps" / "Mug_10f6e09036350e92b3f21f1137c3c347_0.0002682457830986903.h5"
    if h5.is_file():
        return "acronym Mug_10f6e090", load_acronym_mesh(h5), read_acronym(h5).transforms
    from fgcore.dataset.objects import accepted, load_mesh, read_objects

    row = accepted(read_objects(ROOT / "artifacts/augment/objects.parquet"), "mug", "train")[0]
    return row["object_id"], load_mesh(row, root=ROOT), None


def bench_trials(n: int, processes: int) -> dict:
    from fgcore.labelling import sample_antipodal
    from fgcore.sim import LocalRunner, object_spec, run_trials, summarize

    name, mesh, T = _mug()
    cfg = _shipped_sim()
    spec = object_spec(mesh, cfg)  # decomposition cached outside the timing
    if T is None:
        T, _ = sample_antipodal(mesh, n, np.random.default_rng(0))
    T = T[:n]
    c0, t0 = _cpu(), time.perf_counter()
    res = run_trials(mesh, T, None, cfg, LocalRunner(processes), progress=False)
    wall, cpu = time.perf_counter() - t0, _cpu() - c0
    return {
        "object": name, "n_convex_parts": sum(1 for line in open(spec.decomposition) if line.startswith("o ")),
        "n_trials": len(T), "processes": processes, "seconds": wall, "trials_per_second": len(T) / wall,
        "cpu_seconds_per_trial": cpu / len(T), "trials_per_cpu_second": len(T) / cpu, **summarize(res),
    }


def bench_label(n: int, processes: int) -> dict:
    from fgcore.labelling import label_mesh
    from fgcore.sim import LocalRunner, object_spec
    from fgcore.dataset.objects import accepted, load_mesh, read_objects

    row = accepted(read_objects(ROOT / "artifacts/augment/objects.parquet"), "mug", "train")[0]
    mesh = load_mesh(row, root=ROOT)
    cfg = _shipped_sim()
    object_spec(mesh, cfg)
    c0, t0 = _cpu(), time.perf_counter()
    T, w, res, stats = label_mesh(mesh, n, np.random.default_rng(0), cfg, LocalRunner(processes), progress=False)
    wall, cpu = time.perf_counter() - t0, _cpu() - c0
    return {"object": row["object_id"], "n_grasps": len(res), "seconds": wall, "cpu_seconds": cpu,
            "success_rate": float(np.mean([r.success for r in res])), **stats}


def _shipped_sim():
    from fgcore.config import from_dict, load_params
    from fgcore.sim import SimConfig

    return from_dict(SimConfig, load_params(ROOT / "params.yaml").get("sim"), "sim")


def main() -> None:
    from fgcore.artifacts import write_json

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=400)
    ap.add_argument("--label", type=int, default=2000)
    ap.add_argument("--processes", type=int, default=2)
    args = ap.parse_args()
    out = {"load_average_1min_start": os.getloadavg()[0], "cpu_count": os.cpu_count()}
    out["trials"] = bench_trials(args.trials, args.processes)
    print("trials:", {k: out["trials"][k] for k in ("trials_per_second", "trials_per_cpu_second", "n_convex_parts")})
    if args.label > 0:
        out["label"] = bench_label(args.label, args.processes)
        print("label:", {k: out["label"][k] for k in ("n_grasps", "seconds", "cpu_seconds", "success_rate")})
    out["load_average_1min_end"] = os.getloadavg()[0]
    write_json(out, ROOT / "benchmarks" / "results" / "sim.json")


if __name__ == "__main__":
    main()
