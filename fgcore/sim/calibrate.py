"""Calibration of the simulator against ACRONYM's FleX labels (``object_in_gripper``).

Runs the ACRONYM-labelled grasps of every h5 file in a folder through ``run_trials`` with one
``SimConfig`` and reports, per object and overall: accuracy, precision and recall (positive =
success), both base rates, Cohen's kappa, the confusion counts, our failure reasons, and the
trial throughput. Run::

    nice .venv/bin/python -m fgcore.sim.calibrate --n-per-object 2000 \
        --out benchmarks/results/sim_calibration.json
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import time
from pathlib import Path

import numpy as np

from fgcore.acronym import load_acronym_mesh, read_acronym
from fgcore.errors import FuncGraspError
from fgcore.sim.config import SimConfig
from fgcore.sim.runner import LocalRunner, TrialRunner, object_spec, run_trials

log = logging.getLogger(__name__)


def agreement(sim: np.ndarray, ref: np.ndarray) -> dict:
    """Agreement of (N,) bool predictions ``sim`` with (N,) bool reference labels ``ref``.

    Returns accuracy, precision, recall (positive = success), base rates, Cohen's kappa and the
    confusion counts tp, fp, fn, tn.
    """
    sim, ref = np.asarray(sim, bool), np.asarray(ref, bool)
    n = len(sim)
    if n == 0:
        raise FuncGraspError("agreement: no grasps to compare")
    tp, fp = int((sim & ref).sum()), int((sim & ~ref).sum())
    fn, tn = int((~sim & ref).sum()), int((~sim & ~ref).sum())
    acc = (tp + tn) / n
    p_sim, p_ref = sim.mean(), ref.mean()
    pe = p_sim * p_ref + (1 - p_sim) * (1 - p_ref)
    kappa = (acc - pe) / (1 - pe) if pe < 1 else float("nan")
    return {
        "n": n,
        "accuracy": acc,
        "precision": tp / (tp + fp) if tp + fp else float("nan"),
        "recall": tp / (tp + fn) if tp + fn else float("nan"),
        "flex_success_rate": float(p_ref),
        "sim_success_rate": float(p_sim),
        "always_success_accuracy": float(p_ref),
        "kappa": float(kappa),
        "tp": tp, "fp": fp, "fn": fn, "tn": tn,
    }


def calibrate_file(h5_path: Path, config: SimConfig, runner: TrialRunner, n: int | None, seed: int = 0) -> dict:
    """Agreement and speed on one ACRONYM file (a seeded subset of ``n`` grasps, or all)."""
    from collections import Counter

    g = read_acronym(h5_path)
    mesh = load_acronym_mesh(h5_path)
    idx = np.arange(len(g.transforms))
    if n is not None and n < len(idx):
        idx = np.sort(np.random.default_rng(seed).choice(idx, size=n, replace=False))
    object_spec(mesh, config)  # decompose (cached) outside the timing
    t0 = time.perf_counter()
    results = run_trials(mesh, g.transforms[idx], None, config, runner)
    dt = time.perf_counter() - t0
    sim = np.array([r.success for r in results])
    out = agreement(sim, g.success[idx])
    out.update(
        file=h5_path.name, seconds=dt, trials_per_second=len(idx) / dt,
        sim_reasons=dict(sorted(Counter(r.reason for r in results).items())),
    )
    return out


def calibrate(root: str | Path, config: SimConfig | None = None, runner: TrialRunner | None = None,
              n_per_object: int | None = None, seed: int = 0) -> dict:
    """Calibration report over every ``grasps/*.h5`` under ``root`` (see module docstring)."""
    config = config or SimConfig()
    runner = runner or LocalRunner(processes=2)
    files = sorted(Path(root).glob("grasps/*.h5"))
    if not files:
        raise FuncGraspError(f"{root}: no ACRONYM files under grasps/")
    per = {}
    sims, refs, secs = [], [], 0.0
    for f in files:
        r = calibrate_file(f, config, runner, n_per_object, seed)
        log.info("%s: accuracy %.3f kappa %.3f (%.1f trials/s)", f.name, r["accuracy"], r["kappa"], r["trials_per_second"])
        per[f.name.split("_")[0] + "_" + f.name.split("_")[1][:8]] = r
        sims.append(np.repeat([True, True, False, False], [r["tp"], r["fp"], r["fn"], r["tn"]]))
        refs.append(np.repeat([True, False, True, False], [r["tp"], r["fp"], r["fn"], r["tn"]]))
        secs += r["seconds"]
    overall = agreement(np.concatenate(sims), np.concatenate(refs))
    overall.update(seconds=secs, trials_per_second=overall["n"] / secs)
    return {
        "config": dataclasses.asdict(config),
        "processes": getattr(runner, "processes", 1),
        "n_per_object": n_per_object,
        "subset_seed": seed,
        "objects": per,
        "overall": overall,
    }


def main() -> None:
    """CLI: ``python -m fgcore.sim.calibrate [--root DIR] [--n-per-object N] [--out JSON] [--set key=value ...]``."""
    from fgcore.artifacts import write_json
    from fgcore.config import from_dict
    import yaml

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", default=str(Path(__file__).resolve().parents[2].parent / "shared" / "data" / "acronym"))
    ap.add_argument("--n-per-object", type=int, default=None)
    ap.add_argument("--processes", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0, help="seed of the grasp subsets (with --n-per-object)")
    ap.add_argument("--out", default=None)
    ap.add_argument("--set", nargs="*", default=[], help="SimConfig overrides key=value (YAML values)")
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
    overrides = {k: yaml.safe_load(v) for k, v in (s.split("=", 1) for s in args.set)}
    config = from_dict(SimConfig, overrides, "sim")
    report = calibrate(args.root, config, LocalRunner(args.processes), args.n_per_object, args.seed)
    for name, r in {**report["objects"], "overall": report["overall"]}.items():
        print(f"{name:20s} acc {r['accuracy']:.3f} prec {r['precision']:.3f} rec {r['recall']:.3f} "
              f"flex {r['flex_success_rate']:.3f} sim {r['sim_success_rate']:.3f} kappa {r['kappa']:.3f} "
              f"{r['trials_per_second']:.1f}/s {r.get('sim_reasons', '')}")
    if args.out:
        write_json(report, args.out)


if __name__ == "__main__":
    main()
