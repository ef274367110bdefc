"""Real shapes: ``predict`` on real ACRONYM objects, scored against their FleX labels (no physics).

``python -m benchmarks.real_labels [--bundle artifacts] [--params params.yaml] [--roots DIR ...]
[--views 1] [--seed 0] [--limit N] [--out benchmarks/results/real_labels.json]``

Each ACRONYM object (default: ``../shared/data/acronym_more``, 45 objects, none of them a training
shape: the default networks are trained on procedural shapes only) is canonicalised: up axis
found from its shape (``detect_up_axis``: acronym_more's up axes vary per object; ``--up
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
  for mugs; the up axis alone for symmetric categories, whose yaw is arbitrary).

Not measured here: simulated success on the true mesh (each real object needs a convex
decomposition, about 25 min for 49 objects on 2 cores, measured 15 Dec 2026; ``python -m fgcore.sim.calibrate``
shows how far our simulator agrees with these labels).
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


def cavity_depth(mesh, axis: int, sign: float, n: int = 15) -> float:
    """Mean depth (share of the extent along ``axis``) that rays cast down ``-sign * axis`` through
    the central 30 % of the cross-section travel before they hit the mesh: large on the open side
    of a mug or bowl (into its cavity), about 0 on a closed side."""
    lo, hi = mesh.bounds
    c, ext = (lo + hi) / 2, hi - lo
    others = [j for j in range(3) if j != axis]
    g = np.linspace(-0.15, 0.15, n)
    u, v = np.meshgrid(g * ext[others[0]], g * ext[others[1]])
    o = np.zeros((u.size, 3))
    o[:, others[0]], o[:, others[1]] = c[others[0]] + u.ravel(), c[others[1]] + v.ravel()
    o[:, axis] = start = hi[axis] + 0.01 if sign > 0 else lo[axis] - 0.01
    d = np.zeros(3)
    d[axis] = -sign
    locs, idx, _ = mesh.ray.intersects_location(o, np.tile(d, (len(o), 1)), multiple_hits=False)
    return float(np.mean(np.abs(locs[:, axis] - start) - 0.01) / ext[axis]) if len(idx) else 0.0


def symmetry_axis(mesh, n: int = 20000) -> tuple[int, np.ndarray]:
    """The mesh axis (0, 1, 2) about which its silhouette is most rotationally uniform (median
    absolute deviation of the largest radius over 36 angular bins), and the surface samples."""
    import trimesh

    pts, _ = trimesh.sample.sample_surface(mesh, n, seed=0)
    scores = {}
    for i in range(3):
        q = pts[:, [j for j in range(3) if j != i]]
        d = q - (q.max(0) + q.min(0)) / 2
        r = np.linalg.norm(d, axis=1)
        b = ((np.arctan2(d[:, 1], d[:, 0]) + np.pi) / (2 * np.pi) * 36).astype(int) % 36
        rmax = np.array([r[b == k].max() if (b == k).any() else 0.0 for k in range(36)])
        scores[i] = float(np.median(np.abs(rmax - np.median(rmax))) / np.median(rmax))
    return min(scores, key=scores.get), pts


def detect_up_axis(mesh, open_top: bool) -> str:
    """The up axis ("z", "-y", ...) of a mesh found from its shape (acronym_more's up axes vary
    per object, its README): an open object (mug, bowl) opens upwards, where rays go deepest; a
    closed one (bottle) stands on its symmetry axis with the narrow end (neck) up."""
    if open_top:
        _, i, s = max((cavity_depth(mesh, i, s), i, s) for i in range(3) for s in (1.0, -1.0))
        return ("" if s > 0 else "-") + "xyz"[i]
    i, pts = symmetry_axis(mesh)
    h = pts[:, i]
    span = h.max() - h.min()
    top, bottom = (h > h.max() - 0.2 * span).sum(), (h < h.min() + 0.2 * span).sum()
    return ("" if top < bottom else "-") + "xyz"[i]


def canonical_object(h5: Path, spec, up: str = "detect"):
    """(canonical mesh, successful FleX labels (S, 4, 4) in it, FleX success share, up axis used)
    of an h5; ``up``: "detect" (from the shape) or "registry" (the category's ``up_axis``)."""
    from fgcore.acronym import load_acronym_mesh, read_acronym
    from fgcore.dataset.canonical import canonicalize, detect_handle_axis

    g = read_acronym(h5)
    mesh_src = load_acronym_mesh(h5)
    up_axis = detect_up_axis(mesh_src, open_top=not spec.symmetric or spec.size_measure == "diameter") \
        if up == "detect" else spec.up_axis
    front = detect_handle_axis(mesh_src, up_axis) if spec.front == "handle" else None
    mesh, T_canon_src = canonicalize(mesh_src, up_axis, front)
    T = np.einsum("ij,njk->nik", T_canon_src, g.transforms)
    return mesh, T[g.success], float(np.mean(g.success)), up_axis


def score_object(h5: Path, category: str, bundle, settings, render_cfg, rng, radius: float, views: int,
                 up: str = "detect") -> list[dict]:
    """Observe one real object ``views`` times, predict, score each view against the labels."""
    from fgcore.predict import ObservedView, predict
    from fgcore.render.render import render_object_views
    from fgcore.transforms import invert

    spec = settings.base.category(category)
    mesh, T_success, base_rate, up_axis = canonical_object(h5, spec, up)
    rows = []
    for view in render_object_views(mesh, views, render_cfg, rng, object_id=h5.stem.split("_")[0] + "_" + h5.stem.split("_")[1][:8],
                                    category=category):
        t = time.perf_counter()
        res = predict(ObservedView(view, "given", "given"), category, bundle, settings, rng)
        wall = time.perf_counter() - t
        _, T_cam, _ = res.poses()
        T_cam_obj_true = invert(view.T_world_cam) @ view.T_world_obj
        T_true = np.einsum("ij,njk->nik", invert(T_cam_obj_true), T_cam) if len(T_cam) else np.zeros((0, 4, 4))
        rot = np.clip((np.trace(res.T_cam_obj[:3, :3].T @ T_cam_obj_true[:3, :3]) - 1) / 2, -1, 1)
        up = np.clip(res.T_cam_obj[:3, 2] @ T_cam_obj_true[:3, 2], -1, 1)  # symmetric categories: only the up axis is defined
        rows.append({"object": view.object_id, "category": category, "view": view.view_id, "wall_s": wall, "up_axis": up_axis,
                     "flex_success_rate": base_rate, "pose_error_deg": float(np.degrees(np.arccos(rot))),
                     "up_error_deg": float(np.degrees(np.arccos(up))), "symmetric": bool(spec.symmetric),
                     "pose_error_cm": float(100 * np.linalg.norm(res.T_cam_obj[:3, 3] - T_cam_obj_true[:3, 3])),
                     **label_scores(T_true, T_success, radius)})
        logging.getLogger("real_labels").info("%s: %d grasps, precision %s, coverage %s (%.1f s)", view.view_id,
                                               rows[-1]["n_pred"], rows[-1]["precision"], rows[-1]["coverage"], wall)
    return rows


def summarize(rows: list[dict]) -> dict:
    """Per category and overall: grasp-weighted precision (all predictions pooled), mean coverage,
    best-grasp hit rate, views without grasps."""
    out = {}
    for cat in sorted({r["category"] for r in rows}) + ["all"]:
        rs = [r for r in rows if cat == "all" or r["category"] == cat]
        scored = [r for r in rs if r["precision"] is not None]
        n_pred = sum(r["n_pred"] for r in scored)
        out[cat] = {
            "views": len(rs), "views_without_grasps": sum(r["n_pred"] == 0 for r in rs),
            "label_precision": (sum(r["precision"] * r["n_pred"] for r in scored) / n_pred) if n_pred else None,
            "coverage_mean": float(np.mean([r["coverage"] for r in rs if r["coverage"] is not None])) if rs else None,
            "best_grasp_hit_rate": float(np.mean([r["best_hit"] for r in scored])) if scored else None,
            "top10_precision_mean": float(np.mean([r["top10_precision"] for r in scored])) if scored else None,
            "grasps_per_view": float(np.mean([r["n_pred"] for r in rs])) if rs else 0.0,
            "pose_error_deg_median": float(np.median([r["up_error_deg" if r["symmetric"] else "pose_error_deg"] for r in rs])) if rs else None,
            "up_error_deg_median": float(np.median([r["up_error_deg"] for r in rs])) if rs else None,
            "flex_success_rate_mean": float(np.mean([r["flex_success_rate"] for r in rs])) if rs else None,
        }
    return out


def main(argv: list[str] | None = None) -> int:
    from fgcore.categories import by_acronym_prefix
    from fgcore.config import from_dict, load_params, rng as make_rng
    from fgcore.predict import Bundle, load_settings
    from fgcore.render.config import RenderConfig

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
    ap.add_argument("--out", default=str(OUT))
    a = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
    logging.getLogger("fgcore").setLevel(logging.WARNING)
    settings = load_settings(a.params)
    render_cfg = from_dict(RenderConfig, load_params(a.params).get("render"), "render")
    prefixes = by_acronym_prefix(settings.base.registry)
    files = sorted(f for r in a.roots for f in Path(r).glob("grasps/*.h5"))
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
        rows += score_object(h5, cat, bundle, settings, render_cfg, rng, a.radius, a.views, a.up)
    result = {"benchmark": "real_labels", "radius_m": a.radius, "views_per_object": a.views, "seed": a.seed, "up": a.up,
              "roots": [str(Path(r).resolve().relative_to(ROOT.parent)) if Path(r).resolve().is_relative_to(ROOT.parent) else r
                        for r in a.roots],
              "objects": sum(per_cat.values()), "wall_s": time.perf_counter() - t0, "machine": platform.processor() or platform.machine(),
              "summary": summarize(rows), "rows": rows}
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps(result, indent=1) + "\n")
    for cat, s in result["summary"].items():
        print(f"{cat:7s} views {s['views']:3d}  precision {s['label_precision']}  coverage {s['coverage_mean']}  "
              f"best hit {s['best_grasp_hit_rate']}  grasps/view {s['grasps_per_view']:.0f}")
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
