"""Both stages end to end on tiny procedural mugs: outputs, skipped shapes, byte-identical reruns."""

from __future__ import annotations

import hashlib

import numpy as np
import pyarrow as pa
import pytest
import trimesh

from fgcore.artifacts import beside, read_json, read_table
from fgcore.config import BaseConfig, ConfigError, from_dict
from fgcore.errors import FuncGraspError
from fgcore.primitives.config import FitPrimitivesConfig, TrainSegmentationConfig
from fgcore.primitives.pipeline import (
    LABELS_SCHEMA,
    PRIMITIVES_SCHEMA,
    SHAPES_SCHEMA,
    fit_category,
    run_fit_primitives,
    train_category,
)

from .shapes import make_mug

FIT = FitPrimitivesConfig(n_spheres=32, latent_dim=4, hidden=32, layers=1, iterations=20, shapes_per_batch=2,
                          points_per_shape=256, n_near=800, n_uniform=400, test_iterations=5, label_points=256,
                          plot_instances=3, max_error=0.2)
SEG = TrainSegmentationConfig(iterations=6, batch_size=2, n_points=128, k=4, width=8, log_every=2, eval_every=4)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("objs")
    rows, meshes = [], {}
    specs = [("m0", "train", 0.04), ("m1", "train", 0.045), ("m2", "train", 0.035), ("m3", "test", 0.042), ("m4", "test", 0.038)]
    for oid, split, r in specs:
        meshes[oid] = make_mug(radius=r, height=0.1)
        rows.append({"object_id": oid, "category": "mug", "split": split, "mesh_path": oid})
    meshes["tiny"] = trimesh.creation.icosphere(subdivisions=1, radius=1e-4)
    rows.append({"object_id": "tiny", "category": "mug", "split": "train", "mesh_path": "tiny"})
    rows.append({"object_id": "b0", "category": "bowl", "split": "train", "mesh_path": "m0"})
    kp = {oid: {"rim_front": np.array([r, 0.0, 0.05]), "bottom_centre": np.array([0.0, 0.0, -0.05])} for oid, _, r in specs}
    return pa.Table.from_pylist(rows), meshes, kp, root


def _digest(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_fit_and_train_end_to_end(dataset, tmp_path):
    table, meshes, kp, _ = dataset
    base = BaseConfig(seed=0, threads=1)
    out = tmp_path / "fit"
    m = fit_category(base, FIT, "mug", table, lambda row: meshes[row["mesh_path"]], out, kp)
    assert m["n_train"] == 3 and m["n_test"] == 2 and m["n_skipped"] == 1
    assert m["train_near_l1_m"] < 0.02
    shapes = read_table(out / "shapes.parquet", SHAPES_SCHEMA).to_pylist()
    tiny = next(r for r in shapes if r["object_id"] == "tiny")
    assert tiny["status"] == "skipped" and "tiny" in tiny["reason"]
    assert {r["object_id"] for r in shapes} == {"m0", "m1", "m2", "m3", "m4", "tiny"}  # no bowl
    prims = read_table(out / "primitives.parquet", PRIMITIVES_SCHEMA)
    assert prims.num_rows == 5 * 32
    labels = read_table(out / "labels.parquet", LABELS_SCHEMA)
    assert labels.num_rows == 5 * 256
    lab = labels.column("label").to_numpy()
    assert lab.min() >= 0 and lab.max() < 32
    # radii in metres = normalised radii * bbox diagonal
    s = {r["object_id"]: r["scale"] for r in shapes}
    rad, rad_n = prims.column("radius").to_numpy(), prims.column("radius_norm").to_numpy()
    np.testing.assert_allclose(rad[:32], rad_n[:32] * s["m0"])
    assert "correspondence_test" in m and m["correspondence_test"]["cases"] == 4
    assert (out / "primitives.png").stat().st_size > 1000

    again = tmp_path / "fit2"
    fit_category(base, FIT, "mug", table, lambda row: meshes[row["mesh_path"]], again, kp)
    for name in ("labels.parquet", "primitives.parquet", "shapes.parquet", "decoder.pt", "primitives.png"):
        assert _digest(out / name) == _digest(again / name), name
    assert _digest(beside(out, "metrics.json")) == _digest(beside(again, "metrics.json"))

    seg = tmp_path / "seg"
    t = train_category(base, SEG, "mug", out, seg, kp)
    for key in ("test_accuracy", "centre_error_m", "missing_share", "correspondence"):
        assert key in t
    assert 0.0 <= t["test_accuracy"] <= 1.0
    assert read_json(beside(seg, "metrics.json"))["n_test"] == 2
    assert (seg / "model.pt").is_file() and (beside(seg, "curves") / "train" / "loss.tsv").is_file()
    assert not (seg / "dvclive" / "plots").exists()  # the curves moved beside the folder (SIDECARS)
    seg2 = tmp_path / "seg2"
    train_category(base, SEG, "mug", out, seg2, kp)
    assert _digest(seg / "model.pt") == _digest(seg2 / "model.pt")
    assert _digest(beside(seg, "metrics.json")) == _digest(beside(seg2, "metrics.json"))


def test_no_training_shapes_is_one_line_error(dataset, tmp_path):
    table, meshes, kp, _ = dataset
    with pytest.raises(FuncGraspError, match="bottle"):
        fit_category(BaseConfig(threads=1), FIT, "bottle", table, lambda row: meshes[row["mesh_path"]], tmp_path / "x", kp)
    assert not (tmp_path / "x").exists()


def test_all_diverged_is_one_line_error_and_no_output(dataset, tmp_path):
    from dataclasses import replace

    table, meshes, kp, _ = dataset
    with pytest.raises(FuncGraspError, match="skipped or diverged"):
        fit_category(BaseConfig(threads=1), replace(FIT, max_error=1e-6), "mug", table,
                     lambda row: meshes[row["mesh_path"]], tmp_path / "y", kp)
    assert not (tmp_path / "y").exists()


def test_stage_errors_name_the_file_or_key(tmp_path):
    with pytest.raises(FuncGraspError, match="objects.parquet"):
        run_fit_primitives(BaseConfig(threads=1), FIT, "mug", tmp_path / "objects.parquet", tmp_path / "out")
    with pytest.raises(ConfigError, match="category"):
        run_fit_primitives(BaseConfig(threads=1), FIT, "teapot", tmp_path / "objects.parquet", tmp_path / "out")
    with pytest.raises(ConfigError, match="fit_primitives.n_sphere"):
        from_dict(FitPrimitivesConfig, {"n_sphere": 3}, "fit_primitives")
    with pytest.raises(ConfigError, match="train_segmentation.k"):
        from_dict(TrainSegmentationConfig, {"k": 5000}, "train_segmentation")
