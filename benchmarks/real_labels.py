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
The same scoring runs as the ``evaluate_real`` DVC stage (``fgcore.evaluation.real``).
"""

from __future__ import annotations

import argparse
import json
import logging
import platform
import time
from pathlib import Path

# The scoring lives in fgcore (the evaluate_real stage runs it too); re-exported for older callers.
from fgcore.evaluation.real import (antipodal_baseline, canonical_object, label_scores, pairwise_distance,  # noqa: F401
                                    real_files, score_object, sim_scores)
from fgcore.evaluation.real_summary import markdown, method_summary, summarize  # noqa: F401

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "real_labels.json"
DATA = ROOT.parent / "shared" / "data"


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
