"""Batched grasp trials behind a small runner interface.

``run_trials(mesh, T_obj_gripper, widths, config, runner)`` is the public entry point. It checks
the poses (NaN or non-orthonormal rotations -> ``invalid_pose``, counted, never simulated),
decomposes the mesh once (cached), and hands contiguous chunks of trials to a ``TrialRunner``.
``LocalRunner`` runs the chunks in a ``multiprocessing`` pool, one pybullet world per worker
process (built once, reused for all its trials), and returns results in input order, so the
verdicts do not depend on the number of processes. ``RayRunner`` (``fgcore.sim.ray_runner``)
implements ``TrialRunner.run`` with the same ``TrialBatch`` -> results contract on a Ray
cluster; ``make_runner`` is the one place that chooses between them (``$FUNCGRASP_RUNNER``).
"""

from __future__ import annotations

import atexit
import logging
import multiprocessing as mp
import multiprocessing.pool
import os
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, Sequence

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation
from tqdm import tqdm

from fgcore.errors import FuncGraspError
from fgcore.lazy import lazy
from fgcore.sim.config import SimConfig
from fgcore.sim.decompose import decomposition, decomposition_path, load_parts, simplified, valid_parts_file
from fgcore.sim.world import GraspSimulator, ObjectSpec, TrialResult
from fgcore.transforms import is_rigid

log = logging.getLogger(__name__)

ray_runner = lazy("fgcore.sim.ray_runner")


@dataclass(frozen=True)
class TrialBatch:
    """A picklable chunk of trials on one object.

    obj : the object body. config : the simulator settings. gravity_dir : (3,) unit, object frame.
    poses : (K, 4, 4) float64 valid ``T_obj_gripper``. widths : (K,) start openings (nan = open).
    """

    obj: ObjectSpec
    config: SimConfig
    gravity_dir: tuple[float, float, float]
    poses: np.ndarray
    widths: np.ndarray


class TrialRunner(Protocol):
    """Runs batches of trials somewhere (local processes, a cluster) and keeps their order."""

    def run(self, batches: Sequence[TrialBatch], progress: bool = True) -> list[list[TrialResult]]:
        """Results of every batch, batch order and trial order preserved."""
        ...


_WORKER: dict = {}


def _simulator(obj: ObjectSpec, config: SimConfig, gravity_dir) -> GraspSimulator:
    key = (obj, config, tuple(gravity_dir))
    sim = _WORKER.get("sim")
    if sim is None or _WORKER.get("key") != key:
        if sim is not None:
            sim.close()
        sim = GraspSimulator(obj, config, gravity_dir)
        _WORKER.update(sim=sim, key=key)
    return sim


def run_batch(batch: TrialBatch) -> list[TrialResult]:
    """Run one batch in this process (reusing the process's world when the object matches)."""
    sim = _simulator(batch.obj, batch.config, batch.gravity_dir)
    return [sim.trial(T, float(w)) for T, w in zip(batch.poses, batch.widths)]


def _init_worker() -> None:
    os.environ.setdefault("OMP_NUM_THREADS", "1")


class SerialRunner:
    """Runs every batch in the calling process (tests, debugging)."""

    def run(self, batches: Sequence[TrialBatch], progress: bool = True) -> list[list[TrialResult]]:
        return [run_batch(b) for b in tqdm(batches, desc="grasp trials", unit="batch", disable=not progress)]


_POOLS: dict[tuple[int, int], "mp.pool.Pool"] = {}
"""The worker pools of this process, by (process id, processes): started on first use and kept
for every later ``LocalRunner.run`` (a forked child never reuses its parent's)."""


def worker_pool(processes: int) -> "mp.pool.Pool":
    """This process's pool of ``processes`` forked trial workers, started on first use and reused.

    Starting a pool (fork, then each worker's pybullet client and hand on its first batch) was
    paid by every ``run_trials`` call, twice per predict frame (filter, then verification) and per
    transfer target: a bottle frame's 50 verification trials took 0.52-0.65 s with a new pool,
    0.37-0.45 s with the kept one (22 Dec 2026, one-off timing in a warm process). A batch carries everything a trial depends on (object, config,
    gravity), so a worker's verdicts do not depend on what it ran before (``_simulator``)."""
    key = (os.getpid(), processes)
    pool = _POOLS.get(key)
    if pool is None:
        pool = mp.get_context("fork").Pool(processes, initializer=_init_worker)
        _POOLS[key] = pool
    return pool


def close_pools() -> None:
    """Stop this process's worker pools (at exit; a later ``LocalRunner.run`` starts a new one)."""
    for key in [k for k in _POOLS if k[0] == os.getpid()]:
        pool = _POOLS.pop(key)
        pool.terminate()
        pool.join()


atexit.register(close_pools)


class LocalRunner:
    """Runs batches across ``processes`` local worker processes (fork), results in order.

    The workers are this process's shared ``worker_pool(processes)``, kept between calls."""

    def __init__(self, processes: int = 2) -> None:
        if processes < 1:
            raise FuncGraspError(f"LocalRunner.processes: must be >= 1, got {processes}")
        self.processes = processes

    def run(self, batches: Sequence[TrialBatch], progress: bool = True) -> list[list[TrialResult]]:
        if self.processes == 1 or len(batches) <= 1:
            return SerialRunner().run(batches, progress)
        it = worker_pool(self.processes).imap(run_batch, batches, chunksize=1)
        return list(tqdm(it, total=len(batches), desc="grasp trials", unit="batch", disable=not progress))


RUNNER_ENV = "FUNCGRASP_RUNNER"
"""Environment variable choosing where trials run: ``local`` (default) or ``ray``."""


def make_runner(processes: int = 2) -> TrialRunner:
    """The trial runner every stage uses: ``LocalRunner(processes)`` by default, a ``RayRunner``
    when ``$FUNCGRASP_RUNNER`` is ``ray`` (on the cluster of ``$RAY_ADDRESS``, else a local Ray
    instance; ``processes`` is then unused: one actor per CPU of the cluster).

    An environment variable, not a param: verdicts do not depend on where they run, so the
    choice must not enter DVC's hashes. Ray is imported only in the Ray branch.
    """
    if runner_kind() == "local":
        return LocalRunner(processes)

    return ray_runner.shared_ray_runner()


def runner_kind() -> str:
    """``local`` or ``ray``, from ``$FUNCGRASP_RUNNER`` (unset or empty: local; else a one-line error)."""
    kind = os.environ.get(RUNNER_ENV, "").strip().lower() or "local"
    if kind not in ("local", "ray"):
        raise FuncGraspError(f"{RUNNER_ENV}: expected 'local' or 'ray', got {kind!r}")
    return kind


def decomposition_for(mesh, config: SimConfig) -> Path:
    """The cached convex decomposition of ``mesh`` at ``config``'s settings (computed on a miss),
    before the part simplification ``object_spec`` applies: what an artifact folder carries
    (``fgcore.sim.decompose.carry``)."""
    return decomposition(mesh, config.decomposition_threshold, config.max_convex_hulls, faces=config.decomposition_faces,
                         effort=config.decomposition_effort)


def _one_thread() -> None:
    os.environ["OMP_NUM_THREADS"] = "1"  # before CoACD's OpenMP runtime loads in this new process


def _decompose_job(job) -> str:
    """Worker of ``prefetch_decompositions``: (vertices, faces, config) -> the cached path."""
    vertices, faces, config = job
    return str(decomposition_for(trimesh.Trimesh(vertices, faces, process=False), config))


def prefetch_decompositions(meshes, config: SimConfig, processes: int = 2) -> int:
    """Compute the cached decompositions (``decomposition_for``) that ``meshes`` lack, ``processes``
    at a time in new (spawned) processes of one OpenMP thread each -> how many were computed.

    CoACD gives the same parts whatever its thread count (the same OBJ with OMP_NUM_THREADS 1 and
    2 on a completed mug, 24 Dec 2026) but two threads run it only ~1.3x faster than one, so two
    single-threaded decompositions side by side finish sooner than two in turn. The result is the
    cache ``run_trials`` reads, so no verdict changes (``tests/sim/test_decompose.py``). With
    ``processes`` <= 1 or one missing mesh, it is computed here."""
    missing, seen = [], set()
    for m in meshes:
        path = decomposition_path(m, config.decomposition_threshold, config.max_convex_hulls,
                                  faces=config.decomposition_faces, effort=config.decomposition_effort)
        if path not in seen and not valid_parts_file(path):
            seen.add(path)
            missing.append(m)
    if processes <= 1 or len(missing) <= 1:
        for m in missing:
            decomposition_for(m, config)
        return len(missing)
    jobs = [(np.asarray(m.vertices), np.asarray(m.faces), config) for m in missing]
    with ProcessPoolExecutor(min(processes, len(jobs)), mp_context=mp.get_context("spawn"), initializer=_one_thread) as ex:
        list(tqdm(ex.map(_decompose_job, jobs), total=len(jobs), desc="convex decompositions", unit="mesh", mininterval=5))
    return len(missing)


def object_spec(mesh, config: SimConfig) -> ObjectSpec:
    """Decompose ``mesh`` (cached) and compute its mass properties for the simulator."""
    path = simplified(decomposition_for(mesh, config), config.hull_tolerance)
    if mesh.is_watertight and mesh.volume > 1e-9:
        solid = mesh
    else:  # open mesh: mass properties of the convex parts
        solid = trimesh.util.concatenate([trimesh.Trimesh(v, f).convex_hull for v, f in load_parts(path)])
    volume = float(abs(solid.volume))
    mass = max(config.min_mass, volume * config.density)
    com = np.asarray(solid.center_mass, dtype=np.float64)
    inertia = np.asarray(solid.moment_inertia, dtype=np.float64) * (mass / max(volume, 1e-12))
    evals, evecs = np.linalg.eigh(0.5 * (inertia + inertia.T))
    if np.linalg.det(evecs) < 0:
        evecs[:, 0] *= -1
    evals = np.maximum(evals, 1e-8)
    return ObjectSpec(str(path), float(mass), tuple(com.tolist()), tuple(evals.tolist()), tuple(Rotation.from_matrix(evecs).as_quat().tolist()))


def start_free(mesh, T_obj_gripper: np.ndarray, widths: np.ndarray | None = None, config: SimConfig | None = None,
               simulator: GraspSimulator | None = None) -> np.ndarray:
    """(N,) bool: the hand at each pose and start opening does not penetrate the simulator's object.

    The exact start test of ``GraspSimulator.trial`` (penetration of the hand into the convex
    parts, grown by ``config.collision_margin``, <= ``config.penetration_tolerance``), without simulating: ~1 ms a pose in this process.
    ``widths``: (N,) start widths as in ``run_trials`` (None: fully open). Invalid poses are False.
    ``simulator``: a ``GraspSimulator`` of this mesh and config to reuse (repeated calls); by
    default one is built and closed here.
    """
    config = config or SimConfig()
    T = np.asarray(T_obj_gripper, dtype=np.float64).reshape(-1, 4, 4)
    w = np.full(len(T), np.nan) if widths is None else np.asarray(widths, dtype=np.float64).reshape(-1)
    if len(w) != len(T):
        raise FuncGraspError(f"widths: expected {len(T)} values, got {len(w)}")
    free = np.zeros(len(T), dtype=bool)
    valid = np.flatnonzero(is_rigid(T)) if len(T) else np.zeros(0, int)
    if len(valid) == 0:
        return free
    sim = simulator or GraspSimulator(object_spec(mesh, config), config)
    try:
        for i in valid:
            free[i] = sim.start_penetration(T[i], float(w[i])) <= config.penetration_tolerance
    finally:
        if simulator is None:
            sim.close()
    return free


def run_trials(
    mesh,
    T_obj_gripper: np.ndarray,
    widths: np.ndarray | None = None,
    config: SimConfig | None = None,
    runner: TrialRunner | None = None,
    *,
    gravity_dir: Sequence[float] = (0.0, 0.0, -1.0),
    batch_size: int = 25,
    progress: bool = True,
) -> list[TrialResult]:
    """Simulate grasps on ``mesh`` and return one ``TrialResult`` per pose, in input order.

    Parameters
    ----------
    mesh : trimesh.Trimesh in its own (object) frame, metres.
    T_obj_gripper : (N, 4, 4) gripper poses in the object frame (ACRONYM panda convention).
    widths : (N,) start openings (m), or None for a fully open start (the gripper's stroke).
    config : simulator settings (default ``SimConfig()``).
    runner : where to run (default ``make_runner(2)``: ``LocalRunner(processes=2)`` unless
        ``$FUNCGRASP_RUNNER`` asks for Ray).
    gravity_dir : (3,) gravity direction for the lift protocol, object frame (default -z).

    Poses with NaN or a non-orthonormal rotation get ``TrialResult(False, "invalid_pose")``.
    """
    config = config or SimConfig()
    runner = runner or make_runner(2)
    T = np.asarray(T_obj_gripper, dtype=np.float64)
    if T.ndim != 3 or T.shape[1:] != (4, 4):
        raise FuncGraspError(f"T_obj_gripper: expected (N, 4, 4), got {T.shape}")
    n = len(T)
    w = np.full(n, np.nan) if widths is None else np.asarray(widths, dtype=np.float64).reshape(-1)
    if len(w) != n:
        raise FuncGraspError(f"widths: expected {n} values, got {len(w)}")
    valid = is_rigid(T)
    if (~valid).any():
        log.warning("%d of %d poses rejected (NaN or non-orthonormal rotation)", int((~valid).sum()), n)
    results: list[TrialResult] = [TrialResult(False, "invalid_pose")] * n
    idx = np.flatnonzero(valid)
    if len(idx) == 0:
        return results
    g = np.asarray(gravity_dir, dtype=np.float64)
    if g.shape != (3,) or not np.isfinite(g).all() or np.linalg.norm(g) < 1e-9:
        raise FuncGraspError(f"gravity_dir: expected a non-zero 3-vector, got {gravity_dir!r}")
    spec = object_spec(mesh, config)
    g = tuple((g / np.linalg.norm(g)).tolist())
    chunks = [idx[i : i + batch_size] for i in range(0, len(idx), batch_size)]
    batches = [TrialBatch(spec, config, g, T[c], w[c]) for c in chunks]
    for c, out in zip(chunks, runner.run(batches, progress=progress)):
        for i, r in zip(c, out):
            results[i] = r
    return results


def summarize(results: Sequence[TrialResult]) -> dict:
    """Counts per reason, n, success rate and the number of rejected (invalid) poses."""
    counts = Counter(r.reason for r in results)
    n = len(results)
    return {
        "n_grasps": n,
        "n_success": int(sum(r.success for r in results)),
        "success_rate": float(np.mean([r.success for r in results])) if n else float("nan"),
        "n_invalid_pose": int(counts.get("invalid_pose", 0)),
        "reasons": dict(sorted(counts.items())),
    }
