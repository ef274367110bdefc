"""Run every benchmark module (benchmarks/bench_*.py); each writes benchmarks/results/<area>.json.

``make bench`` or ``python -m benchmarks.run [area ...]``. Benchmarks hold the speed and memory
targets (not the tests); their numbers are quoted in the README.
"""

from __future__ import annotations

import importlib
import pkgutil
import sys
import time

import benchmarks


def main(argv: list[str]) -> int:
    names = sorted(m.name for m in pkgutil.iter_modules(benchmarks.__path__) if m.name.startswith("bench_"))
    wanted = [f"bench_{a}" if not a.startswith("bench_") else a for a in argv] or names
    unknown = sorted(set(wanted) - set(names))
    if unknown:
        print(f"error: unknown benchmark {unknown[0]!r} (known: {', '.join(names)})", file=sys.stderr)
        return 2
    for name in wanted:
        t0 = time.perf_counter()
        print(f"== {name}", flush=True)
        module = importlib.import_module(f"benchmarks.{name}")
        sys.argv = [f"benchmarks/{name}.py"]  # each benchmark parses its own (default) options
        module.main()
        print(f"== {name} done in {time.perf_counter() - t0:.1f} s", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
