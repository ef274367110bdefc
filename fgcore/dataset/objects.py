"""The ``objects/v1`` table (artifacts/augment/objects.parquet) and mesh loading.

One row per object, accepted or rejected (see docs/DESIGN.md). ``repairs`` (an addition to
the DESIGN columns) lists the repair actions applied to the base mesh, ";"-joined, "" if none.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import pyarrow as pa
import trimesh

from fgcore.artifacts import fixed_list_to_numpy, read_table
from fgcore.errors import ArtifactError, FuncGraspError
from fgcore.schemas import OBJECTS_SCHEMA  # noqa: F401 (re-exported)


def read_objects(path: str | Path) -> pa.Table:
    """Read objects.parquet, checked and cast to ``OBJECTS_SCHEMA``."""
    return read_table(path, OBJECTS_SCHEMA)


def accepted(table: pa.Table, category: str | None = None, split: str | None = None) -> list[dict[str, Any]]:
    """Rows (as dicts) with a mesh, optionally of one category and split, in table order."""
    rows = []
    for row in table.to_pylist():
        if row["mesh_path"] is None:
            continue
        if category is not None and row["category"] != category:
            continue
        if split is not None and row["split"] != split:
            continue
        rows.append(row)
    return rows


def keypoints(row: Mapping[str, Any]) -> dict[str, np.ndarray]:
    """The keypoints of a row as {name: (3,) float64} in the canonical frame."""
    return {k: np.asarray(v, dtype=np.float64) for k, v in json.loads(row.get("keypoints_json") or "{}").items()}


def extents(table: pa.Table) -> np.ndarray:
    """(N, 3) float64 extents column (NaN rows for rejected objects)."""
    col = table.column("extents").combine_chunks()
    out = np.full((len(col), 3), np.nan)
    valid = ~np.asarray(col.is_null().to_numpy(zero_copy_only=False))
    if valid.any():
        out[valid] = fixed_list_to_numpy(col.filter(pa.array(valid)), 3)
    return out


def load_mesh(row_or_path: Mapping[str, Any] | str | Path, root: str | Path = ".") -> trimesh.Trimesh:
    """Load an object's canonical mesh from a row of objects.parquet or a mesh path.

    A row's ``mesh_path`` is relative to the repository root, ``root``. Rejected rows, missing
    or unreadable files raise a one-line error naming the object or file.
    """
    if isinstance(row_or_path, Mapping):
        rel = row_or_path.get("mesh_path")
        if rel is None:
            raise FuncGraspError(f"object {row_or_path.get('object_id')!r}: rejected ({row_or_path.get('rejection_reason')}), no mesh")
        path = Path(root) / rel
    else:
        path = Path(row_or_path)
    if not path.is_file():
        raise ArtifactError(f"{path}: mesh file not found")
    try:
        mesh = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:
        raise ArtifactError(f"{path}: not a readable mesh ({type(exc).__name__})") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ArtifactError(f"{path}: no triangles in mesh file")
    return mesh
