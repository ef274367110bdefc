"""Artifact I/O: atomic writes, schema tags, cast on read, pose round trips."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest

from fgcore.artifacts import (
    POSE_TYPE,
    SIDECARS,
    arrow_to_poses,
    atomic_dir,
    atomic_path,
    beside,
    poses_to_arrow,
    read_json,
    read_table,
    schema,
    write_json,
    write_table,
)
from fgcore.errors import ArtifactError

DEMO = schema("demo/v1", [pa.field("name", pa.string()), pa.field("pose", POSE_TYPE)])


def test_table_round_trip_and_bytes(tmp_path):
    rng = np.random.default_rng(0)
    poses = rng.normal(size=(5, 4, 4))
    data = {"name": pa.array(list("abcde")), "pose": poses_to_arrow(poses)}
    write_table(data, DEMO, tmp_path / "a.parquet")
    write_table(data, DEMO, tmp_path / "b.parquet")
    assert (tmp_path / "a.parquet").read_bytes() == (tmp_path / "b.parquet").read_bytes()
    table = read_table(tmp_path / "a.parquet", DEMO)
    assert table.schema.field("pose").type == POSE_TYPE
    np.testing.assert_array_equal(arrow_to_poses(table.column("pose")), poses)


def test_read_is_pyarrow_read_table_without_pandas(tmp_path):
    """``read_table`` gives what ``pyarrow.parquet.read_table`` gives (values, schema, metadata)
    and does not import pandas (which ``pq.read_table`` does through pyarrow.dataset)."""
    import subprocess
    import sys

    import pyarrow.parquet as pq

    rng = np.random.default_rng(1)
    write_table({"name": pa.array(list("xyz")), "pose": poses_to_arrow(rng.normal(size=(3, 4, 4)))}, DEMO, tmp_path / "a.parquet")
    ours, theirs = read_table(tmp_path / "a.parquet", DEMO), pq.read_table(tmp_path / "a.parquet").cast(DEMO)
    assert ours.equals(theirs, check_metadata=True)
    code = ("import sys; import pyarrow as pa; from fgcore.artifacts import POSE_TYPE, read_table, schema; "
            "demo = schema('demo/v1', [pa.field('name', pa.string()), pa.field('pose', POSE_TYPE)]); "
            f"read_table({str(tmp_path / 'a.parquet')!r}, demo); assert 'pandas' not in sys.modules, 'pandas imported'")
    root = Path(__file__).resolve().parents[1]
    res = subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr


def test_read_rejects_wrong_schema_and_missing(tmp_path):
    other = schema("other/v1", [pa.field("name", pa.string())])
    write_table({"name": pa.array(["x"])}, other, tmp_path / "o.parquet")
    with pytest.raises(ArtifactError, match="schema is 'other/v1', expected 'demo/v1'"):
        read_table(tmp_path / "o.parquet", DEMO)
    with pytest.raises(ArtifactError, match="artifact not found"):
        read_table(tmp_path / "none.parquet", DEMO)
    (tmp_path / "junk.parquet").write_text("not parquet")
    with pytest.raises(ArtifactError, match="not a readable Parquet file"):
        read_table(tmp_path / "junk.parquet", DEMO)


def test_atomic_path_leaves_nothing_on_failure(tmp_path):
    target = tmp_path / "x.txt"
    target.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("killed")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.txt"]


def test_atomic_dir_replaces_whole(tmp_path):
    out = tmp_path / "stage"
    with atomic_dir(out) as d:
        (d / "a").write_text("1")
    with pytest.raises(RuntimeError):
        with atomic_dir(out) as d:
            (d / "b").write_text("2")
            raise RuntimeError("killed")
    assert sorted(p.name for p in out.iterdir()) == ["a"]
    with atomic_dir(out) as d:
        (d / "c").write_text("3")
    assert sorted(p.name for p in out.iterdir()) == ["c"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["stage"]


def test_sidecars_end_beside_the_folder_and_never_go_stale(tmp_path):
    out = tmp_path / "train_pose" / "mug"
    with atomic_dir(out, SIDECARS) as d:
        write_json({"loss": 1.0}, d / "metrics.json")
        (d / "dvclive" / "plots" / "metrics" / "train").mkdir(parents=True)
        (d / "dvclive" / "plots" / "metrics" / "train" / "loss.tsv").write_text("step\tloss\n0\t1.0\n")
        write_json({"summary": 1}, d / "dvclive" / "metrics.json")
        (d / "model.pt").write_text("m")
    assert beside(out, "metrics.json") == tmp_path / "train_pose" / "mug.metrics.json"
    assert read_json(beside(out, "metrics.json")) == {"loss": 1.0}
    assert (beside(out, "curves") / "train" / "loss.tsv").is_file()
    assert sorted(p.name for p in out.rglob("*")) == ["dvclive", "metrics.json", "model.pt"]  # dvclive/plots emptied, removed
    assert sorted(p.name for p in out.parent.iterdir()) == ["mug", "mug.curves", "mug.metrics.json"]
    with atomic_dir(out, SIDECARS) as d:  # a rerun without curves removes the old ones
        write_json({"loss": 0.5}, d / "metrics.json")
    assert read_json(beside(out, "metrics.json")) == {"loss": 0.5}
    assert sorted(p.name for p in out.parent.iterdir()) == ["mug", "mug.metrics.json"]
    with pytest.raises(RuntimeError):  # a failed run leaves the previous sidecars and folder
        with atomic_dir(out, SIDECARS) as d:
            write_json({"loss": 9.0}, d / "metrics.json")
            raise RuntimeError("killed")
    assert read_json(beside(out, "metrics.json")) == {"loss": 0.5}


def test_json_round_trip(tmp_path):
    write_json({"b": np.float32(0.5), "a": [np.int64(2), np.nan]}, tmp_path / "m.json")
    assert read_json(tmp_path / "m.json") == {"a": [2, None], "b": 0.5}
    (tmp_path / "bad.json").write_text("{")
    with pytest.raises(ArtifactError, match="not valid JSON"):
        read_json(tmp_path / "bad.json")


def test_outputs_respect_the_umask(tmp_path):
    import os
    import stat

    old = os.umask(0o022)
    try:
        with atomic_path(tmp_path / "f.txt") as tmp:
            tmp.write_text("x")
        with atomic_dir(tmp_path / "d") as d:
            (d / "a").write_text("1")
        os.umask(0o077)
        write_json({"a": 1}, tmp_path / "private.json")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "f.txt").stat().st_mode) == 0o644
    assert stat.S_IMODE((tmp_path / "d").stat().st_mode) == 0o755
    assert stat.S_IMODE((tmp_path / "private.json").stat().st_mode) == 0o600


def test_stale_temporaries_of_dead_writers_are_removed(tmp_path):
    import os
    import subprocess
    import sys

    from fgcore.artifacts import clean_stale_temporaries

    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    dead_pid = int(dead.stdout)
    (tmp_path / f".stage.{dead_pid}.abc123.tmp").mkdir()  # a killed writer's folder
    (tmp_path / ".stage.k3j_x9q2.tmp").mkdir()  # an older version's (no pid)
    (tmp_path / f".stage.{os.getppid()}.live.tmp").mkdir()  # a live writer's: kept
    (tmp_path / f".stage.other.{dead_pid}.abc.tmp").mkdir()  # another output's (stage.other): kept
    (tmp_path / ".stage.old").mkdir()
    removed = clean_stale_temporaries(tmp_path / "stage")
    assert sorted(p.name for p in removed) == sorted([f".stage.{dead_pid}.abc123.tmp", ".stage.k3j_x9q2.tmp"])
    with atomic_dir(tmp_path / "stage") as d:
        (d / "a").write_text("1")
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == sorted(["stage", ".stage.old", f".stage.{os.getppid()}.live.tmp", f".stage.other.{dead_pid}.abc.tmp"])


def test_atomic_dir_refuses_to_replace_a_file(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(ArtifactError, match="notes.txt: exists and is not a folder"):
        with atomic_dir(tmp_path / "notes.txt"):
            raise AssertionError("the body must not run")
    assert (tmp_path / "notes.txt").read_text() == "mine"


def test_numeric_to_numpy_reads_every_layout_without_pandas(tmp_path):
    """``numeric_to_numpy``: chunked, sliced, integer, boolean and null-holding arrays give what
    ``to_numpy`` gives (nulls as nan), as writable float64 copies; and, in a fresh interpreter,
    reading poses and widths imports no pandas (pyarrow's ``to_numpy`` does)."""
    import subprocess
    import sys

    from fgcore.artifacts import fixed_list_to_numpy, numeric_to_numpy

    chunked = pa.chunked_array([pa.array([1.5, 2.5]), pa.array([3.5, 4.5, 5.5])])
    np.testing.assert_array_equal(numeric_to_numpy(chunked), [1.5, 2.5, 3.5, 4.5, 5.5])
    np.testing.assert_array_equal(numeric_to_numpy(pa.array([1.0, 2.0, 3.0, 4.0]).slice(1, 2)), [2.0, 3.0])
    np.testing.assert_array_equal(numeric_to_numpy(pa.array([3, -1], type=pa.int32())), [3.0, -1.0])
    np.testing.assert_array_equal(numeric_to_numpy(pa.array([True, False])), [1.0, 0.0])
    with_nulls = pa.array([1.0, None, 3.0, None, 5.0, 6.0, 7.0, 8.0, None]).slice(1)
    np.testing.assert_array_equal(numeric_to_numpy(with_nulls), [np.nan, 3.0, np.nan, 5.0, 6.0, 7.0, 8.0, np.nan])
    out = numeric_to_numpy(pa.array([1.0, 2.0]))
    out[0] = 9.0  # a copy, not a read-only view of the Arrow buffer
    assert out.dtype == np.float64 and numeric_to_numpy(pa.array([], type=pa.float64())).shape == (0,)
    poses = np.random.default_rng(2).normal(size=(4, 4, 4))
    np.testing.assert_array_equal(fixed_list_to_numpy(pa.chunked_array([poses_to_arrow(poses[:1]), poses_to_arrow(poses[1:])]), 16),
                                  poses.reshape(-1, 16))
    write_table({"name": pa.array(list("ab")), "pose": poses_to_arrow(poses[:2])}, DEMO, tmp_path / "a.parquet")
    code = ("import sys; import pyarrow as pa; from fgcore.artifacts import POSE_TYPE, arrow_to_poses, read_table, schema; "
            "demo = schema('demo/v1', [pa.field('name', pa.string()), pa.field('pose', POSE_TYPE)]); "
            f"t = read_table({str(tmp_path / 'a.parquet')!r}, demo); arrow_to_poses(t.column('pose')); "
            "assert 'pandas' not in sys.modules, 'pandas imported'")
    res = subprocess.run([sys.executable, "-c", code], cwd=Path(__file__).resolve().parents[1], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
