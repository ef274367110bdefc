"""Scaling of grasp trials: LocalRunner(1), LocalRunner(2) and RayRunner on local Ray clusters.

Run: ``nice .venv/bin/python -m benchmarks.bench_ray [--trials 400]``; writes
benchmarks/results/ray.json. The same trials (the ACRONYM mug's first ``--trials`` grasps if
../shared/data/acronym is present, else antipodal grasps on the first procedural train mug) run
under each runner; Ray runs on clusters started here with ``ray.cluster_utils.Cluster`` (one node
of 1 CPU, one node of 2 CPUs, two nodes of 1 CPU), its actor pool warmed on 50 trials first (the
pool's start is reported apart). Every runner's verdicts and widths are checked equal to
LocalRunner(1)'s. ``--transfer mug`` (default) also times the transfer stage of that category on
the workspace's artifacts (into a scratch folder) locally and with ``FUNCGRASP_RUNNER=ray`` on a
1-node and a 2-node cluster (targets fanned out as tasks), with a digest of its outputs. Wall-clock
rates on a shared 2-core machine; the 1-minute load average is recorded at the start and end.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import os
import time
from pathlib import Path

import numpy as np

from benchmarks.bench_sim import _mug, _shipped_sim

ROOT = Path(__file__).resolve().parents[1]
CLUSTERS = {"ray 1 node x 1 CPU": [1], "ray 1 node x 2 CPUs": [2], "ray 2 nodes x 1 CPU": [1, 1]}


def _key(results) -> list[tuple]:
    return [(r.reason, np.float64(r.width).tobytes()) for r in results]


def _timed(mesh, T, cfg, runner) -> tuple[float, list]:
    from fgcore.sim import run_trials

    t0 = time.perf_counter()
    res = run_trials(mesh, T, None, cfg, runner, progress=False)
    return time.perf_counter() - t0, res


@contextlib.contextmanager
def local_cluster(cpus_per_node: list[int]):
    """A ``ray.cluster_utils.Cluster`` with one node per entry (80 MB object store each), joined.

    Its workers run at this process's niceness, as LocalRunner's do (Ray's default is 15, which
    on a shared machine would hand the CPUs to everything else)."""
    import ray
    from ray.cluster_utils import Cluster

    head = dict(num_cpus=cpus_per_node[0], object_store_memory=80 * 2**20, include_dashboard=False, _system_config={"worker_niceness": os.nice(0)})
    c = Cluster(initialize_head=True, head_node_args=head)
    for n in cpus_per_node[1:]:
        c.add_node(num_cpus=n, object_store_memory=80 * 2**20)
    try:
        ray.init(address=c.address, log_to_driver=False)
        c.wait_for_nodes(timeout=60)
        yield
    finally:
        ray.shutdown()
        c.shutdown()


def bench_ray(mesh, T, cfg, cpus_per_node: list[int]) -> tuple[dict, list]:
    """Start a local cluster with one node per entry, warm a RayRunner, time the trials."""
    from fgcore.sim.ray_runner import RayRunner

    with local_cluster(cpus_per_node):
        runner = RayRunner()
        t0 = time.perf_counter()
        _timed(mesh, T[:50], cfg, runner)
        warm = time.perf_counter() - t0
        wall, res = _timed(mesh, T, cfg, runner)
        nodes = len({n for _, n in runner.where()})
        runner.close()
    return {"nodes": len(cpus_per_node), "cpus": sum(cpus_per_node), "actors_on_nodes": nodes, "pool_start_and_50_trials_seconds": warm,
            "seconds": wall, "trials_per_second": len(T) / wall}, res


def bench_transfer(category: str, cpus_per_node: list[int] | None, max_targets: int) -> dict:
    """The transfer stage of ``category`` with ``transfer.max_targets = max_targets`` on the
    workspace's artifacts, written to a scratch folder: locally (``cpus_per_node`` None) or with
    ``FUNCGRASP_RUNNER=ray`` on a local cluster. Returns its seconds, targets/s (whole stage, the
    source's preparation included) and a digest of every output file but the two that hold
    wall-clock fields (targets.parquet's stats, metrics.json)."""
    import hashlib
    import tempfile

    from fgcore.config import from_dict, load_params, load_stage
    from fgcore.sim.config import SimConfig
    from fgcore.transfer.pipeline import TransferConfig
    from fgcore.transfer.run import TransferInputs, run_transfer

    params = ROOT / "params.yaml"
    base, tcfg = load_stage(params, "transfer", TransferConfig)
    tcfg = dataclasses.replace(tcfg, max_targets=max_targets)
    sim = from_dict(SimConfig, load_params(params).get("sim"), "sim")
    with tempfile.TemporaryDirectory() as tmp, contextlib.ExitStack() as stack:
        if cpus_per_node:
            stack.enter_context(local_cluster(cpus_per_node))
            os.environ["FUNCGRASP_RUNNER"] = "ray"
        try:
            t0 = time.perf_counter()
            metrics = run_transfer(base, tcfg, sim, category, TransferInputs.default(category, ROOT / "artifacts"), Path(tmp) / category)
            wall = time.perf_counter() - t0
        finally:
            os.environ.pop("FUNCGRASP_RUNNER", None)
        h = hashlib.sha256()
        for f in sorted((Path(tmp) / category).rglob("*")):
            if f.is_file() and f.name not in ("targets.parquet", "metrics.json"):
                h.update(f.relative_to(tmp).as_posix().encode() + f.read_bytes())
    return {"targets": metrics["targets"], "seconds": wall, "targets_per_second": metrics["targets"] / wall, "outputs_sha256": h.hexdigest()}


VARIANTS = {"mug": 9, "bowl": 9, "bottle": 5}
"""Objects per base shape after augmentation in the paper profile (params/paper.yaml's header)."""


def paper_projection(rate_per_cpu: float, efficiency: float, cores_per_machine: int = 16) -> dict:
    """Trials of the paper profile's transfer and evaluate stages and their hours on N machines.

    A projection, not a measurement: test objects = round(test_fraction x n_base) x variants per
    category (params/paper.yaml, the split rule of ``split_base_shapes``); evaluate scores every
    grasp (``max_scored: 0``), so its trials per object are the default run's grasps per object
    summed over methods and modes (artifacts/evaluate/metrics.json); transfer's filter simulates
    each transferred grasp plus ``verify_top`` (artifacts/transfer/*.metrics.json). Hours =
    trials / (N x cores x rate_per_cpu x efficiency), with the rate and the 2-node efficiency
    measured here. Decompositions (on the driver), training and rendering are not included.
    """
    import json

    import yaml

    from fgcore.profiles import merged

    paper = merged("paper", ROOT)
    n_test = sum(int(round(paper["augment"].get("test_fraction", 0.2) * n)) * VARIANTS[c] for c, n in paper["augment"]["n_base"].items())
    ev = json.loads((ROOT / "artifacts" / "evaluate" / "metrics.json").read_text())
    per_object = sum(mode["avg"]["grasps_per_object"] for name, method in ev.items() if name != "real" for mode in method.values())
    tr = [json.loads(p.read_text()) for p in sorted((ROOT / "artifacts" / "transfer").glob("*.metrics.json"))]
    verify = yaml.safe_load((ROOT / "params.yaml").read_text())["transfer"]["verify_top"]
    per_target = float(np.mean([m["mean_n_transferred"] for m in tr])) + verify
    trials = n_test * (per_object + per_target)
    hours = {str(n): trials / (n * cores_per_machine * rate_per_cpu * efficiency) / 3600 for n in (1, 4, 16, 64)}
    return {"test_objects": n_test, "evaluate_trials_per_object": per_object, "transfer_trials_per_target": per_target,
            "trials": trials, "cores_per_machine": cores_per_machine, "rate_per_cpu": rate_per_cpu, "efficiency": efficiency,
            "hours_on_one_core": trials / rate_per_cpu / 3600, "hours_on_n_machines": hours}


def main() -> None:
    from fgcore.artifacts import write_json
    from fgcore.labelling import sample_antipodal
    from fgcore.sim import LocalRunner, object_spec

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=400)
    ap.add_argument("--transfer", default="mug", help="category whose transfer stage is timed ('' = skip)")
    ap.add_argument("--transfer-targets", type=int, default=4, help="transfer.max_targets of that run")
    args = ap.parse_args()
    name, mesh, T = _mug()
    cfg = _shipped_sim()
    object_spec(mesh, cfg)  # decomposition cached outside the timings
    if T is None:
        T, _ = sample_antipodal(mesh, args.trials, np.random.default_rng(0))
    T = T[: args.trials]
    out = {"load_average_1min_start": os.getloadavg()[0], "cpu_count": os.cpu_count(), "object": name, "n_trials": len(T), "runs": {}}
    ref = None
    for label, runner in (("LocalRunner(1)", LocalRunner(1)), ("LocalRunner(2)", LocalRunner(2))):
        wall, res = _timed(mesh, T, cfg, runner)
        ref = ref or _key(res)
        out["runs"][label] = {"seconds": wall, "trials_per_second": len(T) / wall, "identical_to_local_1": _key(res) == ref}
        print(label, out["runs"][label])
    for label, cpus in CLUSTERS.items():
        row, res = bench_ray(mesh, T, cfg, cpus)
        out["runs"][label] = row | {"identical_to_local_1": _key(res) == ref}
        print(label, out["runs"][label])
    if args.transfer:
        out["transfer"] = {}
        for label, cpus in (("local (LocalRunner(2), targets in turn)", None), ("ray 1 node x 1 CPU", [1]), ("ray 2 nodes x 1 CPU", [1, 1])):
            out["transfer"][label] = bench_transfer(args.transfer, cpus, args.transfer_targets)
            print("transfer", label, out["transfer"][label])
    runs = out["runs"]
    one, two = runs["ray 1 node x 1 CPU"]["trials_per_second"], runs["ray 2 nodes x 1 CPU"]["trials_per_second"]
    out["paper_projection"] = paper_projection(one, min(1.0, two / (2 * one)))
    print("paper projection:", out["paper_projection"])
    out["load_average_1min_end"] = os.getloadavg()[0]
    write_json(out, ROOT / "benchmarks" / "results" / "ray.json")


if __name__ == "__main__":
    main()
