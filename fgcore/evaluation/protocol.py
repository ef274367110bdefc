"""Scoring grasps in simulation on the true object, the way the paper evaluates (Sec. IV-A).

Two frames of evaluation for a grasp ``T_obj_gripper`` predicted in the *estimated* canonical frame:

- ``executed``: as a robot would run it. The grasp goes through the estimated pose into the world
  (``T_world_cam @ T_cam_obj_est @ T_obj_gripper``) and is judged on the true mesh at its true
  pose (``T_world_obj``); a gripper that would go through the table (z < 0 in the world) fails
  with reason ``table_collision`` before simulation.
- ``canonical``: the grasp is judged directly on the true canonical mesh, which isolates the
  quality of the transfer from the pose error.

Omni-grasp scores all valid grasps of an object (or a seeded uniform sample of at most
``max_scored`` of them: an unbiased estimate whose interval is reported); best-grasp scores the
top-ranked grasp (rank 0), which is always in the sample.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fgcore import gripper
from fgcore.lazy import lazy
from fgcore.transforms import invert
from fgcore.schemas import EVAL_SCHEMA  # noqa: F401 (re-exported)

fg_sim = lazy("fgcore.sim")


def executed_poses(T_obj_gripper: np.ndarray, T_cam_obj_est: np.ndarray, T_world_cam: np.ndarray, T_world_obj: np.ndarray) -> np.ndarray:
    """(N, 4, 4) grasps in the estimated canonical frame -> (N, 4, 4) in the true object frame."""
    T_world_g = T_world_cam @ T_cam_obj_est @ np.asarray(T_obj_gripper, dtype=np.float64)
    return invert(T_world_obj) @ T_world_g


def table_collisions(T_obj_gripper: np.ndarray, widths: np.ndarray, T_world_obj: np.ndarray, tolerance: float = 0.002) -> np.ndarray:
    """(N,) bool: the gripper's box model at its opening reaches below the table plane z = 0."""
    T_world = T_world_obj @ np.asarray(T_obj_gripper, dtype=np.float64).reshape(-1, 4, 4)
    if len(T_world) == 0:
        return np.zeros(0, dtype=bool)
    return gripper.box_points_at(T_world, widths, spacing=0.01)[..., 2].min(axis=1) < -tolerance


def scoring_sample(n_valid: int, max_scored: int, rng: np.random.Generator, best: int | None = 0) -> np.ndarray:
    """Indices of the grasps to score: all when ``max_scored <= 0`` or n_valid <= max_scored, else a
    uniform sample without replacement of ``max_scored`` that also contains ``best`` (sorted)."""
    if n_valid == 0:
        return np.zeros(0, dtype=np.int64)
    if max_scored <= 0 or n_valid <= max_scored:
        return np.arange(n_valid)
    pick = rng.choice(n_valid, size=max_scored, replace=False)
    if best is not None and best not in pick:
        pick[0] = best
    return np.sort(pick)


@dataclass(frozen=True)
class Scored:
    """Verdicts for a sample of one object's grasps: indices into the object's grasps, success, reason."""

    index: np.ndarray
    success: np.ndarray
    reason: list[str]


def score(true_mesh, T_true: np.ndarray, widths: np.ndarray | None, index: np.ndarray, sim_config, runner, table_mask: np.ndarray | None = None) -> Scored:
    """Run the simulator on the grasps ``index`` of ``T_true`` (true object frame) -> Scored.

    ``table_mask`` (N,) marks grasps that fail with ``table_collision`` without simulation.
    """
    index = np.asarray(index, dtype=np.int64)
    success = np.zeros(len(index), dtype=bool)
    reason = ["table_collision"] * len(index)
    hit = table_mask[index] if table_mask is not None else np.zeros(len(index), dtype=bool)
    todo = index[~hit]
    if len(todo):
        w = None if widths is None else np.asarray(widths)[todo]
        results = fg_sim.run_trials(true_mesh, np.asarray(T_true)[todo], w, sim_config, runner, progress=False)
        k = np.flatnonzero(~hit)
        for j, r in zip(k, results):
            success[j] = r.success
            reason[j] = r.reason
    return Scored(index, success, reason)
