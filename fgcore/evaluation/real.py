"""The real test set (``evaluate_real`` stage): ``predict`` on real ACRONYM objects, scored against
their FleX labels and, optionally, in the simulator on their true meshes.

Each ACRONYM object of the category (``grasps/*.h5`` under the stage's root whose prefix is the
category's ``acronym_prefix``; ``../shared/data/acronym_more``: 45 objects, none a training shape
of the default networks, which learn from procedural shapes only) is canonicalised (up axis found
from its shape: ``fgcore.dataset.canonical.detect_up_axis``; mug handle to +x), observed the way the
render stage observes (its camera sampler, sensor noise and true mask, upright on the table at a
random yaw) and goes through ``fgcore.predict.predict`` with the trained bundle. The predicted
grasps, mapped into the true canonical frame (``inv(T_cam_obj_true) @ T_cam_gripper``), are
compared with the object's successful FleX labels by ACRONYM's symmetry-aware mean control-point
distance (``fgcore.gripper.grasp_distance``):

- **label precision**: the share of predicted grasps within ``radius`` (2 cm) of a successful
  label; **coverage**: the share of successful labels with a predicted grasp that close;
- the same for the best-ranked grasp and the top 10; FleX's own base rate; the pose error;
- with ``simulate``, the **simulated success** on the true mesh, scored as ``evaluate`` scores
  Table I (``executed``: through the estimated pose, a hand below the table fails, a seeded
  sample of ``max_scored`` grasps with the best, hand fully open at the start);
- the same for the **antipodal baseline** of Table I (the sampler on the same view's cloud).

Rows carry the object's half of params/sim_split.yaml, so settings tuned on ``tune`` are
reported on ``val``. ``python -m benchmarks.real_labels`` runs the same scoring outside DVC.
"""

from __future__ import annotations

import hashlib
import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from fgcore.acronym import load_acronym_mesh, read_acronym
from fgcore.artifacts import SIDECARS, atomic_dir, write_json, write_table
from fgcore.baselines.antipodal_cloud import AntipodalCloudConfig, sample_antipodal_cloud
from fgcore.config import check, rng as make_rng
from fgcore.dataset.canonical import canonicalize_as
from fgcore.errors import ConfigError
from fgcore.evaluation.protocol import score, scoring_sample, table_collisions
from fgcore.evaluation.real_summary import HALVES, report_section, rows_to_table, summarize_halves
from fgcore.gripper import control_points
from fgcore.predict import ObservedView, predict
from fgcore.render.render import render_object_views
from fgcore.schemas import REAL_SCHEMA
from fgcore.sim import LocalRunner
from fgcore.sim.calibrate import DATA_ROOTS, load_split, object_name
from fgcore.transforms import invert

log = logging.getLogger(__name__)

DEFAULT_ROOT = DATA_ROOTS[1]
"""``root: auto``: the real objects beside the repository (``../shared/data/acronym_more``, the
simulator calibration's second root)."""


@dataclass(frozen=True)
class EvaluateRealConfig:
    """The ``evaluate_real`` section of params.yaml."""
    root: str = "auto"
    """ACRONYM folder (``grasps/*.h5`` and the meshes they name). ``auto``: ``../shared/data/acronym_more``
    beside the repository when it is there, else the stage records that no real data was found
    (the data is licensed and not part of the repository); "" = off; any other path must exist."""
    split: str = "all"
    """Objects scored: ``all`` or one half of params/sim_split.yaml (``tune`` / ``val``)."""
    views: int = 1
    """Views per object."""
    radius: float = 0.02
    """A prediction matches a FleX label within this mean control-point distance (m)."""
    simulate: bool = False
    """Also simulate on the true meshes (their convex decompositions are cached by content; cold,
    CoACD takes 3-150 s a real mesh, ~25 min for the 45 objects on 2 cores, so it is off by default)."""
    simulate_baseline: bool = True
    """With ``simulate``: simulate the antipodal baseline's grasps too."""
    max_scored: int = 40
    """Grasps simulated per view and method (as ``evaluate.max_scored``)."""
    up: str = "detect"
    """Each object's up axis: ``detect`` (found from its shape; acronym_more's vary per object) or
    ``registry`` (the category's ``up_axis``)."""
    limit: int = 0
    """At most this many objects (0 = all)."""
    def validate(self) -> None:
        check(self.split in ("all",) + HALVES, "split", f"expected all, {' or '.join(HALVES)}, got {self.split!r}")
        check(self.views >= 1, "views", "must be >= 1")
        check(self.radius > 0, "radius", "must be > 0 (m)")
        check(self.max_scored >= 1, "max_scored", "must be >= 1")
        check(self.up in ("detect", "registry"), "up", f"expected detect or registry, got {self.up!r}")
        check(self.limit >= 0, "limit", "must be >= 0")


def resolve_root(root: str) -> tuple[Path | None, str]:
    """The data folder of ``EvaluateRealConfig.root`` -> (folder or None, why none). An explicit
    folder without ``grasps/*.h5`` is a one-line ``ConfigError``."""
    if not root:
        return None, "evaluate_real.root is empty: the real test set is off."
    if root == "auto":
        if any(DEFAULT_ROOT.glob("grasps/*.h5")):
            return DEFAULT_ROOT, ""
        return None, f"No real data: {DEFAULT_ROOT} has no grasps/*.h5 (licensed ACRONYM data, not part of the repository)."
    path = Path(root)
    if not path.is_dir() or not any(path.glob("grasps/*.h5")):
        raise ConfigError(f"evaluate_real.root: {root} is not a folder with grasps/*.h5 (an ACRONYM dataset)")
    return path, ""


def category_files(root: Path, prefix: str, split: str = "all", limit: int = 0) -> list[Path]:
    """The ``grasps/<prefix>_*.h5`` files under ``root``, sorted, only the objects of the half
    ``split`` of params/sim_split.yaml (``all``: every one), at most ``limit`` (0 = all)."""
    files = [f for f in real_files([root], split) if f.name.split("_")[0] == prefix]
    return files[:limit] if limit else files


def fingerprint(files: list[Path]) -> str:
    """sha256 of the files' names and sizes: DVC does not hash data outside the repository, so the
    metrics say which files were scored."""
    h = hashlib.sha256()
    for f in files:
        h.update(f"{f.name}:{f.stat().st_size}\n".encode())
    return h.hexdigest()[:16]


def pairwise_distance(T_a: np.ndarray, T_b: np.ndarray, chunk: int = 256) -> np.ndarray:
    """(N, M) symmetry-aware mean control-point distances (m) between pose sets (N|M, 4, 4)."""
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
    T_cam_world = invert(view.T_world_cam)
    T_cam, w, _ = sample_antipodal_cloud(view.partial_cloud().astype(np.float64), np.zeros(3), T_cam_world[:3, 3],
                                         T_cam_world[:3, 2], AntipodalCloudConfig(), rng)
    return T_cam, w


def predicted_views(mesh, h5: Path, category: str, bundle, settings, render_cfg, rng, views: int):
    """Render ``views`` table-top views of a real object's canonical ``mesh`` and ``predict`` on each
    -> yields (view, predict result, T_cam_obj_true (4, 4), its grasps in the true canonical frame
    (N, 4, 4) in rank order, their widths (N,), predict's wall seconds)."""
    for view in render_object_views(mesh, views, render_cfg, rng, object_id=object_name(h5), category=category):
        t = time.perf_counter()
        res = predict(ObservedView(view, "given", "given"), category, bundle, settings, rng)
        wall = time.perf_counter() - t
        _, T_cam, w = res.poses()
        T_cam_obj_true = invert(view.T_world_cam) @ view.T_world_obj
        T_true = np.einsum("ij,njk->nik", invert(T_cam_obj_true), T_cam) if len(T_cam) else np.zeros((0, 4, 4))
        yield view, res, T_cam_obj_true, T_true, w, wall


def score_object(h5: Path, category: str, bundle, settings, render_cfg, rng, radius: float, views: int,
                 up: str = "detect", sim_config=None, runner=None, max_scored: int = 40, seed: int = 0,
                 sim_baseline: bool = True) -> list[dict]:
    """Observe one real object ``views`` times, predict, score each view against the labels and,
    with ``sim_config``, in the simulator on the true mesh; the antipodal baseline likewise (its
    simulation only with ``sim_baseline``: it does not depend on the bundle)."""
    spec = settings.base.category(category)
    mesh, T_success, base_rate, up_axis, mesh_src, T_canon_src = canonical_object(h5, spec, up)
    rows = []
    for view, res, T_cam_obj_true, T_true, w, wall in predicted_views(mesh, h5, category, bundle, settings, render_cfg, rng, views):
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


def real_files(roots, split: str = "all") -> list[Path]:
    """The ACRONYM grasp files (``grasps/*.h5``) under ``roots``, sorted, only the objects of the
    simulator split's half ``split`` (``tune`` / ``val``; ``all``: every one); [] when there are none."""
    files = sorted(f for r in roots for f in Path(r).glob("grasps/*.h5"))
    if files and split != "all":
        chosen = set(load_split()[split])
        files = [f for f in files if object_name(f) in chosen]
    return files


def half_of(name: str, split: dict[str, list[str]]) -> str:
    """The half (``tune`` / ``val``) of params/sim_split.yaml that holds object ``name``, else ""."""
    return next((h for h in HALVES if name in split[h]), "")


def run_evaluate_real(settings, cfg: EvaluateRealConfig, render_cfg, category: str, bundle, out_dir: Path) -> dict:
    """Score ``category``'s real objects and write ``out_dir`` atomically: ``rows.parquet``
    (``evaluate_real/v1``), ``report.md`` and, beside it, ``<category>.metrics.json``
    (``{"available", "why_not", "objects", "data", ..., half: summary}`` for the halves with
    objects and ``all``; ``real_summary.summarize``'s fields) -> the metrics. ``settings``: predict's
    (``fgcore.predict.Settings``); ``bundle``: the trained artifacts (``fgcore.predict.Bundle``)."""


    root, why = resolve_root(cfg.root)
    spec = settings.base.category(category)
    files = category_files(root, spec.acronym_prefix, cfg.split, cfg.limit) if root is not None and spec.acronym_prefix else []
    if root is not None and not spec.acronym_prefix:
        why = f"The registry gives {category} no acronym_prefix: no real objects to score."
    elif root is not None and not files:
        why = f"No {spec.acronym_prefix}_*.h5 objects of split {cfg.split!r} under {root}/grasps."
    rows, t0 = [], time.perf_counter()
    if files:
        bundle.require(category)
        split = load_split()
        runner = LocalRunner(settings.base.threads) if cfg.simulate else None
        sim = settings.sim if cfg.simulate else None
        for h5 in tqdm(files, desc=f"evaluate_real {category}", unit="object"):
            rng = make_rng(settings.base, "real_labels", h5.name, 0)
            half = half_of(object_name(h5), split)
            rows += [r | {"half": half} for r in score_object(h5, category, bundle, settings, render_cfg, rng, cfg.radius, cfg.views,
                                                               cfg.up, sim, runner, cfg.max_scored, 0, cfg.simulate_baseline)]
    else:
        log.warning("evaluate_real %s: %s", category, why)
    wall = time.perf_counter() - t0
    predict_s = [r.pop("wall_s") for r in rows]
    summary = summarize_halves(rows)
    metrics = {"available": bool(rows), "why_not": why if not rows else "", "objects": len(files), "views": len(rows),
               "data": {"root": str(root) if root else "", "fingerprint": fingerprint(files) if files else ""},
               "simulated": bool(cfg.simulate and rows), "wall_s": round(wall, 1),
               "mean_predict_s": round(float(np.mean(predict_s)), 3) if rows else None}
    metrics |= {half: s[category] for half, s in summary.items()}
    with atomic_dir(out_dir, SIDECARS) as tmp:
        write_table(rows_to_table(rows), REAL_SCHEMA, tmp / "rows.parquet")
        (tmp / "report.md").write_text(report_section(summary, why))
        write_json(metrics, tmp / "metrics.json")
    return metrics
