"""Benchmark: the import chain of one ``funcgrasp predict`` process, in fresh interpreters.

``python -m benchmarks.bench_predict_imports [--repeats 5] [--root .] [--bundle artifacts] [--out benchmarks/results/predict_imports.json]``

Each repeat starts a new interpreter in ``--root`` (a checkout: pass another one, e.g. a git
worktree of an older commit, with ``--root`` to compare code on the same machine, alternating
runs by hand) that imports what a predict process imports before its first step and during it:
``fgcore.predict``, torch and ``fgcore.transfer.pipeline`` (loaded before the clock of
``predict`` starts), one ``read_table`` of a bundle Parquet file (as the bundle loading does) and
open3d through ``fgcore.lazy`` (the table fit and the mesh decimation). Recorded per repeat: wall
seconds, and whether pandas and dash (Plotly's viewer) were imported on the way.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "predict_imports.json"

CHAIN = """
import json, sys, time
t = time.perf_counter()
import fgcore.predict.core as core
from fgcore.lazy import loaded
loaded(core.torch); loaded(core.pipeline)
from fgcore.artifacts import read_table
from fgcore.schemas import GRASPS_SCHEMA
read_table({path!r}, GRASPS_SCHEMA)
core.o3d.geometry
print(json.dumps({{"wall_s": time.perf_counter() - t, "pandas": "pandas" in sys.modules, "dash": "dash" in sys.modules}}))
"""


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description="the import chain of a predict process")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--root", default=str(ROOT), help="checkout whose fgcore is imported")
    ap.add_argument("--bundle", default=str(ROOT / "artifacts"))
    ap.add_argument("--out", default=str(OUT))
    a = ap.parse_args(argv)
    table = Path(a.bundle) / "annotate_source" / "mug" / "source_grasps.parquet"
    if not table.is_file():
        raise SystemExit(f"{table}: not found (run `dvc repro annotate_source` or pass --bundle)")
    env = dict(os.environ, PYTHONPATH=str(Path(a.root).resolve()))
    runs = []
    for _ in range(a.repeats):
        out = subprocess.run([sys.executable, "-c", CHAIN.format(path=str(table))], cwd=a.root, env=env,
                             capture_output=True, text=True, check=True).stdout
        runs.append({**json.loads(out.strip().splitlines()[-1]), "load_avg_1min": os.getloadavg()[0]})
        print(f"{runs[-1]['wall_s']:.2f} s", flush=True)
    walls = sorted(r["wall_s"] for r in runs)
    result = {"benchmark": "predict_imports", "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
              "cpus": os.cpu_count(), "root": str(Path(a.root).resolve()), "runs": runs,
              "median_s": walls[len(walls) // 2]}
    from fgcore.artifacts import write_json

    write_json(result, Path(a.out))  # makes the folder
    print(f"median {result['median_s']:.2f} s; wrote {a.out}")
    return result


if __name__ == "__main__":
    main()
