"""Benchmark: the transfer filter's convex decomposition of the completed meshes, speed against fidelity.

Runs the transfer stage of each category into a scratch folder (the workspace's upstream artifacts,
params.yaml) and records every simulator-filter call: the completed mesh and the moved grasps (which
do not depend on the filter's settings). Then, for each decomposition setting, decomposes every
completed mesh in an empty cache (timed: the cold cost a new target pays) and runs the same trials
on it. Verdicts are compared with a **fine** decomposition of the same completed mesh (0.05 / 32
parts, the evaluation's setting), the filter's best available answer on that shape. Writes JSON::

    nice .venv/bin/python -m benchmarks.filter_decomposition --out benchmarks/results/filter_decomposition.json

(about 25 min on 2 cores, most of it the fine decompositions.) Settings are
``threshold/max_hulls/faces/effort``; ``shipped`` is what params.yaml's ``transfer`` section gives.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import tempfile
import time
from pathlib import Path

import numpy as np

FINE = "0.05/32/0/standard"
OLD = "0.2/8/0/standard"
"""The filter's setting until 17 Dec 2026."""


def record_filter_calls(category: str, out_root: Path) -> list[dict]:
    """Run ``run_transfer`` for ``category`` into ``out_root`` and return one dict per filter call:
    the completed mesh ``V`` (N, 3), ``F`` (M, 3) and the moved poses ``T`` (K, 4, 4) (estimated
    canonical frame of the target)."""
    import fgcore.transfer.pipeline as pipeline
    from fgcore import gripper
    from fgcore.config import from_dict, load_params, load_stage
    from fgcore.sim.config import SimConfig
    from fgcore.transfer.run import TransferInputs, run_transfer

    calls = []
    original = pipeline._sim_filter

    def recording(mesh, moved, cfg, filter_config, runner, progress):
        calls.append(dict(V=np.asarray(mesh.vertices), F=np.asarray(mesh.faces), T=np.asarray(moved.T)))
        return original(mesh, moved, cfg, filter_config, runner, progress)

    base, cfg = load_stage("params.yaml", "transfer", pipeline.TransferConfig)
    gripper.activate(load_params("params.yaml").get("gripper"))
    sim = from_dict(SimConfig, load_params("params.yaml").get("sim"), "sim")
    pipeline._sim_filter = recording
    try:
        run_transfer(base, cfg, sim, category, TransferInputs.default(category, "artifacts"), out_root / category)
    finally:
        pipeline._sim_filter = original
    return calls


def setting_config(setting: str):
    """The filter's ``SimConfig`` for ``threshold/max_hulls/faces/effort`` (or ``shipped``)."""
    from fgcore.config import from_dict, load_params, load_stage
    from fgcore.sim.config import SimConfig
    from fgcore.transfer.pipeline import TransferConfig

    sim = from_dict(SimConfig, load_params("params.yaml").get("sim"), "sim")
    if setting == "shipped":
        _, cfg = load_stage("params.yaml", "transfer", TransferConfig)
        setting = f"{cfg.filter_decomposition_threshold}/{cfg.filter_max_hulls}/{cfg.filter_decomposition_faces}/{cfg.filter_decomposition_effort}"
    t, h, f, e = setting.split("/")
    return setting, dataclasses.replace(sim, decomposition_threshold=float(t), max_convex_hulls=int(h), decomposition_faces=int(f), decomposition_effort=e)


def run_setting(calls: list[dict], config, runner) -> tuple[list[np.ndarray], list[float], float]:
    """(verdicts per call, cold decomposition seconds per call, trial seconds) in an empty cache."""
    import trimesh

    from fgcore.sim import run_trials
    from fgcore.sim.decompose import decomposition

    oks, seconds, trial_s = [], [], 0.0
    previous = os.environ.get("FUNCGRASP_CACHE")
    with tempfile.TemporaryDirectory(prefix="fgc_filter_bench_") as cache:
        os.environ["FUNCGRASP_CACHE"] = cache
        try:
            for c in calls:
                mesh = trimesh.Trimesh(c["V"], c["F"], process=False)
                t = time.perf_counter()
                decomposition(mesh, config.decomposition_threshold, config.max_convex_hulls, faces=config.decomposition_faces,
                              effort=config.decomposition_effort)
                seconds.append(time.perf_counter() - t)
                t = time.perf_counter()
                oks.append(np.array([r.success for r in run_trials(mesh, c["T"], None, config, runner, progress=False)], dtype=bool))
                trial_s += time.perf_counter() - t
        finally:
            if previous is None:
                os.environ.pop("FUNCGRASP_CACHE", None)
            else:
                os.environ["FUNCGRASP_CACHE"] = previous
    return oks, seconds, trial_s


def main() -> None:
    from fgcore.artifacts import write_json
    from fgcore.sim import make_runner

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--categories", nargs="+", default=["mug", "bowl", "bottle"])
    ap.add_argument("--settings", nargs="+", default=[OLD, "shipped"], help="threshold/max_hulls/faces/effort or shipped")
    ap.add_argument("--no-fine", action="store_true", help="skip the fine reference (faster; no agreement with it)")
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    runner = make_runner(2)
    report = {"reference": FINE, "cpus": os.cpu_count(), "load_average_1min_at_start": os.getloadavg()[0],
              "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "categories": {}}
    with tempfile.TemporaryDirectory() as scratch:
        for category in args.categories:
            calls = record_filter_calls(category, Path(scratch))
            settings = dict(setting_config(s) for s in args.settings + ([] if args.no_fine else [FINE]))
            verdicts, rows = {}, {}
            for name, config in settings.items():
                oks, secs, trial_s = run_setting(calls, config, runner)
                verdicts[name] = np.concatenate(oks) if oks else np.zeros(0, bool)
                rows[name] = {"decomposition_s_mean": float(np.mean(secs)), "decomposition_s_max": float(np.max(secs)),
                              "trials_s_total": trial_s, "survivors": int(verdicts[name].sum())}
                print(category, name, rows[name], flush=True)
            for name, row in rows.items():
                if FINE in verdicts and name != FINE:
                    row["agreement_with_fine"] = float((verdicts[name] == verdicts[FINE]).mean())
                    print(category, name, "agreement with fine", round(row["agreement_with_fine"], 4), flush=True)
            report["categories"][category] = {"targets": len(calls), "trials": int(sum(len(c["T"]) for c in calls)), "settings": rows}
    if args.out:
        write_json(report, Path(args.out))


if __name__ == "__main__":
    main()
