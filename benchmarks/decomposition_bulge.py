"""Diagnostic: how far the simulator's convex parts of an object reach beyond its mesh.

A convex part of a curved thin wall spans the chord of the wall's inner arc, so on a cavity (a
mug's or bowl's inside) the parts bulge into the free space. The simulator's start test lets the
hand 1 mm into the parts (``sim.collision_margin`` 6 mm, ``sim.penetration_tolerance`` 7 mm), so
wherever the parts bulge by b a hand must clear the true wall by about b - 1 mm to start free.
For the test objects of the augment stage (or ``--split``), decomposes each mesh with the
``sim`` section of params.yaml (cached: ``$FUNCGRASP_CACHE``), samples the parts' surfaces and
records the signed distance of those samples outside the mesh (m; > 0 = outside). Writes JSON::

    nice .venv/bin/python -m benchmarks.decomposition_bulge --out benchmarks/results/decomposition_bulge.json
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import numpy as np
import trimesh

from fgcore.artifacts import write_json
from fgcore.config import load_stage
from fgcore.dataset.objects import accepted, load_mesh, read_objects
from fgcore.sim import SimConfig, object_spec
from fgcore.sim.decompose import load_parts

QUANTILES = (50, 95, 99, 100)


def bulge(mesh: trimesh.Trimesh, config: SimConfig, n: int, seed: int) -> dict:
    """Quantiles (m) of the signed distance outside ``mesh`` of ``n`` points on its parts' surfaces."""
    parts = trimesh.util.concatenate([trimesh.Trimesh(v, f, process=False) for v, f in load_parts(object_spec(mesh, config).decomposition)])
    pts, _ = trimesh.sample.sample_surface(parts, n, seed=seed)
    outside = -trimesh.proximity.signed_distance(mesh, pts)  # trimesh: > 0 inside
    q = np.percentile(outside, QUANTILES)
    return {f"p{k}" if k < 100 else "max": float(v) for k, v in zip(QUANTILES, q)} | {"share_over_2mm": float((outside > 0.002).mean())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", default="artifacts/augment/objects.parquet")
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("--split", default="test")
    ap.add_argument("--per-category", type=int, default=4, help="objects per category (first by id; 0 = all)")
    ap.add_argument("--points", type=int, default=20000)
    ap.add_argument("--threshold", type=float, default=None, help="override sim.decomposition_threshold")
    ap.add_argument("--max-hulls", type=int, default=None, help="override sim.max_convex_hulls")
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    _, config = load_stage(args.params, "sim", SimConfig)
    if args.threshold is not None:
        config = dataclasses.replace(config, decomposition_threshold=args.threshold)
    if args.max_hulls is not None:
        config = dataclasses.replace(config, max_convex_hulls=args.max_hulls)
    table = read_objects(args.objects)
    rows, summary = [], {}
    for category in sorted(set(table.column("category").to_pylist())):
        objs = sorted(accepted(table, category, args.split), key=lambda r: r["object_id"])
        objs = objs[: args.per_category] if args.per_category else objs
        for k, row in enumerate(objs):
            rows.append({"object_id": row["object_id"], "category": category} | bulge(load_mesh(row), config, args.points, k))
            print(f"{row['object_id']:28s} " + " ".join(f"{key} {v * 1000:5.2f}" for key, v in rows[-1].items() if key.startswith(("p", "max"))) + " mm")
        mine = [r for r in rows if r["category"] == category]
        summary[category] = {key: float(np.median([r[key] for r in mine])) for key in mine[0] if key not in ("object_id", "category")}
    result = {"decomposition_threshold": config.decomposition_threshold, "max_convex_hulls": config.max_convex_hulls,
              "split": args.split, "points": args.points, "median_over_objects": summary, "objects": rows}
    if args.out:
        write_json(result, Path(args.out))


if __name__ == "__main__":
    main()
