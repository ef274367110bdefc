"""Per-stage profile of ``funcgrasp <stage>`` runs, switched on by ``FUNCGRASP_PROFILE_DIR``.

When the variable names a folder, each ``funcgrasp`` command (so each ``dvc repro`` stage)
writes ``<dir>/<stage>.json`` when it ends: wall and CPU seconds (the process and its waited-for
children, e.g. the simulator's worker pool), peak resident memory (the largest of the process
and of any child), the exit status; and, when ``py-spy`` is installed, samples the process and its
children at ``FUNCGRASP_PROFILE_RATE`` Hz (default 50) into ``<dir>/<stage>.pyspy.txt`` (py-spy's
raw collapsed stacks, aggregated by function), which ``top_functions`` summarises. Nothing is
recorded without the variable, and no stage output depends on it (the CLI is no stage's dep).
``benchmarks/profile_stages.py`` runs ``dvc repro`` this way and writes the JSON report.
"""

from __future__ import annotations

import json
import os
import re
import resource
import shutil
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

ENV_DIR = "FUNCGRASP_PROFILE_DIR"
ENV_RATE = "FUNCGRASP_PROFILE_RATE"


def stage_name(argv: list[str]) -> str:
    """``["annotate_source", "--category", "mug"]`` -> ``"annotate_source@mug"`` (dvc's name)."""
    if not argv:
        return "funcgrasp"
    name = argv[0]
    if "--category" in argv[1:-1]:
        name += "@" + argv[argv.index("--category") + 1]
    return re.sub(r"[^A-Za-z0-9_@.-]", "_", name)


class StageProfile:
    """Context manager around one command: ``with StageProfile(argv): app()``."""

    def __init__(self, argv: list[str], out_dir: str | Path | None = None, sample: bool = True):
        self.out_dir = Path(out_dir or os.environ.get(ENV_DIR, ""))
        self.name = stage_name(argv)
        self.sample = sample
        self.sampler: subprocess.Popen | None = None

    def __enter__(self) -> "StageProfile":
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.t0, self.c0 = time.perf_counter(), os.times()
        spy = shutil.which("py-spy") or shutil.which("py-spy", path=str(Path(sys.executable).parent))
        if spy and self.sample:
            rate = os.environ.get(ENV_RATE, "50")
            self.sampler = subprocess.Popen(
                [spy, "record", "--pid", str(os.getpid()), "--subprocesses", "--function", "--nonblocking", "--format", "raw",
                 "--rate", rate, "--output", str(self.out_dir / f"{self.name}.pyspy.txt")],
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        c1 = os.times()
        code = exc.code if isinstance(exc, SystemExit) else (1 if exc is not None else 0)
        record = {
            "stage": self.name,
            "argv": sys.argv[1:],
            "exit_code": code if isinstance(code, int) else 1,
            "wall_s": time.perf_counter() - self.t0,
            "cpu_user_s": (c1.user - self.c0.user) + (c1.children_user - self.c0.children_user),
            "cpu_system_s": (c1.system - self.c0.system) + (c1.children_system - self.c0.children_system),
            # ru_maxrss is in KiB on Linux; RUSAGE_CHILDREN: the largest waited-for descendant
            "peak_rss_mb": max(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
                               resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss) / 1024.0,
            "sampler": "py-spy" if self.sampler else None,
        }
        tmp = self.out_dir / f".{self.name}.json.tmp"
        tmp.write_text(json.dumps(record, indent=1, sort_keys=True))
        tmp.replace(self.out_dir / f"{self.name}.json")
        # py-spy writes its file when this process exits; it is not waited for here.


def top_functions(raw_path: str | Path, n: int = 15, inclusive_prefix: str = "fgcore/") -> dict:
    """Summarise a py-spy raw file (``frame;frame;... count`` lines, root first).

    Returns {"samples": total, "self": [[function, share], ...], "inclusive": [...]}: the ``n``
    functions with the largest share of samples at the top of the stack (self), and the ``n``
    project functions (file under ``inclusive_prefix``, the CLI wrapper excluded) with the largest
    share anywhere in it (inclusive, each function counted once per stack). Process roots
    (``process 123:"..."``) are dropped.
    """
    self_c: Counter = Counter()
    incl: Counter = Counter()
    total = 0
    for line in Path(raw_path).read_text(errors="replace").splitlines():
        stack, _, count = line.rpartition(" ")
        if not stack or not count.isdigit():
            continue
        c = int(count)
        frames = [f for f in stack.split(";") if not f.startswith("process ")]
        if not frames:
            continue
        total += c
        self_c[frames[-1]] += c
        for f in set(frames):
            if f"({inclusive_prefix}" in f and "(fgcore/cli.py" not in f:
                incl[f] += c

    def rank(counter: Counter) -> list:
        return [[f, round(k / total, 4)] for f, k in counter.most_common(n)] if total else []

    return {"samples": total, "self": rank(self_c), "inclusive": rank(incl)}
