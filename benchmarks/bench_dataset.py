"""Dataset benchmarks: the augment stage of the default profile and per-object generation cost.

``python -m benchmarks.bench_dataset`` writes benchmarks/results/dataset.json:

1. ``augment_default``: ``funcgrasp augment`` on params.yaml into a temporary folder: wall and
   CPU seconds, object count, output size. Target: well under 60 s on 2 cores.
2. ``generate``: per category, mean/max seconds to sample and build one base shape (revolve,
   booleans, checks), mean faces; and ``augment_variant``: seconds per taper/stretch variant
   (map, canonical vertex order, PLY bytes); ``voxel_remesh_128``: seconds, faces and volume
   ratio of the real-data re-mesh (``repair.voxel_remesh`` at 128 voxels) on a procedural mug.
"""

from __future__ import annotations

import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "dataset.json"


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def bench_stage() -> dict:
    exe = str(Path(sys.executable).with_name("funcgrasp"))
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "augment"
        cpu0, t0 = _children_cpu(), time.perf_counter()
        subprocess.run([exe, "augment", "--params", str(ROOT / "params.yaml"), "--out", str(out)], check=True,
                       cwd=ROOT, capture_output=True)
        wall, cpu = time.perf_counter() - t0, _children_cpu() - cpu0
        metrics = json.loads((out / "metrics.json").read_text())
        size = sum(p.stat().st_size for p in out.rglob("*") if p.is_file())
    return {"wall_s": round(wall, 2), "cpu_s": round(cpu, 2), "objects": metrics["objects"],
            "output_mib": round(size / 2**20, 1), "target_wall_s": 60}


def bench_generate(n: int = 6) -> dict:
    from fgcore.dataset import augment, procedural
    from fgcore.dataset.pipeline import _ply_bytes
    from fgcore.dataset.shapes import canonical_order

    out: dict = {}
    for category in ("mug", "bowl", "bottle"):
        times, faces = [], []
        for i in range(n):
            t0 = time.perf_counter()
            g = procedural.generate(category, np.random.default_rng(i))
            times.append(time.perf_counter() - t0)
            faces.append(len(g.mesh.faces))
        out[category] = {"mean_s": round(float(np.mean(times)), 4), "max_s": round(float(np.max(times)), 4),
                         "faces_mean": int(np.mean(faces))}
    g = procedural.generate("mug", np.random.default_rng(0))
    t0 = time.perf_counter()
    for taper, stretch in augment.MUG_BOWL_VARIANTS:
        m, _ = augment.augment(g.mesh, taper, stretch, g.keypoints)
        _ply_bytes(canonical_order(m))
    out["augment_variant_s"] = round((time.perf_counter() - t0) / len(augment.MUG_BOWL_VARIANTS), 4)
    from fgcore.dataset.repair import voxel_remesh

    voxel_remesh(g.mesh, 32)  # import open3d before timing
    t0 = time.perf_counter()
    r = voxel_remesh(g.mesh, 128)
    out["voxel_remesh_128"] = {"s": round(time.perf_counter() - t0, 3), "faces": len(r.faces),
                               "volume_ratio": round(float(r.volume / g.mesh.volume), 3)}
    return out


def main() -> None:
    result = {"generate": bench_generate(), "augment_default": bench_stage()}
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(result, indent=2, sort_keys=True) + "\n")
    print(json.dumps(result, indent=2, sort_keys=True))


if __name__ == "__main__":
    main()
