"""The index table beside a recording (``artifacts/render/views.parquet``, ``views/v1``).

One row per view: ids, log time, poses and K (row-major, flattened), image size and mask pixel
counts; the schema is ``fgcore.schemas.VIEWS_SCHEMA``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import pyarrow as pa

from fgcore.artifacts import read_table
from fgcore.schemas import VIEWS_SCHEMA
from fgcore.views.view import View


def index_row(view: View, view_index: int) -> dict[str, Any]:
    """One ``views/v1`` row (a dict) for ``view`` at position ``view_index`` of its recording."""
    return {
        "view_index": int(view_index),
        "view_id": view.view_id,
        "object_id": view.object_id,
        "category": view.category,
        "split": view.split,
        "log_time_ns": int(view.log_time_ns),
        "T_world_cam": view.T_world_cam.reshape(-1).tolist(),
        "T_world_obj": None if view.T_world_obj is None else view.T_world_obj.reshape(-1).tolist(),
        "n_mask_pixels": int(view.mask.sum()) if view.mask is not None else 0,
        "n_valid_mask_pixels": int(view.valid().sum()) if view.mask is not None else 0,
        "K": view.K.reshape(-1).tolist(),
        "width": view.width,
        "height": view.height,
    }


def views_table(rows: Sequence[dict[str, Any]] | Sequence[View]):
    """A ``views/v1`` table from ``index_row`` dicts (or from Views, indexed in order)."""
    rows = [index_row(r, i) if isinstance(r, View) else r for i, r in enumerate(rows)]
    return pa.Table.from_pylist(rows, schema=VIEWS_SCHEMA)


def read_view_index(path: str | Path):
    """Read ``views.parquet`` (``views/v1``), checked and cast (one-line error if missing/other)."""
    return read_table(path, VIEWS_SCHEMA)
