"""The grasps table (``grasps/v1``): one row per grasp, shared by labels, NSGF output and evaluation.

Poses are ``T_obj_gripper`` in the object's metric canonical frame (docs/DESIGN.md) unless a
stage says otherwise; ``T_cam_gripper`` is filled where a camera is known (predict).
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np
import pyarrow as pa

from fgcore import gripper
from fgcore.artifacts import (
    POSE_TYPE,
    arrow_to_poses,
    numeric_to_numpy,
    poses_to_arrow,
    read_table,
    vectors_to_arrow,
    write_table,
)
from fgcore.schemas import GRASPS_SCHEMA  # noqa: F401 (re-exported)


def make_grasps_table(
    T_obj_gripper: np.ndarray,
    width: np.ndarray,
    *,
    object_id: str | None = None,
    origin: str,
    success: Sequence[bool | None] | np.ndarray | None = None,
    failure_reason: Sequence[str | None] | None = None,
    validity: np.ndarray | None = None,
    confidence: np.ndarray | None = None,
    rank: np.ndarray | None = None,
    T_cam_gripper: np.ndarray | None = None,
) -> pa.Table:
    """Build a ``grasps/v1`` table from (N, 4, 4) poses and (N,) widths plus optional columns."""
    T = np.asarray(T_obj_gripper, dtype=np.float64).reshape(-1, 4, 4)
    w = np.asarray(width, dtype=np.float64).reshape(-1)
    n = len(T)
    c = gripper.contacts(T, w)

    def opt(values, typ):
        if values is None:
            return pa.nulls(n, type=typ)
        return pa.array(list(np.asarray(values).tolist()) if not isinstance(values, list) else values, type=typ)

    cols = {
        "grasp_id": pa.array(np.arange(n, dtype=np.int64)),
        "object_id": pa.array([object_id] * n, type=pa.string()),
        "T_obj_gripper": poses_to_arrow(T),
        "T_cam_gripper": poses_to_arrow(T_cam_gripper) if T_cam_gripper is not None else pa.nulls(n, type=POSE_TYPE),
        "width": pa.array(w),
        "contact_left": vectors_to_arrow(c[:, 0]),
        "contact_right": vectors_to_arrow(c[:, 1]),
        "success": opt(success, pa.bool_()),
        "failure_reason": pa.array(list(failure_reason), type=pa.string()) if failure_reason is not None else pa.nulls(n, type=pa.string()),
        "validity": opt(validity, pa.float64()),
        "confidence": opt(confidence, pa.float64()),
        "rank": opt(rank, pa.int64()),
        "origin": pa.array([origin] * n, type=pa.string()),
    }
    return pa.table(cols, schema=GRASPS_SCHEMA)


def write_grasps(table: pa.Table, path: str | Path) -> None:
    """Write a ``grasps/v1`` table atomically."""
    write_table(table, GRASPS_SCHEMA, path)


def read_grasps(path: str | Path) -> pa.Table:
    """Read and cast a ``grasps/v1`` table (one-line error if missing or of another schema)."""
    return read_table(path, GRASPS_SCHEMA)


def poses_and_widths(table: pa.Table) -> tuple[np.ndarray, np.ndarray]:
    """(N, 4, 4) ``T_obj_gripper`` and (N,) widths of a grasps table."""
    return arrow_to_poses(table.column("T_obj_gripper")), numeric_to_numpy(table.column("width"))


def keep_ranked(table: pa.Table, keep: np.ndarray) -> pa.Table:
    """Rows ``keep`` ((N,) bool) of a ranked grasps table, order kept, ``grasp_id`` and ``rank`` renumbered 0..K-1."""
    return take_ranked(table, np.flatnonzero(np.asarray(keep, dtype=bool)))


def take_ranked(table: pa.Table, idx: np.ndarray) -> pa.Table:
    """Rows ``idx`` ((K,) int) of a grasps table in that order, ``grasp_id`` and ``rank`` renumbered 0..K-1."""
    idx = np.asarray(idx, dtype=np.int64).reshape(-1)
    t = table.take(pa.array(idx, pa.int64()))
    n = np.arange(len(idx), dtype=np.int64)
    for name in ("grasp_id", "rank"):
        i = t.schema.get_field_index(name)
        t = t.set_column(i, t.schema.field(name), pa.array(n))
    return t
