"""Per-target work of the transfer stage, one target after another or fanned out on Ray.

``map_targets(fn, shared, items, runner, threads)`` yields ``fn(shared, item, runner)`` for each
item in order. Locally (the default) the calls run here, one after another, with the stage's
runner; with ``$FUNCGRASP_RUNNER=ray`` each call is a Ray task on the cluster
(``fgcore.sim.ray_runner.map_ordered``: its trials run in the task, torch at ``threads``).
Targets are independent (each has its own seeded rng; torch draws only from explicit
generators), so both give the same outputs; the caller writes them in order, inside its atomic
output folder.
"""

from __future__ import annotations

from typing import Callable, Iterable, Iterator

from fgcore.lazy import lazy
from fgcore.sim.runner import TrialRunner, runner_kind

ray_runner = lazy("fgcore.sim.ray_runner")


def map_targets(fn: Callable, shared, items: Iterable, runner: TrialRunner, threads: int | None = None) -> Iterator:
    """``fn(shared, item, runner)`` for each of ``items``, in order (see the module docstring).

    fn : a module-level function (Ray workers import it). shared : what every call reads (put in
    the object store once on Ray). runner : the trial runner of local calls.
    """
    if runner_kind() == "ray":
        yield from ray_runner.map_ordered(fn, shared, items, threads)
        return
    for item in items:
        yield fn(shared, item, runner)
