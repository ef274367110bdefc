"""Grasp trials on a Ray cluster: ``RayRunner`` implements ``TrialRunner.run`` of ``fgcore.sim.runner``.

A pool of actors (one CPU each, spread over the cluster's nodes) runs ``TrialBatch``es. Each actor
process keeps one warm pybullet world and reuses it while the object matches, exactly as a
``LocalRunner`` worker does (``fgcore.sim.runner._simulator``). A batch reaches an actor without
the driver's local path: the decomposition's bytes go to the object store once per object and
run (``ray.put``), the batch's ``ObjectSpec`` travels with its path blanked, and the actor
materialises the bytes into its own machine's cache by sha256 (``fgcore.sim.decompose.materialise``)
before building its world. Results come back in batch order, so the verdicts are the local
runner's bit for bit. A killed actor is restarted and its unfinished batches rerun
(``max_restarts`` / ``max_task_retries``); a trial is a function of its batch alone, so a retry
gives the same results.

Imported only when ``$FUNCGRASP_RUNNER`` is ``ray`` (``fgcore.sim.runner.make_runner``), so the
local default never pays Ray's import time.
"""

from __future__ import annotations

import hashlib
import os
from collections import deque
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Iterable, Iterator, Sequence

import ray
from tqdm import tqdm

from fgcore.errors import FuncGraspError
from fgcore.lazy import lazy
from fgcore.sim.decompose import materialise
from fgcore.sim.runner import SerialRunner, TrialBatch, run_batch
from fgcore.sim.world import ObjectSpec, TrialResult

torch = lazy("torch")


def connect() -> None:
    """Join the cluster of ``$RAY_ADDRESS``, else start a local Ray instance (once per process)."""
    if not ray.is_initialized():
        ray.init(address=os.environ.get("RAY_ADDRESS") or None, include_dashboard=False, log_to_driver=False)


@dataclass(frozen=True)
class ShippedObject:
    """A decomposition by content: ``sha256`` of its OBJ bytes and ``ref`` = [ObjectRef of them].

    The reference sits in a list so that Ray passes the reference with every call, not the bytes;
    an actor fetches the bytes only when its machine's cache lacks them.
    """

    sha256: str
    ref: list


def ship(spec: ObjectSpec) -> tuple[ObjectSpec, ShippedObject]:
    """(``spec`` with its local path blanked, its decomposition's bytes put in the object store)."""
    data = Path(spec.decomposition).read_bytes()
    return replace(spec, decomposition=""), ShippedObject(hashlib.sha256(data).hexdigest(), [ray.put(data)])


class TrialWorker:
    """Actor body: runs batches in its own process, one warm world reused while the object matches."""

    def __init__(self) -> None:
        os.environ.setdefault("OMP_NUM_THREADS", "1")
        self._paths: dict[str, str] = {}

    def where(self) -> tuple[int, str]:
        """(process id, Ray node id) of this actor."""
        return os.getpid(), ray.get_runtime_context().get_node_id()

    def run(self, batch: TrialBatch, obj: ShippedObject) -> list[TrialResult]:
        """Results of ``batch`` (whose ``obj.decomposition`` is blank) on the shipped decomposition."""
        path = self._paths.get(obj.sha256)
        if path is None or not os.path.isfile(path):
            path = str(materialise(obj.sha256, lambda: ray.get(obj.ref[0])))
            self._paths[obj.sha256] = path
        return run_batch(replace(batch, obj=replace(batch.obj, decomposition=path)))


def _session() -> tuple[str, str]:
    """Identifies the Ray cluster and job this process is attached to (actors do not outlive it)."""
    ctx = ray.get_runtime_context()
    return ctx.gcs_address, ctx.get_job_id()


class RayRunner:
    """Runs batches on a Ray cluster's actors, results in batch order.

    actors : pool size (None: one per CPU of the cluster, counted when the pool starts).
    in_flight : batches queued per actor (2 hides the round trip). max_retries : restarts of a
    killed actor and reruns of its batches. stall_timeout_s : give up when no batch finishes for
    this long (e.g. the cluster's CPUs are taken by other work).
    """

    def __init__(self, actors: int | None = None, in_flight: int = 2, max_retries: int = 3, stall_timeout_s: float = 900.0) -> None:
        if actors is not None and actors < 1:
            raise FuncGraspError(f"RayRunner.actors: must be >= 1, got {actors}")
        if in_flight < 1:
            raise FuncGraspError(f"RayRunner.in_flight: must be >= 1, got {in_flight}")
        self.actors, self.in_flight, self.max_retries, self.stall_timeout_s = actors, in_flight, max_retries, stall_timeout_s
        self._pool: list = []
        self._pool_session: tuple[str, str] | None = None

    def pool(self) -> list:
        """The actor handles, started on first use (and again after Ray was restarted)."""
        connect()
        if not self._pool or self._pool_session != _session():
            n = self.actors or max(1, int(ray.cluster_resources().get("CPU", 1)))
            cls = ray.remote(TrialWorker).options(num_cpus=1, max_restarts=self.max_retries, max_task_retries=self.max_retries,
                                                  scheduling_strategy="SPREAD")
            self._pool, self._pool_session = [cls.remote() for _ in range(n)], _session()
        return self._pool

    def where(self) -> list[tuple[int, str]]:
        """(process id, node id) of the pool's actors, in pool order."""
        return ray.get([a.where.remote() for a in self.pool()], timeout=self.stall_timeout_s)

    def imap(self, batches: Sequence[TrialBatch]) -> Iterator[list[TrialResult]]:
        """Yield each batch's results in batch order while the rest still run (``Pool.imap``)."""
        if not batches:
            return
        actors = self.pool()
        shipped: dict[ObjectSpec, tuple[ObjectSpec, ShippedObject]] = {}
        todo, owner, done, nxt = deque(range(len(batches))), {}, {}, 0

        def submit(a: int) -> None:
            i = todo.popleft()
            b = batches[i]
            if b.obj not in shipped:
                shipped[b.obj] = ship(b.obj)
            blank, obj = shipped[b.obj]
            owner[actors[a].run.remote(replace(b, obj=blank), obj)] = (i, a)

        for _ in range(self.in_flight):
            for a in range(len(actors)):
                if todo:
                    submit(a)
        while nxt < len(batches):
            ready, _ = ray.wait(list(owner), num_returns=1, timeout=self.stall_timeout_s)
            if not ready:
                raise FuncGraspError(f"RayRunner: no trial batch finished in {self.stall_timeout_s:.0f} s (cluster CPUs busy or gone?)")
            for ref in ready:
                i, a = owner.pop(ref)
                done[i] = ray.get(ref)
                if todo:
                    submit(a)
            while nxt in done:
                yield done.pop(nxt)
                nxt += 1

    def run(self, batches: Sequence[TrialBatch], progress: bool = True) -> list[list[TrialResult]]:
        """Results of every batch, batch order and trial order preserved."""
        return list(tqdm(self.imap(batches), total=len(batches), desc="grasp trials (ray)", unit="batch", disable=not progress))

    def close(self) -> None:
        """Stop the pool's actors (a later run starts a new pool)."""
        for a in self._pool:
            ray.kill(a)
        self._pool, self._pool_session = [], None


def _call(fn, shared, item, threads: int | None):
    """Task body of ``map_ordered``: ``fn(shared, item, SerialRunner())`` with torch at ``threads``."""
    if threads:
        torch.set_num_threads(threads)
    return fn(shared, item, SerialRunner())


def map_ordered(fn, shared, items: Iterable, threads: int | None = None, max_retries: int = 3, timeout_s: float = 3600.0) -> Iterator:
    """Yield ``fn(shared, item, runner)`` for each item, in order, each call a Ray task (one CPU).

    ``fn`` must be a module-level function (workers import it); ``shared`` is put in the object
    store once; the task's trials run in the task's process (``SerialRunner``); ``threads`` sets
    torch's thread count in the task (the driver's, so torch results equal a local run's). At
    most two tasks per cluster CPU are in flight; a task whose worker dies is rerun; a call that
    takes longer than ``timeout_s`` is an error. The process's trial actors
    (``shared_ray_runner``) are stopped first: they hold one CPU each, which the tasks need.
    """
    connect()
    for runner in _SHARED:
        runner.close()
    task = ray.remote(_call).options(num_cpus=1, max_retries=max_retries)
    ref = ray.put(shared)
    window = 2 * max(1, int(ray.cluster_resources().get("CPU", 1)))
    pending: deque = deque()
    def result(r):
        try:
            return ray.get(r, timeout=timeout_s)
        except ray.exceptions.GetTimeoutError:
            raise FuncGraspError(f"map_ordered: a task took over {timeout_s:.0f} s (cluster CPUs busy or gone?)") from None

    for item in items:
        pending.append(task.remote(fn, ref, item, threads))
        if len(pending) >= window:
            yield result(pending.popleft())
    while pending:
        yield result(pending.popleft())


_SHARED: list[RayRunner] = []


def shared_ray_runner() -> RayRunner:
    """The process's one ``RayRunner``: every stage call site shares its warm actors."""
    if not _SHARED:
        _SHARED.append(RayRunner())
    return _SHARED[0]
