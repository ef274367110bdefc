"""What separates FuncGrasp's simulated failures on real shapes from its successes (a diagnostic).

``python -m benchmarks.real_failure_features [--split tune] [--max-scored 150] [--out benchmarks/results/real_failure_features.json]``

For each real ACRONYM object of the split's half (``fgcore.evaluation.real``: one table-top view,
``predict`` with the trained bundle), a seeded sample of ``--max-scored`` predicted grasps (with the
best) is simulated on the true mesh as ``evaluate_real`` does; each scored grasp gets features that
``predict`` could compute itself, from the completed mesh in the estimated canonical frame:

- ``torque_arm``: |((c_m - c_g) x g) . x| (m), the lever of gravity about the closing axis ``x``
  (``c_m`` the completed mesh's centre of mass, ``c_g`` the middle of the two contacts, ``g`` the
  estimated down direction): a two-finger grasp resists a turn about its closing axis only by the
  pads' torsional friction;
- ``axis_offset``: the distance of ``c_m`` from the closing axis's line (m);
- ``depth_in_fingers``: how far the completed surface reaches into the finger span from the tips (m);
- ``points_in_hand``: completed-surface points (of 6,000) between the pads;
- ``confidence``, ``validity`` (the NSGF's), ``rank_fraction``, ``width``, ``approach_down`` (approach . g).

Reported: ROC AUC of each feature for "fails" pooled and within objects (weighted by the smaller
class; an object's own difficulty does not count), and for ``torque_arm`` the share of grasps kept
and their pooled success below a few thresholds. The ``TOP`` best-ranked grasps of each view are
simulated too, for the best-grasp success of a few selection rules (``best_grasp_rules``). Tune on
``tune``; ``val`` is the report half.
"""

from __future__ import annotations

import argparse
import json
import logging
import platform
import time
from pathlib import Path

import numpy as np
import trimesh

from fgcore import gripper
from fgcore.evaluation.protocol import score, scoring_sample, table_collisions
from fgcore.evaluation.real import DEFAULT_ROOT, canonical_object, predicted_views, real_files
from fgcore.transfer.pipeline import centre_of_mass, gravity_torque_arm
from fgcore.transforms import invert

ROOT = Path(__file__).resolve().parents[1]
FEATURES = ("torque_arm", "axis_offset", "depth_in_fingers", "points_in_hand", "confidence", "validity", "rank_fraction", "width",
            "approach_down")
THRESHOLDS = (0.01, 0.015, 0.02, 0.03, 0.05)
TOP = 10
"""The best-ranked grasps simulated per view for the best-grasp rules (``transfer.verify_top``'s 10)."""


def grasp_features(mesh: trimesh.Trimesh, T: np.ndarray, width: np.ndarray, down: np.ndarray, n_surface: int = 6000) -> dict:
    """Per-grasp features (see the module docstring) of (N, 4, 4) grasps ``T`` with openings ``width``
    (N,) on ``mesh``, all in one frame; ``down`` (3,) the unit gravity direction in it."""
    spec = gripper.active()
    com = centre_of_mass(mesh)
    torque = gravity_torque_arm(T, width, com, down)
    x, z = T[:, :3, 0], T[:, :3, 2]
    r = com - gripper.contacts(T, width).mean(axis=1)
    offset = np.linalg.norm(r - np.einsum("ij,ij->i", r, x)[:, None] * x, axis=1)
    pts = trimesh.sample.sample_surface(mesh, n_surface, seed=0)[0]
    P = np.einsum("nji,nkj->nki", T[:, :3, :3], pts[None] - T[:, None, :3, 3])  # (N, K, 3) surface points in each hand frame
    inside = ((np.abs(P[..., 1]) < spec.finger_half_width) & (P[..., 2] > spec.finger_root_z) & (P[..., 2] < spec.fingertip_z)
              & (np.abs(P[..., 0]) < width[:, None] / 2 + 0.002))
    zmin = np.where(inside, P[..., 2], np.inf).min(axis=1)
    return {"torque_arm": torque, "axis_offset": offset, "points_in_hand": inside.sum(axis=1).astype(float),
            "depth_in_fingers": np.where(np.isfinite(zmin), spec.fingertip_z - zmin, 0.0),
            "approach_down": np.einsum("ij,j->i", z, down), "width": np.asarray(width, float)}


def auc(y: np.ndarray, s: np.ndarray) -> float | None:
    """ROC AUC of score ``s`` for the positives ``y`` (ties count half); None without both classes."""
    from scipy.stats import rankdata

    y = np.asarray(y, bool)
    n1, n0 = int(y.sum()), int((~y).sum())
    if not n1 or not n0:
        return None
    ranks = rankdata(s)
    return float((ranks[y].sum() - n1 * (n1 + 1) / 2) / (n1 * n0))


def within_object_auc(y: np.ndarray, s: np.ndarray, obj: np.ndarray) -> float | None:
    """Mean of the per-object AUCs, weighted by each object's smaller class."""
    vals, weights = [], []
    for o in np.unique(obj):
        k = obj == o
        a = auc(y[k], s[k])
        if a is not None:
            vals.append(a)
            weights.append(min(y[k].sum(), (~y[k]).sum()))
    return float(np.average(vals, weights=weights)) if vals else None


def scored_view(h5: Path, category: str, bundle, settings, render_cfg, sim_config, runner, max_scored: int) -> dict:
    """One view of a real object: its scored grasps' verdicts and features."""
    from fgcore.config import rng as make_rng

    rng = make_rng(settings.base, "real_labels", h5.name, 0)
    mesh, _, _, _, mesh_src, T_canon_src = canonical_object(h5, settings.base.category(category), "detect")
    view, res, _, T_true, w, _ = next(predicted_views(mesh, h5, category, bundle, settings, render_cfg, rng, 1))
    T_est = res.poses()[0]
    if not len(T_est):
        return {}
    idx = scoring_sample(len(T_true), max_scored, make_rng(settings.base, "real_labels", view.view_id, "sim", 0), best=0)
    out = score(mesh_src, np.einsum("ij,njk->nik", invert(T_canon_src), T_true), None, idx, sim_config, runner,
                table_collisions(T_true, w, view.T_world_obj))
    down = (view.T_world_cam @ res.T_cam_obj)[:3, :3].T @ np.array([0.0, 0.0, -1.0])
    f = grasp_features(res.mesh, T_est[out.index], w[out.index], down)
    g = res.grasps
    f |= {"confidence": np.asarray(g.column("confidence"))[out.index], "validity": np.asarray(g.column("validity"))[out.index],
          "rank_fraction": np.asarray(g.column("rank"))[out.index] / len(T_est)}
    top = np.arange(min(TOP, len(T_est)))  # the best-ranked grasps, each simulated, for the best-grasp rules
    top_out = score(mesh_src, np.einsum("ij,njk->nik", invert(T_canon_src), T_true), None, top, sim_config, runner,
                    table_collisions(T_true, w, view.T_world_obj))
    top_f = grasp_features(res.mesh, T_est[top], w[top], down)
    return {"object": view.object_id, "category": category, "success": np.asarray(out.success), "reason": list(out.reason),
            "top_success": np.asarray(top_out.success), "top_torque_arm": top_f["torque_arm"],
            "n_verified_robust": int(res.stats.get("n_verified_robust", 0))} | f


def best_grasp_rules(views: list[dict]) -> dict:
    """Best-grasp success over views of: rank 0 (as shipped); the lowest torque arm among the grasps
    that held under every verification pose error (the first ``n_verified_robust`` ranks; rank 0 if
    none); the lowest torque arm of the top ``TOP``; and any of the top ``TOP`` holding (a ceiling)."""
    rank0, robust_min, top_min, any_top = [], [], [], []
    for v in views:
        s, t = v["top_success"], v["top_torque_arm"]
        k = max(1, min(v["n_verified_robust"], len(s)))
        rank0.append(bool(s[0]))
        robust_min.append(bool(s[int(np.argmin(t[:k]))]))
        top_min.append(bool(s[int(np.argmin(t))]))
        any_top.append(bool(s.any()))
    return {"views": len(views), "rank0": float(np.mean(rank0)), "lowest_torque_of_robust": float(np.mean(robust_min)),
            "lowest_torque_of_top": float(np.mean(top_min)), "any_of_top_holds": float(np.mean(any_top))}


def analyse(views: list[dict]) -> dict:
    """Pooled and within-object AUCs per category and overall, failure reasons, torque-arm thresholds."""
    views = [v for v in views if v]
    cat = np.concatenate([[v["category"]] * len(v["success"]) for v in views])
    obj = np.concatenate([[v["object"]] * len(v["success"]) for v in views])
    ok = np.concatenate([v["success"] for v in views])
    reasons = np.concatenate([v["reason"] for v in views])
    feats = {k: np.concatenate([v[k] for v in views]) for k in FEATURES}
    out = {}
    for c in ["all", *sorted(set(cat))]:
        k = np.ones(len(ok), bool) if c == "all" else cat == c
        fails = ~ok[k]
        out[c] = {"scored": int(k.sum()), "failures": int(fails.sum()),
                  "reasons": {r: int((reasons[k] == r).sum()) for r in sorted(set(reasons[k]))},
                  "auc_pooled": {f: auc(fails, feats[f][k]) for f in FEATURES},
                  "auc_within_objects": {f: within_object_auc(fails, feats[f][k], obj[k]) for f in FEATURES},
                  "torque_arm_below": {str(t): {"kept": float((feats["torque_arm"][k] < t).mean()),
                                                "success_of_kept": float(ok[k][feats["torque_arm"][k] < t].mean())
                                                if (feats["torque_arm"][k] < t).any() else None} for t in THRESHOLDS},
                  "success": float(ok[k].mean()),
                  "best_grasp": best_grasp_rules([v for v in views if c == "all" or v["category"] == c])}
    return out


def main(argv: list[str] | None = None) -> int:
    from fgcore.categories import by_acronym_prefix
    from fgcore.config import from_dict, load_params
    from fgcore.predict import Bundle, load_settings
    from fgcore.render.config import RenderConfig
    from fgcore.sim import LocalRunner

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bundle", default=str(ROOT / "artifacts"))
    ap.add_argument("--params", default=str(ROOT / "params.yaml"))
    ap.add_argument("--root", default=str(DEFAULT_ROOT))
    ap.add_argument("--split", choices=("all", "tune", "val"), default="tune")
    ap.add_argument("--max-scored", type=int, default=150)
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "real_failure_features.json"))
    a = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    settings = load_settings(a.params)
    render_cfg = from_dict(RenderConfig, load_params(a.params).get("render"), "render")
    prefixes = by_acronym_prefix(settings.base.registry)
    files = [f for f in real_files([a.root], a.split) if f.name.split("_")[0] in prefixes]
    if not files:
        print(f"error: no ACRONYM files under {a.root} (the real data is not part of the repository)")
        return 2
    bundle, runner, t0 = Bundle(Path(a.bundle)), LocalRunner(settings.base.threads), time.perf_counter()
    views = [scored_view(h5, prefixes[h5.name.split("_")[0]], bundle, settings, render_cfg, settings.sim, runner, a.max_scored)
             for h5 in files]
    result = {"benchmark": "real_failure_features", "split": a.split, "max_scored": a.max_scored, "objects": len(files),
              "wall_s": time.perf_counter() - t0, "machine": platform.processor() or platform.machine(), "analysis": analyse(views)}
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps(result, indent=1) + "\n")
    s = result["analysis"]["all"]
    print(f"{s['scored']} scored, {s['failures']} failures {s['reasons']}")
    print(f"best grasp: {s['best_grasp']}")
    print("within-object AUC: " + ", ".join(f"{k} {v:.3f}" for k, v in s["auc_within_objects"].items() if v is not None))
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
