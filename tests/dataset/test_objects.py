"""objects/v1 table helpers: schema round trip, bad files, mesh loading."""

from __future__ import annotations

import pyarrow as pa
import pytest
import trimesh

from fgcore.artifacts import write_table
from fgcore.dataset.objects import OBJECTS_SCHEMA, accepted, keypoints, load_mesh, read_objects
from fgcore.errors import ArtifactError, FuncGraspError


def _rows(tmp_path):
    trimesh.creation.box(extents=(0.01, 0.02, 0.03)).export(tmp_path / "a.ply")
    base = dict(category="mug", source="procedural", base_shape="mug_000", taper=1.0, stretch=1.0,
                volume=6e-6, watertight=True, repairs="")
    return [
        dict(base, object_id="mug_000_orig", augmentation="orig", split="train", extents=[0.01, 0.02, 0.03],
             mesh_path=str(tmp_path / "a.ply"), rejection_reason=None, keypoints_json='{"rim_front": [0.1, 0.0, 0.2]}'),
        dict(base, object_id="mug_001_orig", base_shape="mug_001", augmentation="orig", split=None, extents=None,
             volume=None, watertight=False, mesh_path=None, rejection_reason="not_watertight", keypoints_json="{}"),
    ]


def test_round_trip_and_helpers(tmp_path):
    rows = _rows(tmp_path)
    write_table({f.name: [r[f.name] for r in rows] for f in OBJECTS_SCHEMA}, OBJECTS_SCHEMA, tmp_path / "o.parquet")
    t = read_objects(tmp_path / "o.parquet")
    assert t.schema.equals(OBJECTS_SCHEMA, check_metadata=False) and t.num_rows == 2
    ok = accepted(t)
    assert [r["object_id"] for r in ok] == ["mug_000_orig"] and accepted(t, split="test") == []
    assert keypoints(ok[0])["rim_front"].tolist() == [0.1, 0.0, 0.2]
    assert load_mesh(ok[0], root="/").extents.tolist() == pytest.approx([0.01, 0.02, 0.03])
    with pytest.raises(FuncGraspError, match="mug_001_orig.*not_watertight"):
        load_mesh(t.to_pylist()[1])


def test_bad_files(tmp_path):
    pa_tab = pa.table({"x": [1]})
    import pyarrow.parquet as pq

    pq.write_table(pa_tab, tmp_path / "other.parquet")
    with pytest.raises(ArtifactError, match="other.parquet: schema is None"):
        read_objects(tmp_path / "other.parquet")
    with pytest.raises(ArtifactError, match="not found"):
        read_objects(tmp_path / "missing.parquet")
    (tmp_path / "bad.ply").write_text("nonsense")
    with pytest.raises(ArtifactError, match="bad.ply"):
        load_mesh(tmp_path / "bad.ply")
