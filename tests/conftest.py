"""Shared test fixtures: the licensed ACRONYM sample (skipped when absent), a two-node Ray cluster."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

import fgcore  # noqa: F401  before any test module imports numpy: the SIMD pin (fgcore.PINNED_SIMD) holds in the test process as in the stages

ROOT = Path(__file__).resolve().parents[1]


def acronym_root() -> Path:
    """``$FUNCGRASP_ACRONYM_DIR`` or ``../shared/data/acronym`` beside the checkout."""
    env = os.environ.get("FUNCGRASP_ACRONYM_DIR")
    return Path(env) if env else (ROOT.parent / "shared" / "data" / "acronym")


@pytest.fixture(autouse=True)
def _franka_hand_active():
    """Every test starts with the default (Franka) gripper active and leaves it so, even when it
    ran a stage or the predictor that activated another (``fgcore.gripper.activate``)."""
    from fgcore import gripper

    gripper.set_active(gripper.FRANKA_PANDA)
    yield
    gripper.set_active(gripper.FRANKA_PANDA)


@pytest.fixture(scope="session")
def acronym_dir() -> Path:
    """The ACRONYM sample folder; tests using it skip when it is absent (it is never committed)."""
    root = acronym_root()
    if not (root / "grasps").is_dir():
        pytest.skip(f"ACRONYM sample not found at {root}")
    return root


@pytest.fixture(scope="module")
def ray_cluster(tmp_path_factory) -> Path:
    """A real two-node Ray cluster on this machine (``ray.cluster_utils.Cluster``: one CPU and 80 MB
    of object store per node, no dashboard), this process its driver; shut down after the module
    (a driver process that forks a LocalRunner pool later must not hold Ray's threads).
    Yields the workers' ``FUNCGRASP_CACHE``, a folder the driver never writes."""
    import ray
    from ray.cluster_utils import Cluster

    worker_cache = tmp_path_factory.mktemp("ray_worker_cache")
    node = dict(num_cpus=1, object_store_memory=80 * 2**20)
    c = Cluster(initialize_head=True, head_node_args=dict(node, include_dashboard=False))
    c.add_node(**node)
    try:
        ray.init(address=c.address, log_to_driver=False, runtime_env={"env_vars": {"FUNCGRASP_CACHE": str(worker_cache)}})
        c.wait_for_nodes(timeout=60)
        yield worker_cache
    finally:
        ray.shutdown()
        c.shutdown()
