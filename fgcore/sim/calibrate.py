"""Calibration of the simulator against ACRONYM's FleX labels (``object_in_gripper``).

Runs the ACRONYM-labelled grasps of every object of a fixed tuning or validation split (the 49
objects of ``../shared/data/acronym`` and ``acronym_more``; the split is ``params/sim_split.yaml``,
see ``make_split``) through ``run_trials`` with one ``SimConfig`` and reports, per object, per
category and overall: accuracy (Wilson 95 % interval), precision and recall (positive = success),
both base rates, Cohen's kappa (bootstrap 95 % interval; over objects for the pooled figures),
the confusion counts, our failure reasons split by the FleX label, and the trial throughput.
``label_consistency`` measures how often FleX agrees with itself on near-identical grasps, the
ceiling of any simulator's agreement. Tune on ``--split tune``, report on ``--split val``::

    nice .venv/bin/python -m fgcore.sim.calibrate --split val --n-per-object 2000 \\
        --out benchmarks/results/sim_calibration.json
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import logging
import math
import sys
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from scipy.spatial import cKDTree
from tqdm import tqdm

from fgcore.acronym import load_acronym_mesh, read_acronym
from fgcore.artifacts import atomic_path, write_json
from fgcore.categories import BUILTIN, by_acronym_prefix
from fgcore.config import from_dict, load_params
from fgcore.errors import FuncGraspError
from fgcore.gripper import control_points
from fgcore.sim.config import SimConfig
from fgcore.sim.runner import TrialRunner, make_runner, object_spec, run_trials

log = logging.getLogger(__name__)

REPO = Path(__file__).resolve().parents[2]
DATA_ROOTS = (REPO.parent / "shared" / "data" / "acronym", REPO.parent / "shared" / "data" / "acronym_more")
"""The ACRONYM folders the calibration reads by default (never part of the repository)."""
SPLIT_PATH = REPO / "params" / "sim_split.yaml"
"""The fixed tuning / validation split of the calibration objects (written by ``make_split``)."""
CATEGORIES = by_acronym_prefix(BUILTIN)
"""ACRONYM file-name prefix -> our category name (the built-in registry's ``acronym_prefix``)."""


@dataclass(frozen=True)
class CalibrationObject:
    """One ACRONYM file: ``name`` ("Mug_10f6e090", prefix and 8 id characters), category, h5 path."""

    name: str
    category: str
    path: Path


def object_name(h5_path: str | Path) -> str:
    """``<Cat>_<first 8 characters of the ShapeNetSem id>`` of an ACRONYM file name."""
    cat, oid = Path(h5_path).name.split("_")[:2]
    return f"{cat}_{oid[:8]}"


def find_objects(roots=DATA_ROOTS) -> list[CalibrationObject]:
    """Every ``grasps/*.h5`` under the roots whose prefix is a known category, sorted by name."""
    out = {}
    for root in roots:
        for f in sorted(Path(root).glob("grasps/*.h5")):
            prefix = f.name.split("_")[0]
            if prefix in CATEGORIES:
                name = object_name(f)
                if name in out:
                    raise FuncGraspError(f"{f}: object {name} also in {out[name].path}")
                out[name] = CalibrationObject(name, CATEGORIES[prefix], f)
    return [out[k] for k in sorted(out)]


def make_split(objects: list[CalibrationObject], val_fraction: float = 1.0 / 3.0) -> dict[str, list[str]]:
    """The fixed split rule: per category, objects sorted by sha256 of their name; the first
    ceil(val_fraction * n) are validation, the rest tuning. Returns {"tune": [...], "val": [...]}
    (names sorted). Stratified by category and independent of the order of ``objects``."""
    split = {"tune": [], "val": []}
    for cat in sorted({o.category for o in objects}):
        names = sorted((o.name for o in objects if o.category == cat), key=lambda s: hashlib.sha256(s.encode()).hexdigest())
        k = math.ceil(val_fraction * len(names))
        split["val"] += names[:k]
        split["tune"] += names[k:]
    return {k: sorted(v) for k, v in split.items()}


def load_split(path: str | Path = SPLIT_PATH) -> dict[str, list[str]]:
    """Read the split file ({"tune": [names], "val": [names]}); a bad file is a one-line error."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as e:
        raise FuncGraspError(f"{path}: cannot read the calibration split ({e.__class__.__name__})") from None
    if not isinstance(data, dict) or set(data) != {"tune", "val"} or not all(isinstance(v, list) for v in data.values()):
        raise FuncGraspError(f"{path}: expected the keys 'tune' and 'val', each a list of object names")
    if set(data["tune"]) & set(data["val"]):
        raise FuncGraspError(f"{path}: objects in both tune and val: {sorted(set(data['tune']) & set(data['val']))}")
    return {k: [str(x) for x in v] for k, v in data.items()}


def select(objects: list[CalibrationObject], split: dict[str, list[str]], which: str) -> list[CalibrationObject]:
    """The objects of one part of the split ("tune", "val" or "all"); a missing object is an error."""
    if which == "all":
        return list(objects)
    if which not in split:
        raise FuncGraspError(f"--split: expected tune, val or all, got {which!r}")
    by_name = {o.name: o for o in objects}
    missing = [n for n in split[which] if n not in by_name]
    if missing:
        more = f" and {len(missing) - 3} more" if len(missing) > 3 else ""
        raise FuncGraspError(f"calibration split: objects {missing[:3]}{more} not found under the data roots")
    return [by_name[n] for n in split[which]]


# -- statistics -------------------------------------------------------------------------------
def kappa(sim: np.ndarray, ref: np.ndarray) -> float:
    """Cohen's kappa of two (N,) bool label vectors (nan when chance agreement is 1)."""
    sim, ref = np.asarray(sim, bool), np.asarray(ref, bool)
    acc = float((sim == ref).mean())
    p_sim, p_ref = sim.mean(), ref.mean()
    pe = p_sim * p_ref + (1 - p_sim) * (1 - p_ref)
    return float((acc - pe) / (1 - pe)) if pe < 1 else float("nan")


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of a proportion k / n."""
    if n == 0:
        return (float("nan"), float("nan"))
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (c - h, c + h)


def agreement(sim: np.ndarray, ref: np.ndarray) -> dict:
    """Agreement of (N,) bool predictions ``sim`` with (N,) bool reference labels ``ref``.

    Returns accuracy (and its Wilson interval), precision, recall (positive = success), base
    rates, Cohen's kappa and the confusion counts tp, fp, fn, tn.
    """
    sim, ref = np.asarray(sim, bool), np.asarray(ref, bool)
    n = len(sim)
    if n == 0:
        raise FuncGraspError("agreement: no grasps to compare")
    tp, fp = int((sim & ref).sum()), int((sim & ~ref).sum())
    fn, tn = int((~sim & ref).sum()), int((~sim & ~ref).sum())
    acc = (tp + tn) / n
    return {
        "n": n,
        "accuracy": acc,
        "accuracy_ci95": list(wilson(tp + tn, n)),
        "precision": tp / (tp + fp) if tp + fp else float("nan"),
        "recall": tp / (tp + fn) if tp + fn else float("nan"),
        "flex_success_rate": float(ref.mean()),
        "sim_success_rate": float(sim.mean()),
        "always_success_accuracy": float(ref.mean()),
        "kappa": kappa(sim, ref),
        "tp": tp, "fp": fp, "fn": fn, "tn": tn,
    }


def kappa_interval(groups: list[tuple[np.ndarray, np.ndarray]], n_boot: int = 1000, seed: int = 0) -> list[float]:
    """Bootstrap 95 % interval of the pooled kappa over (sim, ref) groups.

    Several groups (objects): resample whole objects (grasps of one object are not independent).
    One group: resample its grasps."""
    rng = np.random.default_rng(seed)
    if len(groups) == 1:
        s, r = groups[0]
        idx = rng.integers(0, len(s), size=(n_boot, len(s)))
        vals = [kappa(s[i], r[i]) for i in idx]
    else:
        vals = []
        for pick in rng.integers(0, len(groups), size=(n_boot, len(groups))):
            vals.append(kappa(np.concatenate([groups[i][0] for i in pick]), np.concatenate([groups[i][1] for i in pick])))
    vals = np.asarray(vals)
    vals = vals[np.isfinite(vals)]
    return [float(np.percentile(vals, 2.5)), float(np.percentile(vals, 97.5))] if len(vals) else [float("nan")] * 2


def pooled(groups: list[tuple[np.ndarray, np.ndarray]], seed: int = 0) -> dict:
    """``agreement`` of the concatenated groups plus the object-bootstrap kappa interval."""
    out = agreement(np.concatenate([g[0] for g in groups]), np.concatenate([g[1] for g in groups]))
    out["kappa_ci95"] = kappa_interval(groups, seed=seed)
    out["n_objects"] = len(groups)
    return out


def label_consistency(T_obj_gripper: np.ndarray, success: np.ndarray, radius: float = 0.005) -> dict:
    """How often FleX gives the same label to two near-identical grasps of one object.

    Pairs of grasps whose Contact-GraspNet control points (either finger order) are within
    ``radius`` (m, RMS over the 5 points) of each other. Returns the number of pairs, their
    label agreement ``a`` and the agreement ceiling ``(1 + sqrt(2a - 1)) / 2`` it implies: if FleX
    flipped a smooth ground truth with probability e independently per grasp, two such grasps
    agree with probability 1 - 2e(1 - e), and a simulator that reproduced the ground truth exactly
    would agree with FleX 1 - e."""
    T = np.asarray(T_obj_gripper, dtype=np.float64).reshape(-1, 4, 4)
    y = np.asarray(success, bool)
    a = control_points(T).reshape(len(T), -1) / math.sqrt(5)
    b = control_points(T, symmetric=True).reshape(len(T), -1) / math.sqrt(5)
    ta = cKDTree(a)
    same = ta.query_pairs(radius, output_type="ndarray")
    flip = cKDTree(b).sparse_distance_matrix(ta, radius, output_type="ndarray")
    i = np.concatenate([same[:, 0], flip["i"]])
    j = np.concatenate([same[:, 1], flip["j"]])
    keep = i < j  # each unordered pair once (a flipped pair can also be found as (j, i))
    pairs = np.unique(np.stack([i[keep], j[keep]], 1), axis=0) if keep.any() else np.zeros((0, 2), int)
    n = len(pairs)
    agree = int((y[pairs[:, 0]] == y[pairs[:, 1]]).sum()) if n else 0
    return {"radius": radius, "n_pairs": n, "n_agree": agree}


def consistency_summary(counts: list[dict]) -> dict:
    """Pool ``label_consistency`` counts: pairs, agreement and the implied accuracy ceiling."""
    n = sum(c["n_pairs"] for c in counts)
    k = sum(c["n_agree"] for c in counts)
    a = k / n if n else float("nan")
    return {"n_pairs": n, "agreement": a, "agreement_ci95": list(wilson(k, n)),
            "accuracy_ceiling": (1 + math.sqrt(max(0.0, 2 * a - 1))) / 2 if n else float("nan")}


# -- running ----------------------------------------------------------------------------------
WIDTH_BANDS = (0.0, 0.01, 0.03, 0.05, 0.065, 0.081)
"""Bands (m) of the finger opening after closing, for ``width_bands``."""


def width_bands(width: np.ndarray, sim: np.ndarray, ref: np.ndarray) -> dict:
    """Counts per band of the opening after closing (nan: the trial never closed): n, FleX
    successes, our successes, agreements. (K,) arrays in; {band label: counts}."""
    width = np.asarray(width, dtype=np.float64)
    out = {}
    for lo, hi in zip(WIDTH_BANDS[:-1], WIDTH_BANDS[1:]):
        k = (width >= lo) & (width < hi)
        out[f"{lo * 1000:.0f}-{hi * 1000:.0f} mm"] = k
    out["not closed"] = ~np.isfinite(width)
    return {b: {"n": int(k.sum()), "flex": int(ref[k].sum()), "sim": int(sim[k].sum()), "agree": int((sim[k] == ref[k]).sum())}
            for b, k in out.items()}


def calibrate_object(obj: CalibrationObject, config: SimConfig, runner: TrialRunner, n: int | None,
                     seed: int = 0, dump: str | Path | None = None) -> tuple[dict, np.ndarray, np.ndarray]:
    """Agreement and speed on one object (a seeded subset of ``n`` grasps, or all).

    Returns (report, sim (K,) bool, flex (K,) bool); ``dump``: a folder to write the per-grasp
    verdicts to (``<name>.npz``: index, sim, flex, reason, width, tip_margin)."""
    g = read_acronym(obj.path)
    mesh = load_acronym_mesh(obj.path)
    idx = np.arange(len(g.transforms))
    if n is not None and n < len(idx):
        idx = np.sort(np.random.default_rng(seed).choice(idx, size=n, replace=False))
    object_spec(mesh, config)  # decompose (cached) outside the timing
    t0 = time.perf_counter()
    results = run_trials(mesh, g.transforms[idx], None, config, runner, progress=False)
    dt = time.perf_counter() - t0
    sim = np.array([r.success for r in results])
    ref = np.asarray(g.success[idx], bool)
    per_grasp = {f: np.array([getattr(r, f) for r in results]) for f in ("reason", "width", "tip_margin", "closing_motion", "shaking_motion")}
    if dump is not None:  # per-grasp verdicts for analysis
        Path(dump).mkdir(parents=True, exist_ok=True)
        np.savez(Path(dump) / f"{obj.name}.npz", index=idx, sim=sim, flex=ref, **per_grasp)
    out = agreement(sim, ref)
    out["kappa_ci95"] = kappa_interval([(sim, ref)], seed=seed)
    reasons = per_grasp["reason"].tolist()
    out["width_bands"] = width_bands(per_grasp["width"], sim, ref)
    out.update(
        category=obj.category, file=obj.path.name, seconds=dt, trials_per_second=len(idx) / dt,
        sim_reasons=dict(sorted(Counter(reasons).items())),
        sim_reasons_flex_success=dict(sorted(Counter(r for r, f in zip(reasons, ref) if f).items())),
        sim_reasons_flex_failure=dict(sorted(Counter(r for r, f in zip(reasons, ref) if not f).items())),
        flex_consistency=label_consistency(g.transforms, g.success),
    )
    return out, sim, ref


def calibrate(objects: list[CalibrationObject], config: SimConfig | None = None, runner: TrialRunner | None = None,
              n_per_object: int | None = None, seed: int = 0, dump: str | Path | None = None) -> dict:
    """Calibration report over ``objects`` (see module docstring; ``dump`` as in ``calibrate_object``)."""
    config = config or SimConfig()
    runner = runner or make_runner(2)
    if not objects:
        raise FuncGraspError("calibrate: no objects (is ../shared/data/acronym present?)")
    per, groups, secs = {}, {}, 0.0
    for obj in tqdm(objects, desc="calibration objects", unit="object"):
        r, sim, ref = calibrate_object(obj, config, runner, n_per_object, seed, dump)
        log.info("%s: accuracy %.3f kappa %.3f (%.1f trials/s)", obj.name, r["accuracy"], r["kappa"], r["trials_per_second"])
        per[obj.name] = r
        groups.setdefault(obj.category, []).append((sim, ref))
        secs += r["seconds"]
    categories = {c: pooled(g, seed) for c, g in sorted(groups.items())}
    for c in categories:
        categories[c]["flex_consistency"] = consistency_summary([r["flex_consistency"] for r in per.values() if r["category"] == c])
    overall = pooled([x for g in groups.values() for x in g], seed)
    bands = {}
    for r in per.values():
        for b, c in r["width_bands"].items():
            bands.setdefault(b, Counter()).update(c)
    overall["width_bands"] = {b: dict(c) for b, c in bands.items()}
    overall["flex_consistency"] = consistency_summary([r["flex_consistency"] for r in per.values()])
    overall.update(seconds=secs, trials_per_second=overall["n"] / secs)
    return {
        "config": dataclasses.asdict(config),
        "processes": getattr(runner, "processes", 1),
        "n_per_object": n_per_object,
        "subset_seed": seed,
        "objects": per,
        "categories": categories,
        "overall": overall,
    }


def markdown(report: dict) -> str:
    """The calibration report as Markdown tables: per category and overall (with intervals, the
    FleX self-agreement ceiling and the confusion counts), per object, and our failure reasons
    split by the FleX label."""
    def ci(x):
        return f"[{x[0]:.2f}, {x[1]:.2f}]"

    lines = [f"Split `{report['split']['evaluated']}`, {report['n_per_object'] or 'all'} grasps per object, "
             f"{report['overall']['trials_per_second']:.1f} trials/s ({report['processes']} processes).", "",
             "| set | objects | n | accuracy [95 %] | kappa [95 %] | precision | recall | FleX success | sim success | "
             "FleX self-agreement (ceiling) | tp | fp | fn | tn |", "|" + "---|" * 14]
    for name, r in {**report["categories"], "**overall**": report["overall"]}.items():
        fc = r["flex_consistency"]
        lines.append(f"| {name} | {r['n_objects']} | {r['n']} | {r['accuracy']:.3f} {ci(r['accuracy_ci95'])} | "
                     f"{r['kappa']:.3f} {ci(r['kappa_ci95'])} | {r['precision']:.3f} | {r['recall']:.3f} | "
                     f"{r['flex_success_rate']:.3f} | {r['sim_success_rate']:.3f} | {fc['agreement']:.3f} ({fc['accuracy_ceiling']:.3f}) | "
                     f"{r['tp']} | {r['fp']} | {r['fn']} | {r['tn']} |")
    lines += ["", "| object | n | accuracy [95 %] | kappa [95 %] | precision | recall | FleX success | sim success |",
              "|" + "---|" * 8]
    for name, r in report["objects"].items():
        lines.append(f"| {name} | {r['n']} | {r['accuracy']:.3f} {ci(r['accuracy_ci95'])} | {r['kappa']:.3f} {ci(r['kappa_ci95'])} | "
                     f"{r['precision']:.3f} | {r['recall']:.3f} | {r['flex_success_rate']:.3f} | {r['sim_success_rate']:.3f} |")
    lines += ["", "| opening after closing (ours) | grasps | FleX success | our success | agreement |", "|---|---|---|---|---|"]
    for b, c in report["overall"]["width_bands"].items():
        if c["n"]:
            lines.append(f"| {b} | {c['n']} | {c['flex'] / c['n']:.2f} | {c['sim'] / c['n']:.2f} | {c['agree'] / c['n']:.3f} |")
    lines += ["", "| our verdict | when FleX succeeds | when FleX fails |", "|---|---|---|"]
    succ, fail = Counter(), Counter()
    for r in report["objects"].values():
        succ.update(r["sim_reasons_flex_success"])
        fail.update(r["sim_reasons_flex_failure"])
    for reason in sorted(set(succ) | set(fail), key=lambda k: -(succ[k] + fail[k])):
        lines.append(f"| {reason} | {succ[reason]} | {fail[reason]} |")
    return "\n".join(lines) + "\n"


def _row(name: str, r: dict) -> str:
    return (f"{name:14s} n {r['n']:6d} acc {r['accuracy']:.3f} [{r['accuracy_ci95'][0]:.3f},{r['accuracy_ci95'][1]:.3f}] "
            f"kappa {r['kappa']:.3f} [{r['kappa_ci95'][0]:.2f},{r['kappa_ci95'][1]:.2f}] prec {r['precision']:.3f} "
            f"rec {r['recall']:.3f} flex {r['flex_success_rate']:.3f} sim {r['sim_success_rate']:.3f}")


def main(argv: list[str] | None = None) -> None:
    """CLI: ``python -m fgcore.sim.calibrate [--split tune|val|all] [--n-per-object N] [--out JSON] [--set key=value ...]``."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--roots", nargs="*", default=[str(r) for r in DATA_ROOTS], help="ACRONYM dataset folders")
    ap.add_argument("--split", default="tune", help="tune (default), val or all")
    ap.add_argument("--split-file", default=str(SPLIT_PATH))
    ap.add_argument("--write-split", action="store_true", help="(re)write the split file from the fixed rule and exit")
    ap.add_argument("--only", nargs="*", default=None, help="keep only objects whose name starts with one of these")
    ap.add_argument("--n-per-object", type=int, default=None)
    ap.add_argument("--processes", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0, help="seed of the grasp subsets (with --n-per-object)")
    ap.add_argument("--params", default=str(REPO / "params.yaml"), help="params file whose sim: section is the base config")
    ap.add_argument("--out", default=None)
    ap.add_argument("--md", default=None, help="also write the tables as Markdown here")
    ap.add_argument("--dump", default=None, help="folder for per-grasp verdicts (<object>.npz)")
    ap.add_argument("--set", nargs="*", default=[], help="SimConfig overrides key=value (YAML values)")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(asctime)s %(name)s %(message)s")
    try:
        objects = find_objects(args.roots)
        if not objects:
            raise FuncGraspError(f"--roots: no ACRONYM grasps/*.h5 under {', '.join(args.roots)}")
        bad = [x for x in args.set if "=" not in x]
        if bad:
            raise FuncGraspError(f"--set: expected key=value, got {bad[0]!r}")
        if args.write_split:
            with atomic_path(Path(args.split_file)) as tmp:
                tmp.write_text("# fixed by fgcore.sim.calibrate.make_split (per category, sha256 of the name, first third = val)\n"
                               + yaml.safe_dump(make_split(objects), sort_keys=True))
            return
        split = load_split(args.split_file)
        chosen = select(objects, split, args.split)
        if args.only:
            chosen = [o for o in chosen if o.name.startswith(tuple(args.only))]
        base = load_params(Path(args.params)).get("sim") or {}
        overrides = {k: yaml.safe_load(v) for k, v in (s.split("=", 1) for s in args.set)}
        config = from_dict(SimConfig, {**base, **overrides}, "sim")
        report = calibrate(chosen, config, make_runner(args.processes), args.n_per_object, args.seed, args.dump)
    except FuncGraspError as e:
        print(f"error: {e}", file=sys.stderr)
        raise SystemExit(2) from None
    report["split"] = {**split, "evaluated": args.split, "rule": "per category, sorted by sha256(name), first ceil(n/3) = val"}
    report["overrides"] = overrides
    for name, r in report["objects"].items():
        print(_row(name, r), r["sim_reasons"])
    for name, r in {**report["categories"], "overall": report["overall"]}.items():
        print(_row(name, r), f"FleX self-agreement {r['flex_consistency']['agreement']:.3f} (ceiling {r['flex_consistency']['accuracy_ceiling']:.3f})")
    print(f"{report['overall']['trials_per_second']:.1f} trials/s")
    if args.out:
        write_json(report, args.out)
    if args.md:
        with atomic_path(Path(args.md)) as tmp:
            tmp.write_text(markdown(report))


if __name__ == "__main__":
    main()
