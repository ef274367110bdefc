"""The annotate_source logic end to end on a tiny procedural objects table (and ACRONYM, flex labels)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pyarrow as pa
import pytest
import trimesh

from fgcore.acronym import read_acronym
from fgcore.artifacts import beside, read_json, vectors_to_arrow, write_table
from fgcore.categories import BUILTIN
from fgcore.config import BaseConfig
from fgcore.errors import FuncGraspError
from fgcore.grasps import poses_and_widths, read_grasps
from fgcore.labelling.source import AnnotateSourceConfig, annotate_source, write_source
from fgcore.sim import SimConfig


def _objects(tmp_path):
    from fgcore.dataset.objects import OBJECTS_SCHEMA

    mesh = trimesh.creation.cylinder(radius=0.03, height=0.1, sections=24)
    path = tmp_path / "mug_000.ply"
    mesh.export(path)
    rows = {
        "object_id": ["mug_000_orig"], "category": ["mug"], "source": ["procedural"], "base_shape": ["mug_000"],
        "augmentation": ["orig"], "taper": [1.0], "stretch": [1.0], "split": ["train"],
        "extents": vectors_to_arrow(np.array([mesh.extents])), "volume": [mesh.volume], "watertight": [True],
        "mesh_path": [str(path)], "rejection_reason": [None], "keypoints_json": ["{}"], "repairs": [""],
    }
    table = pa.table({f.name: rows[f.name] for f in OBJECTS_SCHEMA if f.name in rows})
    out = tmp_path / "objects.parquet"
    write_table(table, OBJECTS_SCHEMA, out)
    return out


def test_procedural_source_artifacts_deterministic(tmp_path):
    objects = _objects(tmp_path)
    cfg = AnnotateSourceConfig(n_grasps=16, processes=1, plot_grasps=8, scene_grasps=8)
    dirs = []
    for k in range(2):
        labels = annotate_source("mug", BaseConfig(), cfg, SimConfig(), objects)
        dirs.append(write_source(labels, "mug", tmp_path / f"out{k}" / "mug", cfg, SimConfig()))
    d = dirs[0]
    names = {p.name for p in d.iterdir()}
    assert names == {"source_grasps.parquet", "source.h5", "mesh.ply", "grasps.png", "grasps.mcap"}
    assert not (d / "metrics.json").exists()  # kept beside the folder, where DVC reads it (SIDECARS)
    table = read_grasps(d / "source_grasps.parquet")
    T, w = poses_and_widths(table)
    h5 = read_acronym(d / "source.h5")
    np.testing.assert_array_equal(h5.transforms, T)
    np.testing.assert_array_equal(h5.success, np.array(table.column("success").to_pylist()))
    m = read_json(beside(d, "metrics.json"))
    assert m["n_grasps"] == 16 and 0.5 < m["success_rate"] <= 1.0  # a 6 cm cylinder is easy
    for name in ("source_grasps.parquet", "source.h5", "grasps.mcap"):
        assert (d / name).read_bytes() == (dirs[1] / name).read_bytes(), name
    assert beside(d, "metrics.json").read_bytes() == beside(dirs[1], "metrics.json").read_bytes()


def test_missing_category_object_is_one_line_error(tmp_path):
    objects = _objects(tmp_path)
    with pytest.raises(FuncGraspError, match="bowl"):
        annotate_source("bowl", BaseConfig(), AnnotateSourceConfig(n_grasps=4), SimConfig(), objects)
    no_source = BaseConfig(registry={"mug": dataclasses.replace(BUILTIN["mug"], acronym_source="")})
    with pytest.raises(FuncGraspError, match=r"categories.mug.acronym_source: no ACRONYM source file"):
        annotate_source("mug", no_source, AnnotateSourceConfig(mode="acronym"), SimConfig(), objects)


def test_acronym_source_canonical_frame(acronym_dir):
    h5 = acronym_dir / "grasps" / "Bottle_3108a736282eec1bc58e834f0b160845_0.01685461529193486.h5"
    base = BaseConfig(registry={"bottle": dataclasses.replace(BUILTIN["bottle"], acronym_source=str(h5))})
    labels = annotate_source("bottle", base, AnnotateSourceConfig(mode="acronym"), SimConfig())
    lo, hi = labels.mesh.bounds
    np.testing.assert_allclose((lo + hi) / 2, 0, atol=1e-9)  # bbox centre at the origin
    assert np.argmax(hi - lo) == 2  # the bottle (y-up in the file) now stands along z
    ok = labels.success
    centres = labels.T_obj_gripper[ok, :3, 3] + 0.1034 * labels.T_obj_gripper[ok, :3, 2]
    assert np.mean(((centres > lo - 0.01) & (centres < hi + 0.01)).all(axis=1)) > 0.95
    assert ((labels.widths > 0) & (labels.widths <= 0.08)).mean() > 0.9
