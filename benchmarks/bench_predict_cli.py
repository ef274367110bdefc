"""``funcgrasp predict`` from the shell, the way a robot's script calls it: one process per frame.

``python -m benchmarks.bench_predict_cli [--bundle artifacts] [--params params.yaml] [--categories mug,bowl,bottle]``
writes benchmarks/results/predict_cli.json.

For each category the demo frame (``fgcore.predict_demo``: an unseen procedural object on a table,
depth and intrinsics only, so segmentation and the table fit run) is predicted by a new
``funcgrasp predict`` process three times, each time on a machine-fresh convex-decomposition cache
(``$FUNCGRASP_CACHE`` a new empty folder), as on a robot that received the bundle:

- ``without_carried``: a copy of the bundle without fit_source's ``decomp/`` (the source object is
  decomposed again in the process, as before fit_source carried it);
- ``bundle``: the bundle as it is (fit_source's ``decomp/`` seeds the cache);
- ``again``: the same frame once more with the cache the ``bundle`` run filled (every decomposition
  cached: what is left is start-up, imports and the pipeline's own steps);
- ``new_object``: another object's frame (``demo_scene(seed=NEW_SEED)``) with that cache, as on a
  robot that has run ``predict`` before: the source's preparation (``fgcore.predict.source_cache``)
  and decomposition are cached, the new completed mesh's decomposition is not.

Wall seconds of the whole process (imports included), the pipeline's own step timings
(``timings.json`` of the output), the writing of the outputs (``write_s``, from the printed
summary) and what is left (``startup_and_imports_s``: interpreter, imports, settings) are recorded. Target: <= 8 s per frame from the command line
(the performance issue).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "predict_cli.json"
TARGET_S = 8.0
NEW_SEED = 424242
def copy_bundle(src: Path, dest: Path, categories: list[str], carried: bool) -> Path:
    """Copy the stage folders of bundle ``src`` that ``predict`` reads for ``categories``
    (``fgcore.predict.Bundle.files``) into ``dest``; without ``carried`` the copies lack ``decomp/``."""
    from fgcore.predict import Bundle

    folders = {path.parent.relative_to(src) for c in categories for path, _ in Bundle(src).files(c).values()}
    for rel in sorted(folders):
        shutil.copytree(src / rel, dest / rel, ignore=None if carried else shutil.ignore_patterns("decomp"))
    return dest


def run_predict(category: str, demo: Path, bundle: Path, params: Path, out: Path, cache: Path) -> dict:
    """One ``funcgrasp predict`` process on the demo frame -> wall seconds, exit status, step timings."""
    cmd = [sys.executable, "-m", "fgcore.cli", "predict", "--category", category, "--depth", str(demo / "depth.png"),
           "--intrinsics", str(demo / "intrinsics.json"), "--bundle", str(bundle), "--params", str(params), "--out", str(out)]
    env = dict(os.environ, FUNCGRASP_CACHE=str(cache))
    t = time.perf_counter()
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t
    steps = json.loads((out / "timings.json").read_text()) if (out / "timings.json").is_file() else {}
    m = re.search(r"time per step \(s\):.*\bwrite ([0-9.]+)", proc.stdout)  # the CLI times the writing after timings.json
    write = float(m.group(1)) if m else None
    rest = wall - steps["total"] - write if write is not None and "total" in steps else None
    return {"wall_s": wall, "returncode": proc.returncode, "steps_s": steps, "write_s": write,
            "startup_and_imports_s": rest,  # wall minus the pipeline's steps and the writing: interpreter, imports, settings
            "load_avg_1min": os.getloadavg()[0],
            **({"stderr_tail": proc.stderr[-500:]} if proc.returncode else {})}


def main(argv: list[str] | None = None) -> dict:
    from fgcore.artifacts import write_json
    from fgcore.predict_demo import demo_scene, write_demo

    ap = argparse.ArgumentParser(description="funcgrasp predict from the shell, one process per frame")
    ap.add_argument("--bundle", default=str(ROOT / "artifacts"))
    ap.add_argument("--params", default=str(ROOT / "params.yaml"))
    ap.add_argument("--categories", default="mug,bowl,bottle")
    ap.add_argument("--out", default=str(OUT))
    a = ap.parse_args(argv)
    result = {"benchmark": "predict_cli", "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "cpus": os.cpu_count(),
              "bundle": a.bundle, "target_s": TARGET_S, "categories": {}}
    with tempfile.TemporaryDirectory(prefix="bench_predict_cli_") as tmp:
        tmp = Path(tmp)
        categories = [c for c in a.categories.split(",") if c]
        bundles = {"bundle": copy_bundle(Path(a.bundle), tmp / "bundle", categories, True),
                   "without_carried": copy_bundle(Path(a.bundle), tmp / "without_carried", categories, False)}
        for category in categories:
            demo = tmp / f"demo_{category}"
            write_demo(demo, demo_scene(category))
            runs = {}
            for name in ("without_carried", "bundle"):
                cache = tmp / f"cache_{category}_{name}"
                runs[name] = run_predict(category, demo, bundles[name], Path(a.params), tmp / f"out_{category}_{name}", cache)
            runs["again"] = run_predict(category, demo, bundles["bundle"], Path(a.params), tmp / f"out_{category}_again",
                                        tmp / f"cache_{category}_bundle")
            other = tmp / f"demo_{category}_new"
            write_demo(other, demo_scene(category, seed=NEW_SEED))
            runs["new_object"] = run_predict(category, other, bundles["bundle"], Path(a.params), tmp / f"out_{category}_new",
                                             tmp / f"cache_{category}_bundle")
            runs["meets_target_new_machine"] = bool(runs["bundle"]["wall_s"] <= TARGET_S)
            runs["meets_target_new_object"] = bool(runs["new_object"]["wall_s"] <= TARGET_S)
            result["categories"][category] = runs
            print(category, {k: round(v["wall_s"], 1) for k, v in runs.items() if isinstance(v, dict)}, flush=True)
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    write_json(result, Path(a.out))
    print(f"wrote {a.out}")
    return result


if __name__ == "__main__":
    main()
