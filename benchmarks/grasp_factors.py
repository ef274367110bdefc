"""What separates FuncGrasp's simulated successes from its failures in Table I.

``python -m benchmarks.grasp_factors [--artifacts artifacts] [--out benchmarks/results/grasp_factors.json]``

Reads the evaluate stage's verdicts (``evaluate/results.parquet``: FuncGrasp, executed through
the estimated pose) and, for each scored grasp, its row in ``transfer/<category>/grasps/<view>/
funcgrasp.parquet`` and the completed mesh it was inferred on
(``infer_geometry/<category>/meshes/<view>.ply``). Per category it reports the success rate by
quintile of the NSGF's confidence, the opening width and the grasp height, and by bins of the
friction-cone angle (``fgcore.nsgf.surface.contact_angles`` on the completed mesh: the larger
angle between the closing axis and a contact's normal), plus the failure reasons. No physics is
run: this only regroups the stage's own verdicts, so it is a diagnostic, not a benchmark of speed.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import trimesh

from fgcore import gripper
from fgcore.nsgf.surface import closest_fn, contact_angles

ROOT = Path(__file__).resolve().parents[1]
ANGLE_BINS = (0.0, 10.0, 20.0, 30.0, 45.0, 90.01)


def scored_grasps(artifacts: Path, category: str) -> list[dict]:
    """FuncGrasp's executed verdicts of ``category`` joined with their grasps (object frame)."""
    rows = [r for r in pq.read_table(artifacts / "evaluate" / "results.parquet").to_pylist()
            if r["method"] == "funcgrasp" and r["mode"] == "executed" and r["category"] == category and r["grasp_index"] >= 0]
    tables: dict[str, tuple[list[dict], object]] = {}
    out = []
    for r in rows:
        key = r["view_id"].replace("/", "__")
        if key not in tables:
            grasps = pq.read_table(artifacts / "transfer" / category / "grasps" / key / "funcgrasp.parquet").to_pylist()
            mesh = trimesh.load(artifacts / "infer_geometry" / category / "meshes" / f"{key}.ply", process=False)
            tables[key] = (grasps, closest_fn(mesh))
        grasps, closest = tables[key]
        g = grasps[r["grasp_index"]]
        T = np.asarray(g["T_obj_gripper"], dtype=np.float64).reshape(4, 4)
        angle = contact_angles(closest, gripper.contacts(T[None], np.array([g["width"]])))[0]
        out.append({"success": bool(r["success"]), "reason": r["reason"], "confidence": float(g["confidence"]),
                    "width": float(g["width"]), "height": float(T[2, 3]), "angle_deg": float(angle)})
    return out


def _by_quintile(values: np.ndarray, success: np.ndarray) -> list[dict]:
    edges = np.quantile(values, np.linspace(0, 1, 6))
    bins = np.clip(np.searchsorted(edges, values, side="right") - 1, 0, 4)
    return [{"from": float(edges[i]), "to": float(edges[i + 1]), "n": int((bins == i).sum()),
             "success": float(success[bins == i].mean()) if (bins == i).any() else None} for i in range(5)]


def summarize(grasps: list[dict]) -> dict:
    """Success by quintile (confidence, width, height), by friction-cone angle bin, and reasons."""
    s = np.array([g["success"] for g in grasps], dtype=bool)
    angle = np.array([g["angle_deg"] for g in grasps])
    out = {"n": len(grasps), "success": float(s.mean()) if len(s) else None,
           "reasons": dict(Counter(g["reason"] for g in grasps).most_common())}
    if not grasps:
        return out
    for name in ("confidence", "width", "height"):
        out[f"by_{name}_quintile"] = _by_quintile(np.array([g[name] for g in grasps]), s)
    out["by_contact_angle"] = [{"from": lo, "to": min(hi, 90.0), "n": int(m.sum()), "success": float(s[m].mean()) if m.any() else None}
                               for lo, hi in zip(ANGLE_BINS[:-1], ANGLE_BINS[1:]) for m in [(angle >= lo) & (angle < hi)]]
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--artifacts", default=str(ROOT / "artifacts"))
    ap.add_argument("--categories", nargs="*", default=["mug", "bowl", "bottle"])
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "grasp_factors.json"))
    a = ap.parse_args(argv)
    artifacts = Path(a.artifacts)
    if not (artifacts / "evaluate" / "results.parquet").is_file():
        print(f"error: {artifacts / 'evaluate' / 'results.parquet'}: missing (run `dvc repro evaluate` first)")
        return 2
    result = {"benchmark": "grasp_factors", "artifacts": str(artifacts), "categories": {}}
    for cat in a.categories:
        result["categories"][cat] = summarize(scored_grasps(artifacts, cat))
        c = result["categories"][cat]
        print(f"{cat}: {c['n']} grasps, success {c['success']:.3f}; by contact angle: "
              + ", ".join(f"[{b['from']:.0f},{b['to']:.0f}) {b['n']} {b['success'] if b['success'] is None else round(b['success'], 2)}"
                          for b in c.get("by_contact_angle", [])))
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps(result, indent=1) + "\n")
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
