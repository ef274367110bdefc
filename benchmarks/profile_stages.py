"""Per-stage profile of ``dvc repro``: wall, CPU, peak memory and top functions of every stage.

Run: ``python -m benchmarks.profile_stages [--no-force] [--warm-cache] [-s] [targets ...]``; writes
``benchmarks/results/stages.json`` (``--out``) and prints a Markdown table. It runs ``dvc repro``
(``--force`` by default, so every stage runs) in this checkout with ``FUNCGRASP_PROFILE_DIR`` set,
so each stage's ``funcgrasp`` command records itself (``fgcore.stage_profile``: wall, CPU of the
process and its workers, peak RSS, py-spy samples when ``py-spy`` is installed, ``pip install
py-spy`` or ``.[bench]``), and, by default, with an empty convex-decomposition cache
(``FUNCGRASP_CACHE`` a new temporary folder), as on a fresh clone. A forced repro of the default
profile rewrites the same outputs (wall-clock fields aside) and takes about as long as
``make repro`` minus the install. Not part of ``benchmarks.run`` (it is the whole DAG).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from fgcore.stage_profile import ENV_DIR, ENV_RATE, top_functions

ROOT = Path(__file__).resolve().parents[1]


def collect(prof_dir: Path, n_top: int = 12) -> list[dict]:
    """The stage records of ``prof_dir`` in the order they ran, each with its top functions."""
    out = []
    for path in sorted(prof_dir.glob("*.json"), key=lambda p: p.stat().st_mtime):
        rec = json.loads(path.read_text())
        raw = prof_dir / f"{rec['stage']}.pyspy.txt"
        if raw.is_file():
            rec["top"] = top_functions(raw, n_top)
        out.append(rec)
    return out


def markdown(stages: list[dict], total_s: float) -> str:
    """A table of the stages (wall, CPU, CPU/wall, peak RSS, top self function)."""
    lines = ["| stage | wall s | CPU s | CPU/wall | peak RSS MB | share of wall | top function (self share of samples) |",
             "|---|---|---|---|---|---|---|"]
    for r in stages:
        cpu = r["cpu_user_s"] + r["cpu_system_s"]
        top = r.get("top", {}).get("self") or [["-", 0.0]]
        lines.append(f"| {r['stage']} | {r['wall_s']:.1f} | {cpu:.1f} | {cpu / max(r['wall_s'], 1e-9):.2f} | "
                     f"{r['peak_rss_mb']:.0f} | {100 * r['wall_s'] / max(total_s, 1e-9):.1f} % | {top[0][0]} ({100 * top[0][1]:.0f} %) |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("targets", nargs="*", help="dvc repro targets (default: the whole DAG)")
    ap.add_argument("--no-force", action="store_true", help="run only the stages dvc finds changed")
    ap.add_argument("--single-item", "-s", action="store_true", help="only the named targets, not their upstream stages")
    ap.add_argument("--warm-cache", action="store_true", help="keep the user's decomposition cache")
    ap.add_argument("--rate", type=int, default=50, help="py-spy samples per second")
    ap.add_argument("--out", default=str(ROOT / "benchmarks/results/stages.json"))
    args = ap.parse_args(argv)

    prof_dir = Path(tempfile.mkdtemp(prefix="fg_profile_"))
    env = dict(os.environ, **{ENV_DIR: str(prof_dir), ENV_RATE: str(args.rate)})
    cache = None
    if not args.warm_cache:
        cache = tempfile.mkdtemp(prefix="fg_cache_")
        env["FUNCGRASP_CACHE"] = cache
    cmd = ["dvc", "repro", *([] if args.no_force else ["--force"]), *(["--single-item"] if args.single_item else []), *args.targets]
    load = os.getloadavg()[0]
    print(f"running {' '.join(cmd)} (profiles in {prof_dir}, decomposition cache {cache or 'warm'})", flush=True)
    t0 = time.perf_counter()
    rc = subprocess.call(cmd, cwd=ROOT, env=env)
    total = time.perf_counter() - t0
    time.sleep(3)  # let the samplers of the last stage write their files
    stages = collect(prof_dir)
    report = {
        "command": " ".join(cmd),
        "exit_code": rc,
        "dvc_repro_wall_s": total,
        "stages_wall_s": sum(r["wall_s"] for r in stages),
        "cold_decomposition_cache": not args.warm_cache,
        "load_average_1min_at_start": load,
        "cpus": os.cpu_count(),
        "python": platform.python_version(),
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "peak_rss_mb_max": max((r["peak_rss_mb"] for r in stages), default=0.0),
        "stages": stages,
    }
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(report, indent=1))
    print(markdown(stages, total))
    print(f"dvc repro: {total / 60:.1f} min (exit {rc}); wrote {args.out}")
    return rc


if __name__ == "__main__":
    sys.exit(main())
