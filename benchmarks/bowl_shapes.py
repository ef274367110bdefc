"""Diagnostic: how deep and how filled bowls and mugs are, procedural against real.

Two numbers per vessel (``bowl_profile``): the depth ratio (height over the smaller horizontal
extent of the bounding box; a bowl's rim diameter) and the fill level (where a ray cast down near
the axis first meets the surface, as a share of the height above the bottom: ~0.1 for an empty
bowl or mug, whose ray meets the cavity's bottom; ~1 for one with a lid or contents flush with the
rim). For each of the bowl and the mug: the procedural ones (a fresh seeded draw of
``--procedural`` of them from ``fgcore.dataset.procedural``), ShapeNetCore's
(``../shared/data/shapenet``, y up) and, for information only (they are the real test objects,
not a source of settings), the ACRONYM ones of ``../shared/data/acronym_more`` with their half of
the fixed split. With ``--real-labels``, splits those ``benchmarks.real_labels`` results of the
real mugs and bowls into filled and empty ones. Writes JSON::

    .venv/bin/python -m benchmarks.bowl_shapes --out benchmarks/results/bowl_shapes.json \
        --real-labels benchmarks/results/real_labels_{tune,val}_22dec_b.json

Settings drawn from it come from the ShapeNetCore figures, never the ACRONYM ones: the 22 Dec
2026 experiment with filled mugs (2/5) and bowls (1/5) and bowl depths of 0.2-0.65 (commit
57b78cb, measured and reverted; docs/dataset.md) took them from here.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import trimesh

from fgcore.artifacts import write_json

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
FILLED = 0.5
"""A bowl counts as filled where its fill level is above this."""


def bowl_profile(mesh: trimesh.Trimesh, up: int = 2, ring: float = 0.35, rays: int = 6) -> tuple[float, float]:
    """(fill level, depth ratio) of a bowl ``mesh`` whose opening faces +``up`` (0, 1, 2 = x, y, z).

    Rays are cast down (-up) from above the mesh at the bounding box's axis and at ``rays``
    points on a ring of ``ring`` times the rim radius around it; each ray's first hit height
    above the mesh's bottom, over the mesh's height, and the median of those is the fill level
    (a ray that misses counts as 0). Depth ratio: height / the smaller horizontal extent."""
    lo, hi = mesh.bounds
    axes = [i for i in range(3) if i != up]
    height = float(hi[up] - lo[up])
    radius = 0.5 * float(min(hi[axes] - lo[axes]))
    centre = 0.5 * (lo + hi)
    angles = np.linspace(0.0, 2 * np.pi, rays, endpoint=False)
    offsets = np.concatenate([[[0.0, 0.0]], ring * radius * np.stack([np.cos(angles), np.sin(angles)], axis=1)])
    origins = np.tile(centre, (len(offsets), 1))
    origins[:, axes[0]] += offsets[:, 0]
    origins[:, axes[1]] += offsets[:, 1]
    origins[:, up] = hi[up] + 0.1 * height + 1e-3
    direction = np.zeros((len(origins), 3))
    direction[:, up] = -1.0
    loc, index_ray, _ = mesh.ray.intersects_location(origins, direction, multiple_hits=False)
    levels = np.zeros(len(origins))
    levels[index_ray] = (loc[:, up] - lo[up]) / height
    return float(np.median(levels)), height / (2 * radius)


def summary(profiles: list[tuple[float, float]]) -> dict:
    """Counts and quantiles (5, 25, 50, 75, 95 %) of fill levels and depth ratios."""
    if not profiles:
        return {"n": 0}
    fill, ratio = np.array(profiles).T
    q = [5, 25, 50, 75, 95]
    return {"n": len(fill), "filled": int((fill > FILLED).sum()), "filled_share": float((fill > FILLED).mean()),
            "depth_ratio_quantiles": dict(zip(map(str, q), np.percentile(ratio, q).round(3).tolist())),
            "depth_ratio_min": float(ratio.min()), "depth_ratio_max": float(ratio.max()),
            "fill_quantiles": dict(zip(map(str, q), np.percentile(fill, q).round(3).tolist()))}


CATEGORIES = ("bowl", "mug")


def procedural_profiles(category: str, n: int, seed: int) -> list[tuple[float, float]]:
    from fgcore.dataset import procedural

    return [bowl_profile(procedural.generate(category, np.random.default_rng([seed, i])).mesh) for i in range(n)]


def shapenet_profiles(root: Path, synset: str) -> list[tuple[float, float]]:
    files = sorted((root / synset).glob("*/models/model_normalized.obj"))
    return [bowl_profile(trimesh.load(f, force="mesh"), up=1) for f in files]


def acronym_profiles(root: Path, category: str) -> dict[str, dict]:
    import benchmarks.real_labels as rl
    from fgcore.predict import load_settings
    from fgcore.sim.calibrate import load_split, object_name

    spec = load_settings(ROOT / "params.yaml").base.category(category)
    split = load_split()
    out = {}
    for h5 in sorted((root / "grasps").glob(f"{spec.acronym_prefix}_*.h5")):
        key = object_name(h5)
        fill, ratio = bowl_profile(rl.canonical_object(h5, spec, "detect")[0])
        out[key] = {"half": "tune" if key in split["tune"] else "val", "fill": round(fill, 3), "depth_ratio": round(ratio, 3)}
    return out


def by_fill(rows: list[dict], fills: dict[str, float]) -> dict:
    """``benchmarks.real_labels`` rows of objects with a fill level in ``fills`` (object ->
    level), split into filled (> FILLED) and empty -> {group: {objects, coverage (mean),
    grasps_per_view (mean), sim_omni (mean over views with a simulated score)}}."""
    out = {}
    for group in ("filled", "empty"):
        rs = [r for r in rows if r["object"] in fills and (fills[r["object"]] > FILLED) == (group == "filled")]
        sims = [r["sim_success"] for r in rs if r.get("sim_success") is not None]
        out[group] = {"objects": len(rs), "coverage": float(np.mean([r["coverage"] for r in rs])) if rs else None,
                      "grasps_per_view": float(np.mean([r["n_pred"] for r in rs])) if rs else None,
                      "sim_omni": float(np.mean(sims)) if sims else None}
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--procedural", type=int, default=200, help="procedural objects to draw per category")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--shapenet", default=str(DATA / "shapenet" / "ShapeNetCore.v2"))
    ap.add_argument("--acronym", default=str(DATA / "acronym_more"))
    ap.add_argument("--real-labels", nargs="*", default=[], help="benchmarks.real_labels JSON files to split by the fill levels of their mugs and bowls")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "bowl_shapes.json"))
    a = ap.parse_args(argv)
    for path in a.real_labels:
        if not Path(path).is_file():
            raise SystemExit(f"error: --real-labels {path}: no such file")
    from fgcore.categories import BUILTIN

    t = time.perf_counter()
    report: dict = {"benchmark": "bowl_shapes", "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "filled_above": FILLED}
    for cat in CATEGORIES:
        r = report[cat] = {"procedural": summary(procedural_profiles(cat, a.procedural, a.seed))}
        if Path(a.shapenet).is_dir():
            r["shapenet"] = summary(shapenet_profiles(Path(a.shapenet), BUILTIN[cat].shapenet_synset))
        if Path(a.acronym).is_dir():
            per = acronym_profiles(Path(a.acronym), cat)
            r["acronym_more"] = summary([(v["fill"], v["depth_ratio"]) for v in per.values()]) | {"objects": per}
        for k, v in r.items():
            if v["n"]:
                print(f"{cat:5s} {k:12s} n {v['n']:3d}  filled {v.get('filled')}  depth ratio 5-95 %: "
                      f"{v['depth_ratio_quantiles']['5']}-{v['depth_ratio_quantiles']['95']}")
    fills = {k: v["fill"] for cat in CATEGORIES for k, v in report[cat].get("acronym_more", {}).get("objects", {}).items()}
    for path in a.real_labels:
        rows = json.loads(Path(path).read_text()).get("rows")
        if not isinstance(rows, list):
            raise SystemExit(f"error: --real-labels {path}: not a benchmarks.real_labels result (no 'rows' list)")
        split = report.setdefault("real_labels_by_fill", {})[Path(path).name] = by_fill(rows, fills)
        for group, v in split.items():
            if not v["objects"] or v["sim_omni"] is None:
                print(f"{Path(path).name}: {group:6s} mugs and bowls {v['objects']:2d}")
                continue
            print(f"{Path(path).name}: {group:6s} mugs and bowls {v['objects']:2d}  coverage {v['coverage']:.3f}  "
                  f"grasps/view {v['grasps_per_view']:.0f}  sim omni {v['sim_omni']:.3f}")
    report["wall_s"] = time.perf_counter() - t
    write_json(report, a.out)
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
