"""Real shapes: ``predict`` on real ACRONYM objects, scored against their FleX labels and in the simulator.

``python -m benchmarks.real_labels [--bundle artifacts] [--params params.yaml] [--roots DIR ...]
[--views 1] [--seed 0] [--limit N] [--split all|tune|val] [--no-sim] [--no-baseline-sim] [--max-scored 40] [--out benchmarks/results/real_labels.json]``

Each ACRONYM object (default: ``../shared/data/acronym_more``, 45 objects, none of them a training
shape: the default networks are trained on procedural shapes only) is canonicalised: up axis
found from its shape (``fgcore.dataset.canonical.detect_up_axis``: acronym_more's up axes vary per object; ``--up
registry`` uses the category's), mug handle to +x, observed the way the render stage observes (one
table-top view: the render stage's camera sampler, sensor noise and true mask, upright on the
table at a random yaw) and goes through ``fgcore.predict.predict`` with the trained bundle. The
predicted grasps are mapped into the true canonical frame (``inv(T_cam_obj_true) @
T_cam_gripper``) and compared with the object's successful FleX labels (also canonical) by the
symmetry-aware mean control-point distance (``fgcore.gripper.grasp_distance``, ACRONYM's
metric):

- **label precision**: the share of predicted grasps within ``--radius`` (2 cm) of a successful
  label; **coverage**: the share of successful labels with a predicted grasp that close;
- the same precision for the best-ranked grasp and the top 10;
- FleX's own base rate (success share of its labels) for context, and the pose error (rotation
  for mugs; the up axis alone for symmetric categories, whose yaw is arbitrary);
- **simulated success** on the true mesh, scored as ``evaluate`` scores Table I (``executed``:
  through the estimated pose, a hand below the table fails, a seeded sample of ``--max-scored``
  grasps with the best, hand fully open at the start; the params' ``sim`` settings), omni over
  views with 95 % intervals and best-grasp; the simulator agrees with FleX only partly
  (docs/sim.md), which is why the label scores stand beside it;
- the same for the **antipodal baseline** of Table I (the sampler on the same view's partial cloud).

Decompositions of the real meshes are cached by content (``python -m fgcore.sim.calibrate`` has
made them where it ran; otherwise about 25 min for 49 objects on 2 cores, measured 15 Dec 2026).
"""

from __future__ import annotations

import argparse
import json
import logging
import platform
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "real_labels.json"
DATA = ROOT.parent / "shared" / "data"


def pairwise_distance(T_a: np.ndarray, T_b: np.ndarray, chunk: int = 256) -> np.ndarray:
    """(N, M) symmetry-aware mean control-point distances (m) between pose sets (N|M, 4, 4)."""
    from fgcore.gripper import control_points

    ca = control_points(T_a)  # (N, 5, 3)
    cb, cb_sym = control_points(T_b), control_points(T_b, symmetric=True)  # (M, 5, 3)
    out = np.empty((len(ca), len(cb)))
    for i in range(0, len(ca), chunk):
        a = ca[i:i + chunk, None]
        d0 = np.linalg.norm(a - cb[None], axis=-1).mean(-1)
        d1 = np.linalg.norm(a - cb_sym[None], axis=-1).mean(-1)
        out[i:i + chunk] = np.minimum(d0, d1)
    return out


def label_scores(T_pred: np.ndarray, T_success: np.ndarray, radius: float) -> dict:
    """Precision (share of predictions near a successful label) and coverage (share of
    successful labels near a prediction); predictions in rank order (best first)."""
    if len(T_pred) == 0 or len(T_success) == 0:
        return {"precision": None, "coverage": 0.0 if len(T_success) else None, "best_hit": None, "top10_precision": None,
                "n_pred": int(len(T_pred)), "n_success_labels": int(len(T_success))}
    d = pairwise_distance(T_pred, T_success)
    near_pred = d.min(axis=1) <= radius
    return {"precision": float(near_pred.mean()), "coverage": float((d.min(axis=0) <= radius).mean()),
            "best_hit": bool(near_pred[0]), "top10_precision": float(near_pred[:10].mean()),
            "median_nearest_label_m": float(np.median(d.min(axis=1))),
            "n_pred": int(len(T_pred)), "n_success_labels": int(len(T_success))}


def canonical_object(h5: Path, spec, up: str = "detect"):
    """(canonical mesh, successful FleX labels (S, 4, 4) in it, FleX success share, up axis used,
    source mesh, T_canon_src (4, 4)) of an h5; ``up``: "detect" (from the shape) or "registry"
    (the category's ``up_axis``)."""
    from fgcore.acronym import load_acronym_mesh, read_acronym
    from fgcore.dataset.canonical import canonicalize_as

    g = read_acronym(h5)
    mesh_src = load_acronym_mesh(h5)
    mesh, T_canon_src, up_axis, _ = canonicalize_as(mesh_src, spec, "auto" if up == "detect" else None)
    T = np.einsum("ij,njk->nik", T_canon_src, g.transforms)
    return mesh, T[g.success], float(np.mean(g.success)), up_axis, mesh_src, T_canon_src


def sim_scores(mesh_src, T_canon_src: np.ndarray, T_true: np.ndarray, widths: np.ndarray, T_world_obj: np.ndarray,
               sim_config, runner, rng, max_scored: int) -> dict:
    """Simulated success on the true mesh, the way ``evaluate`` scores (``executed`` mode):
    ``T_true`` (N, 4, 4) grasps in rank order in the true canonical frame, ``widths`` (N,) their
    openings, ``T_world_obj`` (4, 4) the object on the table. Grasps whose hand reaches below
    the table fail as ``table_collision``; a seeded uniform sample of at most ``max_scored`` (with
    the best) is simulated in the h5's own frame (``T_src = inv(T_canon_src) @ T_true``, so the
    calibration's cached decompositions of ``mesh_src`` are reused), hand fully open at the start."""
    from fgcore.evaluation.protocol import score, scoring_sample, table_collisions
    from fgcore.transforms import invert

    if len(T_true) == 0:
        return {"sim_success": None, "sim_best": None, "sim_scored": 0, "sim_reasons": {}}
    idx = scoring_sample(len(T_true), max_scored, rng, best=0)
    res = score(mesh_src, np.einsum("ij,njk->nik", invert(T_canon_src), T_true), None, idx, sim_config, runner,
                table_collisions(T_true, widths, T_world_obj))
    reasons: dict[str, int] = {}
    for r in res.reason:
        reasons[r] = reasons.get(r, 0) + 1
    return {"sim_success": float(np.mean(res.success)), "sim_best": bool(res.success[res.index == 0][0]),
            "sim_scored": int(len(idx)), "sim_reasons": dict(sorted(reasons.items()))}


def antipodal_baseline(view, rng) -> tuple[np.ndarray, np.ndarray]:
    """The model-free baseline of Table I (antipodal sampler on the partial cloud) on the same
    view -> (T_cam_gripper (M, 4, 4) best first, widths (M,))."""
    from fgcore.baselines.antipodal_cloud import AntipodalCloudConfig, sample_antipodal_cloud
    from fgcore.transforms import invert

    T_cam_world = invert(view.T_world_cam)
    T_cam, w, _ = sample_antipodal_cloud(view.partial_cloud().astype(np.float64), np.zeros(3), T_cam_world[:3, 3],
                                         T_cam_world[:3, 2], AntipodalCloudConfig(), rng)
    return T_cam, w


def score_object(h5: Path, category: str, bundle, settings, render_cfg, rng, radius: float, views: int,
                 up: str = "detect", sim_config=None, runner=None, max_scored: int = 40, seed: int = 0,
                 sim_baseline: bool = True) -> list[dict]:
    """Observe one real object ``views`` times, predict, score each view against the labels and,
    with ``sim_config``, in the simulator on the true mesh; the antipodal baseline likewise (its
    simulation only with ``sim_baseline``: it does not depend on the bundle)."""
    from fgcore.config import rng as make_rng
    from fgcore.predict import ObservedView, predict
    from fgcore.render.render import render_object_views
    from fgcore.sim.calibrate import object_name
    from fgcore.transforms import invert

    spec = settings.base.category(category)
    mesh, T_success, base_rate, up_axis, mesh_src, T_canon_src = canonical_object(h5, spec, up)
    rows = []
    for view in render_object_views(mesh, views, render_cfg, rng, object_id=object_name(h5),
                                    category=category):
        t = time.perf_counter()
        res = predict(ObservedView(view, "given", "given"), category, bundle, settings, rng)
        wall = time.perf_counter() - t
        _, T_cam, w = res.poses()
        T_cam_obj_true = invert(view.T_world_cam) @ view.T_world_obj
        T_true = np.einsum("ij,njk->nik", invert(T_cam_obj_true), T_cam) if len(T_cam) else np.zeros((0, 4, 4))
        rot = np.clip((np.trace(res.T_cam_obj[:3, :3].T @ T_cam_obj_true[:3, :3]) - 1) / 2, -1, 1)
        up = np.clip(res.T_cam_obj[:3, 2] @ T_cam_obj_true[:3, 2], -1, 1)  # symmetric categories: only the up axis is defined
        row = {"object": view.object_id, "category": category, "view": view.view_id, "wall_s": wall, "up_axis": up_axis,
               "flex_success_rate": base_rate, "pose_error_deg": float(np.degrees(np.arccos(rot))),
               "up_error_deg": float(np.degrees(np.arccos(up))), "symmetric": bool(spec.symmetric),
               "pose_error_cm": float(100 * np.linalg.norm(res.T_cam_obj[:3, 3] - T_cam_obj_true[:3, 3])),
               **label_scores(T_true, T_success, radius)}
        Ta_cam, wa = antipodal_baseline(view, make_rng(settings.base, "real_labels", view.view_id, "antipodal", seed))
        Ta = np.einsum("ij,njk->nik", invert(T_cam_obj_true), Ta_cam) if len(Ta_cam) else np.zeros((0, 4, 4))
        row["antipodal"] = label_scores(Ta, T_success, radius)
        if sim_config is not None:
            row.update(sim_scores(mesh_src, T_canon_src, T_true, w, view.T_world_obj, sim_config, runner,
                                  make_rng(settings.base, "real_labels", view.view_id, "sim", seed), max_scored))
        if sim_config is not None and sim_baseline:
            row["antipodal"].update(sim_scores(mesh_src, T_canon_src, Ta, wa, view.T_world_obj, sim_config, runner,
                                               make_rng(settings.base, "real_labels", view.view_id, "sim_antipodal", seed), max_scored))
        rows.append(row)
        logging.getLogger("real_labels").info("%s: %d grasps, precision %s, coverage %s, sim %s; antipodal %d, precision %s, sim %s (%.1f s)",
                                               view.view_id, row["n_pred"], row["precision"], row["coverage"], row.get("sim_success"),
                                               row["antipodal"]["n_pred"], row["antipodal"]["precision"],
                                               row["antipodal"].get("sim_success"), wall)
    return rows


def _method_summary(rs: list[dict]) -> dict:
    """One method's figures over rows (each: label_scores + optional sim_scores fields)."""
    from fgcore.evaluation.stats import binomial_rate, mean_of_rates

    scored = [r for r in rs if r["precision"] is not None]
    n_pred = sum(r["n_pred"] for r in scored)
    out = {
        "views": len(rs), "views_without_grasps": sum(r["n_pred"] == 0 for r in rs),
        "label_precision": (sum(r["precision"] * r["n_pred"] for r in scored) / n_pred) if n_pred else None,
        "coverage_mean": float(np.mean([r["coverage"] for r in rs if r["coverage"] is not None])) if rs else None,
        "best_grasp_hit_rate": float(np.mean([r["best_hit"] for r in scored])) if scored else None,
        "top10_precision_mean": float(np.mean([r["top10_precision"] for r in scored])) if scored else None,
        "grasps_per_view": float(np.mean([r["n_pred"] for r in rs])) if rs else 0.0,
    }
    if rs and "sim_scored" in rs[0]:
        # omni as Table I: mean over views of the per-view success of the scored sample (a view
        # without grasps counts 0); best: success of the top-ranked grasp over views
        succ = np.array([round(r["sim_success"] * r["sim_scored"]) if r["sim_scored"] else 0 for r in rs])
        n = np.array([max(r["sim_scored"], 1) for r in rs])
        omni = mean_of_rates(succ, n, empty_as_zero=True)
        best = binomial_rate(sum(bool(r["sim_best"]) for r in rs), len(rs))
        out |= {"sim_omni": omni.value, "sim_omni_ci": [omni.lo, omni.hi],
                "sim_best": best.value, "sim_best_ci": [best.lo, best.hi], "sim_scored": int(sum(r["sim_scored"] for r in rs))}
    return out


def summarize(rows: list[dict]) -> dict:
    """Per category and overall, FuncGrasp and the antipodal baseline: grasp-weighted label
    precision (all predictions pooled), mean coverage, best-grasp hit rate, views without grasps,
    and with the simulator: omni and best-grasp success with 95 % intervals (over views)."""
    out = {}
    for cat in sorted({r["category"] for r in rows}) + ["all"]:
        rs = [r for r in rows if cat == "all" or r["category"] == cat]
        out[cat] = _method_summary(rs) | {
            "pose_error_deg_median": float(np.median([r["up_error_deg" if r["symmetric"] else "pose_error_deg"] for r in rs])) if rs else None,
            "up_error_deg_median": float(np.median([r["up_error_deg"] for r in rs])) if rs else None,
            "flex_success_rate_mean": float(np.mean([r["flex_success_rate"] for r in rs])) if rs else None,
            "antipodal": _method_summary([r["antipodal"] for r in rs]),
        }
    return out


def markdown(summary: dict) -> str:
    """The report table: per category and overall, FuncGrasp and the antipodal baseline (label
    precision, coverage, best grasp near a label; simulated omni [95 %] and best-grasp success;
    grasps per view)."""
    def pct(v):
        return "-" if v is None else f"{100 * v:.1f} %"

    lines = ["| category | method | label precision | coverage | best near a label | sim omni [95 %] | sim best | grasps/view |",
             "|---|---|---|---|---|---|---|---|"]
    for cat, s in summary.items():
        for name, m in (("FuncGrasp", s), ("antipodal sampler", s["antipodal"])):
            ci = m.get("sim_omni_ci")
            omni = pct(m.get("sim_omni")) + (f" [{100 * ci[0]:.0f}, {100 * ci[1]:.0f}]" if ci else "")
            lines.append(f"| {cat} | {name} | {pct(m['label_precision'])} | {pct(m['coverage_mean'])} | {pct(m['best_grasp_hit_rate'])} "
                         f"| {omni} | {pct(m.get('sim_best'))} | {m['grasps_per_view']:.0f} |")
    return "\n".join(lines) + "\n"


def real_files(roots, split: str = "all") -> list[Path]:
    """The ACRONYM grasp files (``grasps/*.h5``) under ``roots``, sorted, only the objects of the
    simulator split's half ``split`` (``tune`` / ``val``; ``all``: every one); [] when there are none."""
    from fgcore.sim.calibrate import load_split, object_name

    files = sorted(f for r in roots for f in Path(r).glob("grasps/*.h5"))
    if files and split != "all":
        chosen = set(load_split()[split])
        files = [f for f in files if object_name(f) in chosen]
    return files


def main(argv: list[str] | None = None) -> int:
    from fgcore.categories import by_acronym_prefix
    from fgcore.config import from_dict, load_params, rng as make_rng
    from fgcore.predict import Bundle, load_settings
    from fgcore.render.config import RenderConfig
    from fgcore.sim import LocalRunner, SimConfig

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bundle", default=str(ROOT / "artifacts"))
    ap.add_argument("--params", default=str(ROOT / "params.yaml"))
    ap.add_argument("--roots", nargs="*", default=[str(DATA / "acronym_more")])
    ap.add_argument("--views", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--radius", type=float, default=0.02)
    ap.add_argument("--limit", type=int, default=0, help="at most this many objects per category (0 = all)")
    ap.add_argument("--up", choices=("detect", "registry"), default="detect",
                    help="each object's up axis: found from its shape (acronym_more's vary per object) or the registry's")
    ap.add_argument("--split", choices=("all", "tune", "val"), default="all",
                    help="only the objects of this half of the simulator's fixed split (params/sim_split.yaml): tune settings on tune, report on val")
    ap.add_argument("--no-sim", action="store_true", help="skip the simulated success on the true meshes")
    ap.add_argument("--no-baseline-sim", action="store_true",
                    help="skip simulating the antipodal baseline (it does not depend on the bundle: compare bundles without it)")
    ap.add_argument("--max-scored", type=int, default=40, help="grasps simulated per view and method (as evaluate.max_scored)")
    ap.add_argument("--out", default=str(OUT))
    ap.add_argument("--md", default="", help="also write the summary as a markdown table here")
    a = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
    logging.getLogger("fgcore").setLevel(logging.WARNING)
    settings = load_settings(a.params)
    render_cfg = from_dict(RenderConfig, load_params(a.params).get("render"), "render")
    sim_config = None if a.no_sim else from_dict(SimConfig, load_params(a.params).get("sim"), "sim")
    runner = LocalRunner(settings.base.threads)
    prefixes = by_acronym_prefix(settings.base.registry)
    files = real_files(a.roots, a.split)
    if not files:
        print(f"error: no ACRONYM files under {', '.join(a.roots)} (the real data is not part of the repository)")
        return 2
    per_cat: dict[str, int] = {}
    bundle = Bundle(Path(a.bundle))
    rows: list[dict] = []
    t0 = time.perf_counter()
    for h5 in files:
        cat = prefixes.get(h5.name.split("_")[0])
        if cat is None or (a.limit and per_cat.get(cat, 0) >= a.limit):
            continue
        per_cat[cat] = per_cat.get(cat, 0) + 1
        rng = make_rng(settings.base, "real_labels", h5.name, a.seed)
        rows += score_object(h5, cat, bundle, settings, render_cfg, rng, a.radius, a.views, a.up, sim_config, runner, a.max_scored, a.seed,
                             not a.no_baseline_sim)
    result = {"benchmark": "real_labels", "bundle": a.bundle, "params": a.params, "radius_m": a.radius, "sim": sim_config is not None,
              "baseline_sim": sim_config is not None and not a.no_baseline_sim, "max_scored": a.max_scored, "split": a.split,
               "views_per_object": a.views, "seed": a.seed, "up": a.up,
              "roots": [str(Path(r).resolve().relative_to(ROOT.parent)) if Path(r).resolve().is_relative_to(ROOT.parent) else r
                        for r in a.roots],
              "objects": sum(per_cat.values()), "wall_s": time.perf_counter() - t0, "machine": platform.processor() or platform.machine(),
              "summary": summarize(rows), "rows": rows}
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps(result, indent=1) + "\n")
    if a.md:
        Path(a.md).write_text(markdown(result["summary"]))
    for cat, s in result["summary"].items():
        for name, m in (("funcgrasp", s), ("antipodal", s["antipodal"])):
            print(f"{cat:7s} {name:9s} views {m['views']:3d}  precision {m['label_precision']}  coverage {m['coverage_mean']}  "
                  f"best hit {m['best_grasp_hit_rate']}  grasps/view {m['grasps_per_view']:.0f}  sim omni {m.get('sim_omni')} "
                  f"{m.get('sim_omni_ci')}  sim best {m.get('sim_best')}")
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
