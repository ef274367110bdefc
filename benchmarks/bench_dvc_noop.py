"""Benchmark: wall time of a no-op ``dvc repro`` and ``dvc status`` (everything up to date).

Run in a workspace whose pipeline is up to date (after ``dvc repro``)::

    .venv/bin/python -m benchmarks.bench_dvc_noop --repeats 3 --out benchmarks/results/dvc_noop.json

Records each run's wall time, whether ruamel.yaml parses with libyaml (``ruamel.yaml.clib``: DVC
parses params.yaml once per stage's params dependency, 27 stages here) and the machine's load.
A run that finds work to do is an error (the numbers would not be a no-op's).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import time
from pathlib import Path


def timed(cmd: list[str]) -> tuple[float, str]:
    """(wall seconds, stdout) of ``cmd`` run in the current directory; a non-zero exit raises."""
    t = time.perf_counter()
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return time.perf_counter() - t, out


def libyaml_available() -> bool:
    """True when ruamel.yaml's C loader (ruamel.yaml.clib) is importable, which DVC's ``typ='safe'`` parsing uses."""
    try:
        import _ruamel_yaml  # noqa: F401  (the extension module of ruamel.yaml.clib)
    except ImportError:
        return False
    return True


def main() -> None:
    from fgcore.artifacts import write_json

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    dvc = shutil.which("dvc") or "dvc"
    load = os.getloadavg()[0]
    status, repro = [], []
    for _ in range(args.repeats):
        s, out = timed([dvc, "status"])
        if "up to date" not in out:
            raise SystemExit(f"dvc status: the pipeline is not up to date, not a no-op:\n{out[:500]}")
        status.append(s)
        r, out = timed([dvc, "repro"])
        if "Running stage" in out:
            raise SystemExit("dvc repro ran a stage: not a no-op")
        repro.append(r)
    report = {"benchmark": "dvc_noop", "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "cpus": os.cpu_count(),
              "load_average_1min_at_start": load, "libyaml": libyaml_available(), "stages": Path("dvc.lock").read_text().count("cmd:"),
              "dvc_status_s": status, "dvc_repro_noop_s": repro, "dvc_repro_noop_s_min": min(repro), "target_s": 2.0}
    print(report)
    if args.out:
        write_json(report, Path(args.out))


if __name__ == "__main__":
    main()
