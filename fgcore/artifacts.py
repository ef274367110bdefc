"""Artifact I/O shared by all stages: atomic writes, versioned Parquet schemas, poses, JSON.

Rules (see docs/ARTIFACTS.md):

- Every table has a module-level ``pyarrow`` schema carrying ``funcgrasp.schema: <name>/v<k>`` in
  its metadata; ``write_table`` casts to it and ``read_table`` checks the name and casts back
  (Parquet renames list children, so the cast restores ``element``).
- A 4x4 pose is ``fixed_size_list<float64>[16]`` row-major (``POSE_TYPE``).
- Outputs are written to a temporary sibling and renamed, so a killed stage leaves no half file.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import tempfile
from pathlib import Path
from typing import Any, Iterator, Mapping

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from fgcore.errors import ArtifactError

SCHEMA_KEY = b"funcgrasp.schema"

POSE_TYPE = pa.list_(pa.field("element", pa.float64()), 16)
"""A 4x4 homogeneous transform, row-major, as a fixed-size list of 16 float64."""

VEC3_TYPE = pa.list_(pa.field("element", pa.float64()), 3)
"""A 3-vector as a fixed-size list of 3 float64."""


def schema(name: str, fields: list[pa.Field]) -> pa.Schema:
    """A table schema tagged ``funcgrasp.schema: name`` (e.g. ``"objects/v1"``)."""
    if "/v" not in name:
        raise ValueError(f"schema name {name!r} must look like 'table/v1'")
    return pa.schema(fields, metadata={SCHEMA_KEY: name.encode()})


def schema_name(s: pa.Schema) -> str | None:
    """The ``funcgrasp.schema`` tag of a schema, or None."""
    meta = s.metadata or {}
    value = meta.get(SCHEMA_KEY)
    return value.decode() if value is not None else None


def _umask() -> int:
    """The process umask (read by setting and restoring it)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    return True


def clean_stale_temporaries(path: str | Path) -> list[Path]:
    """Remove the temporaries a killed writer of ``path`` left beside it -> the paths removed.

    Temporaries are ``.<name>.<pid>.<random>.tmp`` (``atomic_path`` / ``atomic_dir``); one whose
    writer process is gone is removed, as are ``.<name>.<random>.tmp`` of older versions (no pid).
    A live writer's temporary is kept, so two processes never delete each other's work.
    """
    path = Path(path)
    if not path.parent.is_dir():
        return []
    pattern = re.compile(rf"^\.{re.escape(path.name)}\.(?:(\d+)\.)?[A-Za-z0-9_]+\.tmp$")
    removed = []
    for entry in path.parent.iterdir():
        m = pattern.match(entry.name)
        if m is None:
            continue
        pid = int(m.group(1)) if m.group(1) else None
        if pid is not None and (pid == os.getpid() or _pid_alive(pid)):
            continue
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry, ignore_errors=True)
        else:
            entry.unlink(missing_ok=True)
        removed.append(entry)
    return removed


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success rename it onto ``path``.

    On an exception the temporary file is removed and ``path`` is untouched. The file gets the
    mode a plain ``open`` would give (0666 less the umask), not ``mkstemp``'s 0600; temporaries
    of an earlier killed writer are removed first (``clean_stale_temporaries``).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    clean_stale_temporaries(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.{os.getpid()}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        os.chmod(tmp_path, 0o666 & ~_umask())
        yield tmp_path
        os.replace(tmp_path, path)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


SIDECARS: Mapping[str, str] = {"metrics.json": "metrics.json", "history.csv": "history.csv",
                                "dvclive/plots/metrics": "curves"}
"""Members of a per-category output folder that are kept *beside* it, as ``<folder>.<name>``
(``artifacts/train_pose/mug.metrics.json``, ``mug.curves/``): DVC reads a stage's metrics and
plots only from outputs of their own, and an output may not lie inside another (the folder), so a
matrix stage declares ``${item.category}.metrics.json`` / ``.curves`` / ``.history.csv`` in
dvc.yaml and dvc.yaml names no category."""


def beside(folder: str | Path, name: str) -> Path:
    """The sidecar ``name`` of an output ``folder``: ``<parent>/<folder name>.<name>``."""
    folder = Path(folder)
    return folder.with_name(f"{folder.name}.{name}")


def _move_beside(tmp: Path, path: Path, sidecars: Mapping[str, str]) -> None:
    """Move each member of ``tmp`` named in ``sidecars`` to ``beside(path, name)``, replacing the
    old one (an old sidecar whose member was not written is removed, so none is stale)."""
    for member, name in sidecars.items():
        src, dst = tmp / member, beside(path, name)
        if dst.is_dir() and not dst.is_symlink():
            shutil.rmtree(dst)
        elif dst.exists() or dst.is_symlink():
            dst.unlink()
        if src.exists():
            os.replace(src, dst)
            for parent in src.parents:  # drop the folders the move emptied (dvclive/plots)
                if parent == tmp or any(parent.iterdir()):
                    break
                parent.rmdir()


@contextlib.contextmanager
def atomic_dir(path: str | Path, sidecars: Mapping[str, str] | None = None) -> Iterator[Path]:
    """Yield a fresh temporary directory beside ``path``; on success it replaces ``path`` whole.

    Use for a stage's output folder: a killed stage leaves the previous folder (or none), never a
    mix, and its temporary folder is removed by the next run. On an exception the temporary
    directory is removed. The folder's mode is 0777 less the umask (not ``mkdtemp``'s 0700).
    ``sidecars`` ({member: name}, e.g. ``SIDECARS``): members written into the temporary folder
    that end up beside ``path`` instead (``beside(path, name)``), moved there just before the
    folder (a stage killed between the two has no complete output, and DVC reruns it).
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ArtifactError(f"{path}: exists and is not a folder; an output folder would replace it (choose another --out)")
    path.parent.mkdir(parents=True, exist_ok=True)
    clean_stale_temporaries(path)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.{os.getpid()}.", suffix=".tmp", dir=path.parent))
    try:
        os.chmod(tmp, 0o777 & ~_umask())
        yield tmp
        _move_beside(tmp, path, sidecars or {})
        if path.exists():
            old = path.with_name(f".{path.name}.old")
            if old.exists():
                shutil.rmtree(old)
            os.replace(path, old)
            os.replace(tmp, path)
            shutil.rmtree(old)
        else:
            os.replace(tmp, path)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)


def safe_name(view_id: str) -> str:
    """A file name for a view id (``obj/3`` -> ``obj__3``)."""
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in view_id.replace("/", "__"))


def write_table(data: pa.Table | Mapping[str, Any], table_schema: pa.Schema, path: str | Path) -> None:
    """Write ``data`` (a Table or a column mapping) cast to ``table_schema`` atomically as Parquet."""
    if not isinstance(data, pa.Table):
        data = pa.table({f.name: data[f.name] for f in table_schema}, schema=table_schema)
    else:
        data = data.select([f.name for f in table_schema]).cast(table_schema)
    data = data.replace_schema_metadata(table_schema.metadata)
    with atomic_path(path) as tmp:
        pq.write_table(data, tmp, compression="zstd")


def read_table(path: str | Path, table_schema: pa.Schema) -> pa.Table:
    """Read a Parquet artifact, check its ``funcgrasp.schema`` tag and cast it to ``table_schema``."""
    path = Path(path)
    if not path.is_file():
        raise ArtifactError(f"{path}: artifact not found")
    try:  # ParquetFile, not pq.read_table: that goes through pyarrow.dataset, which imports pandas (~0.4 s a process)
        with pq.ParquetFile(path) as pf:
            table = pf.read()
    except Exception as exc:  # pyarrow raises several types for corrupt files
        raise ArtifactError(f"{path}: not a readable Parquet file ({type(exc).__name__})") from None
    want, got = schema_name(table_schema), schema_name(table.schema)
    if got != want:
        raise ArtifactError(f"{path}: schema is {got!r}, expected {want!r}")
    missing = [f.name for f in table_schema if f.name not in table.column_names]
    if missing:
        raise ArtifactError(f"{path}: missing column {missing[0]!r}")
    return table.select([f.name for f in table_schema]).cast(table_schema)


def poses_to_arrow(poses: np.ndarray) -> pa.Array:
    """(N, 4, 4) float -> ``POSE_TYPE`` array (row-major)."""
    poses = np.asarray(poses, dtype=np.float64)
    if poses.ndim != 3 or poses.shape[1:] != (4, 4):
        raise ValueError(f"poses must be (N, 4, 4), got {poses.shape}")
    flat = pa.array(poses.reshape(-1), type=pa.float64())
    return pa.FixedSizeListArray.from_arrays(flat, type=POSE_TYPE)


def arrow_to_poses(column: pa.Array | pa.ChunkedArray) -> np.ndarray:
    """``POSE_TYPE`` column -> (N, 4, 4) float64."""
    return fixed_list_to_numpy(column, 16).reshape(-1, 4, 4)


def vectors_to_arrow(vectors: np.ndarray) -> pa.Array:
    """(N, 3) float -> ``VEC3_TYPE`` array."""
    vectors = np.asarray(vectors, dtype=np.float64).reshape(-1, 3)
    return pa.FixedSizeListArray.from_arrays(pa.array(vectors.reshape(-1)), type=VEC3_TYPE)


def fixed_list_to_numpy(column: pa.Array | pa.ChunkedArray, size: int) -> np.ndarray:
    """A fixed-size-list column -> (N, size) float64."""
    if isinstance(column, pa.ChunkedArray):
        column = column.combine_chunks()
    if len(column) == 0:
        return np.zeros((0, size))
    return numeric_to_numpy(column.flatten()).reshape(-1, size)


def numeric_to_numpy(column: pa.Array | pa.ChunkedArray) -> np.ndarray:
    """A numeric or boolean (chunked) Arrow array -> (N,) float64, a writable copy; nulls -> nan.

    Read from the Arrow buffer: pyarrow's ``to_numpy`` (and ``pyarrow.compute``'s ``fill_null``)
    import pandas on first use, 0.3 s of a ``funcgrasp predict`` process that needs no pandas."""
    if isinstance(column, pa.ChunkedArray):
        column = column.combine_chunks()
    arr = column if column.type == pa.float64() else column.cast(pa.float64())
    if len(arr) == 0:
        return np.zeros(0)
    out = np.frombuffer(arr.buffers()[1], dtype=np.float64, count=len(arr), offset=arr.offset * 8).copy()
    if arr.null_count:
        bits = np.unpackbits(np.frombuffer(arr.buffers()[0], dtype=np.uint8), bitorder="little")
        out[~bits[arr.offset:arr.offset + len(arr)].astype(bool)] = np.nan
    return out


def write_json(obj: Any, path: str | Path) -> None:
    """Write ``obj`` as sorted, indented JSON atomically (metrics files, reports)."""
    text = json.dumps(_jsonable(obj), indent=2, sort_keys=True) + "\n"
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def read_json(path: str | Path) -> Any:
    """Read a JSON artifact with a one-line error if missing or malformed."""
    path = Path(path)
    if not path.is_file():
        raise ArtifactError(f"{path}: artifact not found")
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ArtifactError(f"{path}: not valid JSON (line {exc.lineno})") from None


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        value = float(obj)
        return round(value, 6) if np.isfinite(value) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def require(path: str | Path, made_by: str) -> Path:
    """Return ``path`` if it exists, else a one-line error naming the dvc target that makes it."""
    path = Path(path)
    if not path.exists():
        raise ArtifactError(f"{path}: missing; run `dvc repro {made_by}` first")
    return path
