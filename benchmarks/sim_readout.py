"""Diagnostic: how much of FleX's label our simulator's trial outcome carries (a learned readout).

Any success test on our trials (a width bound, a motion bound, "still touching both fingers") is
a function of what a trial records. This fits the best such function we can find, a
gradient-boosted classifier (scikit-learn ``HistGradientBoostingClassifier``, fixed seed), on the
tuning objects and scores it on the validation objects, for three sets of per-grasp features:

- ``sim``: our trial's outcome: its verdict (one-hot of ``REASONS``), the opening after closing,
  the tip margin, the object's motion while closing and while shaking;
- ``geometry``: the grasp against the object, no simulation: the object's centre of mass in the
  gripper frame, the signed distance of the grasp centre to the mesh, the closing and approach
  axes against the object's long axis (|cos|), the sorted extents, ACRONYM's mass, the category;
- ``sim+geometry``: both.

It also reports the simplest rule, "held and opening after closing below w", with w chosen on
the tuning objects. Reading: if even the readout of ``sim`` stays far below the targets on the
validation objects, no success test on our trials can reach them; the trials themselves (the
physics of closing and shaking) have to change. The readout is a measurement, never a verdict the
pipeline uses: it is trained on FleX labels that a fresh clone does not have.

Both splits come from ``python -m fgcore.sim.calibrate --dump`` (``params/sim_split.yaml``)::

    .venv/bin/python -m fgcore.sim.calibrate --split tune --n-per-object 600 --seed 1 --dump /tmp/dump_tune --out /tmp/t.json
    .venv/bin/python -m fgcore.sim.calibrate --split val --n-per-object 2000 --dump /tmp/dump_val --out /tmp/v.json
    .venv/bin/python -m benchmarks.sim_readout --tune /tmp/dump_tune --val /tmp/dump_val
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from fgcore.artifacts import write_json

ROOT = Path(__file__).resolve().parents[1]
CATEGORIES = ("bottle", "bowl", "mug")
SIM_FEATURES = ("width", "tip_margin", "closing_motion", "shaking_motion")
WIDTH_BOUNDS = tuple(np.round(np.arange(0.040, 0.0801, 0.005), 3))
"""Opening-after-closing bounds (m) tried for the rule "held and width below w"."""


def grasp_geometry(mesh, T_obj_gripper: np.ndarray, contact_depth: float) -> dict[str, np.ndarray]:
    """Per-grasp features of (K, 4, 4) gripper poses in the object frame against ``mesh``
    (trimesh, object frame, m), without simulating: ``com_x/y/z`` the centre of mass in the
    gripper frame (+z approach, fingers along +-x), ``sd_centre`` the signed distance of the grasp
    centre (``contact_depth`` along +z; positive inside), ``cos_closing_long`` and
    ``cos_approach_long`` the |cos| of the gripper's x and z axes with the object's long axis
    (least principal moment). Each value (K,)."""
    import trimesh

    R, t = T_obj_gripper[:, :3, :3], T_obj_gripper[:, :3, 3]
    centre = t + R[:, :, 2] * contact_depth
    com = np.einsum("kji,kj->ki", R, mesh.center_mass - t)  # R^T (com - t)
    long_axis = np.linalg.eigh(mesh.moment_inertia)[1][:, 0]
    return {
        "com_x": com[:, 0], "com_y": com[:, 1], "com_z": com[:, 2],
        "sd_centre": trimesh.proximity.signed_distance(mesh, centre),
        "cos_closing_long": np.abs(R[:, :, 0] @ long_axis),
        "cos_approach_long": np.abs(R[:, :, 2] @ long_axis),
    }


def object_rows(dump_file: Path, obj) -> dict[str, np.ndarray]:
    """The feature columns, labels and names of one ``calibrate --dump`` file of ``obj``
    (``CalibrationObject``): every column (K,) for the K dumped grasps, in the dump's order."""
    from fgcore.acronym import load_acronym_mesh, read_acronym
    from fgcore.gripper import CONTACT_DEPTH
    from fgcore.sim.world import REASONS

    d = np.load(dump_file, allow_pickle=True)
    g, mesh = read_acronym(obj.path), load_acronym_mesh(obj.path)
    idx = np.asarray(d["index"], int)
    k = len(idx)
    cols = {f: np.asarray(d[f], np.float64) for f in SIM_FEATURES}
    reason = np.asarray(d["reason"]).astype(str)
    cols.update({f"reason_{r}": (reason == r).astype(np.float64) for r in REASONS})
    cols.update(grasp_geometry(mesh, g.transforms[idx], CONTACT_DEPTH))
    for i, e in enumerate(np.sort(mesh.extents)):
        cols[f"extent_{i}"] = np.full(k, e)
    cols["mass"] = np.full(k, g.mass)
    cols.update({f"category_{c}": np.full(k, float(obj.category == c)) for c in CATEGORIES})
    cols["sim"] = np.asarray(d["sim"], bool)
    cols["flex"] = np.asarray(d["flex"], bool)
    cols["object"] = np.full(k, obj.name)
    cols["category"] = np.full(k, obj.category)
    return cols


def load(dump: Path, objects) -> dict[str, np.ndarray]:
    """``object_rows`` of every ``<name>.npz`` in ``dump`` concatenated; an empty folder or a file
    of an object not in ``objects`` is a one-line error."""
    by_name = {o.name: o for o in objects}
    files = sorted(Path(dump).glob("*.npz"))
    if not files:
        raise SystemExit(f"error: {dump}: no <object>.npz files (run fgcore.sim.calibrate --dump first)")
    parts = []
    for f in files:
        if f.stem not in by_name:
            raise SystemExit(f"error: {f}: not an object of this part of the split")
        parts.append(object_rows(f, by_name[f.stem]))
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def feature_sets(columns) -> dict[str, list[str]]:
    """The three feature sets (see the module docstring) among the column names."""
    sim = [c for c in columns if c in SIM_FEATURES or c.startswith("reason_")]
    geo = [c for c in columns if c.startswith(("com_", "extent_", "category_", "cos_")) or c in ("sd_centre", "mass")]
    return {"sim": sim, "geometry": geo, "sim+geometry": sim + geo}


def classifier(iterations: int = 200):
    """The readout: a fixed, seeded gradient-boosted tree classifier of ``iterations`` trees
    (missing values allowed)."""
    from sklearn.ensemble import HistGradientBoostingClassifier

    return HistGradientBoostingClassifier(max_iter=iterations, learning_rate=0.05, max_depth=4, early_stopping=False, random_state=0)


def matrix(rows: dict, names: list[str]) -> np.ndarray:
    """(K, F) float64 of the named columns (nan kept: the classifier handles missing values)."""
    return np.stack([rows[n] for n in names], axis=1)


def scores(pred: np.ndarray, rows: dict, seed: int = 0) -> dict:
    """Agreement of (K,) bool ``pred`` with FleX, overall (kappa interval by object bootstrap) and
    per category."""
    from fgcore.sim.calibrate import pooled

    def group(m):
        objs = sorted(set(rows["object"][m]))
        r = pooled([(pred[m & (rows["object"] == o)], rows["flex"][m & (rows["object"] == o)]) for o in objs], seed)
        return {k: r[k] for k in ("n", "accuracy", "accuracy_ci95", "kappa", "kappa_ci95", "precision", "recall", "sim_success_rate")}

    out = {"overall": group(np.ones(len(pred), bool))}
    out.update({c: group(rows["category"] == c) for c in sorted(set(rows["category"]))})
    return out


def grouped_cv(rows: dict, names: list[str], folds: int = 5, iterations: int = 200) -> np.ndarray:
    """(K,) bool out-of-fold predictions of the readout, folds by object (no object in its own
    training folds)."""
    from sklearn.model_selection import GroupKFold

    X, y = matrix(rows, names), rows["flex"]
    pred = np.zeros(len(y), bool)
    for tr, te in GroupKFold(folds).split(X, y, rows["object"]):
        pred[te] = classifier(iterations).fit(X[tr], y[tr]).predict(X[te])
    return pred


def best_width_rule(rows: dict) -> tuple[float, dict[str, float]]:
    """The bound w of ``WIDTH_BOUNDS`` (or none, inf) whose rule "held and opening after closing
    < w" has the highest kappa on ``rows``; returns (w, {w: kappa})."""
    from fgcore.sim.calibrate import kappa

    width = np.nan_to_num(rows["width"], nan=np.inf)
    table = {float(w): kappa(rows["sim"] & (width < w), rows["flex"]) for w in (*WIDTH_BOUNDS, np.inf)}
    return max(table, key=lambda w: (table[w], -w)), table


def readout(tune: dict, val: dict, seed: int = 0, iterations: int = 200) -> dict:
    """Every figure of the report from the tuning rows and the validation rows (column dicts of
    ``load``); ``iterations``: trees per readout."""
    from sklearn.inspection import permutation_importance

    sets = feature_sets([k for k in tune if k not in ("sim", "flex", "object", "category")])
    w, table = best_width_rule(tune)
    width = np.nan_to_num(val["width"], nan=np.inf)
    out: dict = {
        "tune": {"n": int(len(tune["flex"])), "objects": int(len(set(tune["object"])))},
        "val": {"n": int(len(val["flex"])), "objects": int(len(set(val["object"])))},
        "simulator_verdict": {"tune": scores(tune["sim"], tune, seed), "val": scores(val["sim"], val, seed)},
        "width_rule": {"chosen_on_tune_m": w, "tune_kappa_by_bound": {str(k): round(v, 4) for k, v in table.items()},
                       "val": scores(val["sim"] & (width < w), val, seed)},
        "readout": {},
    }
    for name, cols in sets.items():
        model = classifier(iterations).fit(matrix(tune, cols), tune["flex"])
        Xv = matrix(val, cols)
        entry = {"features": cols, "tune_grouped_cv": scores(grouped_cv(tune, cols, iterations=iterations), tune, seed),
                 "val": scores(model.predict(Xv), val, seed)}
        imp = permutation_importance(model, Xv, val["flex"], scoring="accuracy", n_repeats=3, random_state=seed)
        order = np.argsort(-imp.importances_mean)
        entry["val_permutation_importance"] = [[cols[i], round(float(imp.importances_mean[i]), 4)] for i in order[:10]]  # ranked
        out["readout"][name] = entry
    return out


def _line(label: str, s: dict) -> str:
    o = s["overall"]
    cats = "  ".join(f"{c} {s[c]['accuracy']:.3f}/{s[c]['kappa']:.2f}" for c in CATEGORIES if c in s)
    lo, hi = o["kappa_ci95"]
    return f"{label:34s} acc {o['accuracy']:.3f} kappa {o['kappa']:.3f} [{lo:.2f}, {hi:.2f}]  ({cats})"


def main(argv: list[str] | None = None) -> dict:
    from fgcore.sim.calibrate import DATA_ROOTS, find_objects, load_split, select

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tune", required=True, help="calibrate --dump folder of the tuning objects")
    ap.add_argument("--val", required=True, help="calibrate --dump folder of the validation objects")
    ap.add_argument("--roots", nargs="*", default=[str(r) for r in DATA_ROOTS], help="ACRONYM dataset folders")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "sim_readout.json"))
    a = ap.parse_args(argv)
    for flag, p in (("--tune", a.tune), ("--val", a.val)):
        if not Path(p).is_dir():
            raise SystemExit(f"error: {flag} {p}: no such folder")
    objects, split = find_objects([Path(r) for r in a.roots]), load_split()
    tune, val = load(Path(a.tune), select(objects, split, "tune")), load(Path(a.val), select(objects, split, "val"))
    t0 = time.perf_counter()
    report = {"benchmark": "sim_readout", "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
              "tune_dump": str(a.tune), "val_dump": str(a.val), **readout(tune, val)}
    report["seconds"] = round(time.perf_counter() - t0, 1)
    print(_line("simulator verdict, val", report["simulator_verdict"]["val"]))
    print(_line(f"held and width < {report['width_rule']['chosen_on_tune_m']} m, val", report["width_rule"]["val"]))
    for name, e in report["readout"].items():
        print(_line(f"readout of {name}, tune CV", e["tune_grouped_cv"]))
        print(_line(f"readout of {name}, val", e["val"]))
    write_json(report, a.out)
    print(f"wrote {a.out}")
    return report


if __name__ == "__main__":
    main()
