"""Diagnostic: the object's motion in our simulator against FleX's recorded motion (ACRONYM).

ACRONYM's h5 files record, per grasp, how far the object moved during FleX's closing and shaking
(``grasps/qualities/flex/object_motion_during_{closing,shaking}_{linear,angular}``); our trials
record the same (``TrialResult.closing_motion`` / ``shaking_motion``, linear, m). Given a folder
of per-grasp verdicts from ``python -m fgcore.sim.calibrate --dump DIR``, this writes, per
category and overall:

- the medians of FleX's and our motion, split by FleX's label;
- the rank correlation (Spearman) of our closing motion with FleX's, grasp by grasp;
- among the grasps we hold, how well our shaking motion, our closing motion and the width after
  closing tell FleX's failures from its successes (ROC AUC; 0.5 = not at all), and the agreement
  (accuracy, kappa) of "we hold it and it moved less than t while shaking" for a few t;
- per category, the rank correlation of an object's FleX success rate with ACRONYM's mass.

Tuning objects only (the split of ``params/sim_split.yaml``), as every other choice about the
simulator::

    .venv/bin/python -m fgcore.sim.calibrate --split tune --n-per-object 100 --seed 1 --dump /tmp/dump --out /tmp/cal.json
    .venv/bin/python -m benchmarks.sim_motion --dump /tmp/dump --out benchmarks/results/sim_motion.json
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from fgcore.artifacts import write_json

ROOT = Path(__file__).resolve().parents[1]
FLEX = "grasps/qualities/flex/object_motion_during_"
THRESHOLDS = (0.005, 0.01, 0.02, 0.03)
"""Shaking-motion bounds (m) tried as an extra success test."""


def load_rows(dump: Path, objects) -> dict[str, np.ndarray]:
    """Per-grasp columns over every ``<name>.npz`` of ``dump`` whose object is in ``objects``
    (``fgcore.sim.calibrate.CalibrationObject``): category, object, our verdict, FleX's label, our
    width and motions, FleX's four motions. A dump file of an unknown object is a one-line error."""
    import h5py

    by_name = {o.name: o for o in objects}
    cols: dict[str, list] = {k: [] for k in ("category", "object", "sim", "flex", "width", "closing", "shaking",
                                              "flex_closing", "flex_shaking", "flex_closing_angular", "flex_shaking_angular")}
    files = sorted(dump.glob("*.npz"))
    if not files:
        raise SystemExit(f"error: --dump {dump}: no <object>.npz files (run fgcore.sim.calibrate --dump first)")
    for f in files:
        obj = by_name.get(f.stem)
        if obj is None:
            raise SystemExit(f"error: --dump {f}: not a tuning object under --roots (this diagnostic reads tuning objects only)")
        d = np.load(f, allow_pickle=True)
        idx = np.asarray(d["index"], int)
        with h5py.File(obj.path, "r") as h5:
            flex = {k: np.asarray(h5[FLEX + k][()], np.float64)[idx] for k in ("closing_linear", "shaking_linear", "closing_angular", "shaking_angular")}
        n = len(idx)
        cols["category"] += [obj.category] * n
        cols["object"] += [obj.name] * n
        cols["sim"] += list(np.asarray(d["sim"], bool))
        cols["flex"] += list(np.asarray(d["flex"], bool))
        cols["width"] += list(np.asarray(d["width"], np.float64))
        cols["closing"] += list(np.asarray(d["closing_motion"], np.float64))
        cols["shaking"] += list(np.asarray(d["shaking_motion"], np.float64))
        cols["flex_closing"] += list(flex["closing_linear"])
        cols["flex_shaking"] += list(flex["shaking_linear"])
        cols["flex_closing_angular"] += list(flex["closing_angular"])
        cols["flex_shaking_angular"] += list(flex["shaking_angular"])
    return {k: np.asarray(v) for k, v in cols.items()}


def _median(x: np.ndarray) -> float | None:
    x = x[np.isfinite(x)]
    return round(float(np.median(x)), 5) if len(x) else None


def auc(score: np.ndarray, positive: np.ndarray) -> float | None:
    """ROC AUC of ``score`` for the (K,) bool ``positive`` (non-finite scores dropped); None
    where one class is empty."""
    from sklearn.metrics import roc_auc_score

    ok = np.isfinite(score)
    if len(np.unique(positive[ok])) < 2:
        return None
    return round(float(roc_auc_score(positive[ok], score[ok])), 4)


def group_summary(r: dict[str, np.ndarray]) -> dict:
    """The figures of one group of rows (see the module docstring)."""
    from scipy.stats import spearmanr

    from fgcore.sim.calibrate import kappa

    sim, flex = r["sim"], r["flex"]
    out: dict = {"n": int(len(sim)), "flex_success": round(float(flex.mean()), 4), "sim_success": round(float(sim.mean()), 4),
                 "accuracy": round(float((sim == flex).mean()), 4), "kappa": round(kappa(sim, flex), 4), "median_motion": {}}
    for label, m in (("flex_success", flex), ("flex_failure", ~flex)):
        out["median_motion"][label] = {k: _median(r[k][m]) for k in ("flex_closing", "closing", "flex_shaking", "shaking",
                                                                     "flex_closing_angular", "flex_shaking_angular")}
    ok = np.isfinite(r["closing"]) & np.isfinite(r["flex_closing"])
    out["spearman_closing_ours_vs_flex"] = round(float(spearmanr(r["closing"][ok], r["flex_closing"][ok])[0]), 4) if ok.sum() > 2 else None
    out["auc_for_flex_failure_among_held"] = {k: auc(r[k][sim], ~flex[sim]) for k in ("shaking", "closing", "width")}
    out["held_and_shaking_below"] = {}
    for t in THRESHOLDS:
        pred = sim & (np.nan_to_num(r["shaking"], nan=np.inf) < t)
        out["held_and_shaking_below"][str(t)] = {"accuracy": round(float((pred == flex).mean()), 4), "kappa": round(kappa(pred, flex), 4),
                                                 "sim_success": round(float(pred.mean()), 4)}
    return out


def mass_correlation(objects, category: str) -> dict:
    """Spearman of the per-object FleX success rate (all labels) with ACRONYM's ``object/mass``."""
    import h5py
    from scipy.stats import spearmanr

    rows = []
    for o in objects:
        if o.category != category:
            continue
        with h5py.File(o.path, "r") as h5:
            rows.append((float(np.asarray(h5["object/mass"][()]).reshape(-1)[0]),
                         float(np.mean(np.asarray(h5["grasps/qualities/flex/object_in_gripper"][()]) > 0))))
    if len(rows) < 3:
        return {"objects": len(rows), "spearman": None}
    a = np.array(rows)
    return {"objects": len(rows), "spearman": round(float(spearmanr(a[:, 0], a[:, 1])[0]), 4),
            "mass_kg_range": [round(float(a[:, 0].min()), 4), round(float(a[:, 0].max()), 4)]}


def main(argv: list[str] | None = None) -> dict:
    from fgcore.sim.calibrate import DATA_ROOTS, find_objects, load_split, select

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dump", required=True, help="folder of fgcore.sim.calibrate --dump")
    ap.add_argument("--roots", nargs="*", default=[str(r) for r in DATA_ROOTS], help="ACRONYM dataset folders")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "sim_motion.json"))
    a = ap.parse_args(argv)
    dump = Path(a.dump)
    if not dump.is_dir():
        raise SystemExit(f"error: --dump {dump}: no such folder")
    objects = find_objects([Path(r) for r in a.roots])
    tune = select(objects, load_split(), "tune")
    r = load_rows(dump, tune)
    report: dict = {"benchmark": "sim_motion", "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "dump": str(dump),
                    "objects": int(len(set(r["object"]))), "groups": {}, "mass_vs_flex_success": {}}
    for cat in sorted(set(r["category"])):
        m = r["category"] == cat
        report["groups"][cat] = group_summary({k: v[m] for k, v in r.items()})
        report["mass_vs_flex_success"][cat] = mass_correlation(tune, cat)
    report["groups"]["overall"] = group_summary(r)
    for g, v in report["groups"].items():
        med = v["median_motion"]
        print(f"{g:8s} n {v['n']:5d} kappa {v['kappa']:.3f}  closing (m, median) FleX {med['flex_success']['flex_closing']} / "
              f"{med['flex_failure']['flex_closing']}, ours {med['flex_success']['closing']} / {med['flex_failure']['closing']} "
              f"(FleX success / failure); shaking FleX {med['flex_success']['flex_shaking']} / {med['flex_failure']['flex_shaking']}, "
              f"ours {med['flex_success']['shaking']} / {med['flex_failure']['shaking']}; AUC among held {v['auc_for_flex_failure_among_held']}")
    write_json(report, a.out)
    print(f"wrote {a.out}")
    return report


if __name__ == "__main__":
    main()
