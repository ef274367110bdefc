"""Benchmark: pose and completion on real objects, against their true meshes (no grasps, no physics).

``python -m benchmarks.real_completion --split val [--bundle artifacts] [--params params.yaml] [--icp]``
writes benchmarks/results/real_completion.json.

Each real ACRONYM object of ``../shared/data/acronym_more`` (the half ``--split`` of the
simulator's fixed split) is observed once exactly as ``benchmarks.real_labels`` observes it (same
seeds, so the same view), then the bundle's pose network and completion run as in ``predict``
(``ShapeField.from_view``, the mesh of ``infer_geometry``'s settings). Per object, in the camera
frame (mm):

- ``residual_median_mm`` / ``residual_p90_mm``: unsigned distance of the observed depth points to
  the completed surface (does the completion pass through what the camera saw?);
- ``chamfer_mm``: symmetric Chamfer-L1 between the completed mesh and the true mesh
  (``geometry.metrics.surface_metrics``, 10,000 surface samples each), the geometric error a
  grasp on the completed mesh inherits; ``iou``: volumetric IoU with the true mesh
  (``geometry.metrics.iou``, as ``infer_geometry`` reports it);
- ``pose_error_cm``: the estimated object origin against the true one (as real_labels reports it;
  the canonical origin itself does not matter for grasping when the completion follows the view);
- with ``--icp``: ``chamfer_icp_mm``, the Chamfer after aligning the completed mesh to the
  observed points by point-to-plane ICP (open3d, 2 cm correspondence distance), i.e. what a rigid
  pose refinement on the observed points could gain.

The real data is not part of the repository: without it the benchmark exits with status 2.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np
import trimesh

from benchmarks.real_labels import DATA, ROOT, canonical_object, real_files
from fgcore.categories import by_acronym_prefix
from fgcore.config import from_dict, load_params, rng as make_rng
from fgcore.geometry.field import ShapeField
from fgcore.geometry.metrics import iou, surface_metrics, to_camera
from fgcore.geometry.sampling import sample_surface
from fgcore.lazy import lazy
from fgcore.predict import Bundle, load_settings
from fgcore.predict.bundle import load_models
from fgcore.render.config import RenderConfig
from fgcore.render.render import render_object_views
from fgcore.sim.calibrate import object_name
from fgcore.transforms import invert

o3d = lazy("open3d")

OUT = ROOT / "benchmarks" / "results" / "real_completion.json"


def icp_onto(points: np.ndarray, mesh: trimesh.Trimesh, max_distance: float = 0.02, iterations: int = 30) -> np.ndarray:
    """(4, 4) rigid T from point-to-plane ICP of (N, 3) ``points`` onto ``mesh`` (same frame, m):
    T @ points lies on the mesh. Deterministic (the mesh is sampled with a fixed seed)."""
    target = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(sample_surface(mesh, 20000, 0)[0]))
    target.estimate_normals()
    source = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points, np.float64)))
    reg = o3d.pipelines.registration
    r = reg.registration_icp(source, target, max_distance, np.eye(4), reg.TransformationEstimationPointToPlane(),
                             reg.ICPConvergenceCriteria(max_iteration=iterations))
    return np.asarray(r.transformation)


def score_view(view, mesh_true: trimesh.Trimesh, models, settings, icp: bool) -> dict:
    """Pose, completion and their errors for one rendered ``view`` of ``mesh_true`` (canonical)."""
    t = time.perf_counter()
    sf = ShapeField.from_view(view, models.pose, models.completion, n_points=models.pose_n_points,
                              min_points=settings.predict.min_points, res=models.resolution, trunc_voxels=models.trunc_voxels)
    g = settings.geometry
    done = sf.mesh(g.mise_base_resolution, g.mise_steps, g.threshold)
    wall = time.perf_counter() - t
    T_true = invert(view.T_world_cam) @ view.T_world_obj
    done_cam, truth = to_camera(done, sf.T_cam_obj), to_camera(mesh_true, T_true)
    cloud = view.partial_cloud().astype(np.float64)
    cloud = cloud[:: max(1, len(cloud) // 2000)]
    resid = np.abs(trimesh.proximity.signed_distance(done_cam, cloud))
    row = {"object": view.object_id, "view": view.view_id, "n_observed": int(len(cloud)),
           "pose_error_cm": float(100 * np.linalg.norm(sf.T_cam_obj[:3, 3] - T_true[:3, 3])),
           "residual_median_mm": float(1e3 * np.median(resid)), "residual_p90_mm": float(1e3 * np.percentile(resid, 90)),
           "chamfer_mm": 1e3 * surface_metrics(done_cam, truth, 1.0)["chamfer_l1"],
           "iou": iou(sf, mesh_true, T_true, float(np.linalg.norm(mesh_true.extents))), "wall_s": wall}
    if icp:
        row["chamfer_icp_mm"] = 1e3 * surface_metrics(to_camera(done_cam, invert(icp_onto(cloud, done_cam))), truth, 1.0)["chamfer_l1"]
    return row


def summarize(rows: list[dict]) -> dict:
    """Per category and over all: medians and means of the per-object figures."""
    out = {}
    for cat in sorted({r["category"] for r in rows}) + ["all"]:
        rs = [r for r in rows if cat in ("all", r["category"])]
        keys = [k for k in ("chamfer_mm", "chamfer_icp_mm", "iou", "residual_median_mm", "residual_p90_mm", "pose_error_cm") if k in rs[0]]
        out[cat] = {"objects": len(rs), **{f"{k}_median": float(np.median([r[k] for r in rs])) for k in keys},
                    **{f"{k}_mean": float(np.mean([r[k] for r in rs])) for k in keys}}
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bundle", default=str(ROOT / "artifacts"))
    ap.add_argument("--params", default=str(ROOT / "params.yaml"))
    ap.add_argument("--roots", nargs="*", default=[str(DATA / "acronym_more")])
    ap.add_argument("--split", choices=("all", "tune", "val"), default="val")
    ap.add_argument("--seed", type=int, default=0, help="as real_labels' --seed (the same views)")
    ap.add_argument("--icp", action="store_true", help="also score the completion after an ICP alignment to the observed points")
    ap.add_argument("--out", default=str(OUT))
    a = ap.parse_args(argv)
    settings = load_settings(a.params)
    render_cfg = from_dict(RenderConfig, load_params(a.params).get("render"), "render")
    files = real_files(a.roots, a.split)
    if not files:
        print(f"error: no ACRONYM files under {', '.join(a.roots)} (the real data is not part of the repository)")
        return 2
    prefixes = by_acronym_prefix(settings.base.registry)
    bundle = Bundle(Path(a.bundle))
    rows, t0 = [], time.perf_counter()
    for h5 in files:
        cat = prefixes.get(h5.name.split("_")[0])
        if cat is None:
            continue
        mesh = canonical_object(h5, settings.base.category(cat), "detect")[0]
        rng = make_rng(settings.base, "real_labels", h5.name, a.seed)  # real_labels' stream: its first view
        view = next(iter(render_object_views(mesh, 1, render_cfg, rng, object_id=object_name(h5), category=cat)))
        models, _ = load_models(bundle, cat, settings)
        row = {"category": cat, **score_view(view, mesh, models, settings, a.icp)}
        rows.append(row)
        print(f"{row['object']:24s} chamfer {row['chamfer_mm']:5.1f} mm" + (f" (ICP {row['chamfer_icp_mm']:5.1f})" if a.icp else "")
              + f"  observed residual median {row['residual_median_mm']:4.1f} / p90 {row['residual_p90_mm']:5.1f} mm"
              + f"  IoU {row['iou']:.2f}  pose {row['pose_error_cm']:4.2f} cm", flush=True)
    result = {"benchmark": "real_completion", "bundle": a.bundle, "params": a.params, "split": a.split, "seed": a.seed, "icp": a.icp,
              "objects": len(rows), "wall_s": time.perf_counter() - t0, "machine": platform.processor() or platform.machine(),
              "summary": summarize(rows), "rows": rows}
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps(result, indent=1) + "\n")
    for cat, s in result["summary"].items():
        print(f"{cat:7s} objects {s['objects']:2d}  chamfer median {s['chamfer_mm_median']:.1f} mm"
              + (f" (ICP {s['chamfer_icp_mm_median']:.1f})" if a.icp else "")
              + f"  IoU median {s['iou_median']:.2f}  residual p90 median {s['residual_p90_mm_median']:.1f} mm")
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
