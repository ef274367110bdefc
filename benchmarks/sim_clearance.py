"""Diagnostic: FleX and simulator success by the fingers' clearance at the fully open start.

Reads the per-grasp verdicts of a calibration run (``python -m fgcore.sim.calibrate --dump DIR``)
and measures, for each grasp, the smallest distance between either finger and the object's convex
parts at the fully open start, with Bullet's default ~1 mm margin (``collision_margin=0``), i.e.
about the clearance to the parts themselves. Prints success rates per clearance band and writes
them to JSON. Run::

    nice .venv/bin/python -m fgcore.sim.calibrate --split tune --n-per-object 300 --seed 2 --dump /tmp/dump
    nice .venv/bin/python -m benchmarks.sim_clearance /tmp/dump --per-object 150 --out benchmarks/results/sim_clearance.json
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

BANDS = (-1.0, 0.001, 0.003, 0.006, 0.01, 0.02, 0.05, 1.0)


def clearances(obj, index: np.ndarray) -> np.ndarray:
    """(K,) smallest finger-object distance (m) at the open start of the ACRONYM grasps ``index``."""
    from fgcore.acronym import load_acronym_mesh, read_acronym
    from fgcore.sim import GraspSimulator, SimConfig, object_spec
    from fgcore.sim.hand import LEFT_FINGER, RIGHT_FINGER

    cfg = SimConfig(collision_margin=0.0)
    g, mesh = read_acronym(obj.path), load_acronym_mesh(obj.path)
    sim = GraspSimulator(object_spec(mesh, cfg), cfg)
    out = []
    try:
        for i in index:
            sim.penetration(g.transforms[i])
            d = [min([c[8] for c in sim.p.getClosestPoints(sim.hand, sim.obj, 0.05, linkIndexA=link)] or [0.05])
                 for link in (LEFT_FINGER, RIGHT_FINGER)]
            out.append(min(d))
    finally:
        sim.close()
    return np.asarray(out)


def main() -> None:
    from fgcore.artifacts import write_json
    from fgcore.sim.calibrate import find_objects

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dump", help="folder of <object>.npz from calibrate --dump")
    ap.add_argument("--per-object", type=int, default=150)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    objs = {o.name: o for o in find_objects()}
    C, F, S = [], [], []
    for f in sorted(Path(args.dump).glob("*.npz")):
        z = np.load(f)
        k = slice(0, args.per_object)
        C.append(clearances(objs[f.stem], z["index"][k]))
        F.append(z["flex"][k])
        S.append(z["sim"][k])
    C, F, S = map(np.concatenate, (C, F, S))
    rows = {}
    for lo, hi in zip(BANDS[:-1], BANDS[1:]):
        m = (C >= lo) & (C < hi)
        if m.any():
            name = f"{max(lo, 0) * 1000:.0f}-{hi * 1000:.0f} mm" if hi < 1 else f">= {lo * 1000:.0f} mm"
            rows[name] = {"n": int(m.sum()), "flex_success": float(F[m].mean()), "sim_success": float(S[m].mean()),
                          "agreement": float((F[m] == S[m]).mean())}
            print(f"{name:>10s} n {m.sum():5d} FleX {F[m].mean():.2f} sim {S[m].mean():.2f} agreement {(F[m] == S[m]).mean():.3f}")
    if args.out:
        write_json({"dump": str(args.dump), "per_object": args.per_object, "bands": rows}, args.out)


if __name__ == "__main__":
    main()
