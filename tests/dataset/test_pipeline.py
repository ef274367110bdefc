"""The augment stage end to end: files, counts, split rule, determinism, real sources, bad input."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fgcore.config import BaseConfig, load_stage
from fgcore.dataset.config import AugmentConfig
from fgcore.dataset.objects import accepted, extents, keypoints, load_mesh, read_objects
from fgcore.dataset.pipeline import procedural_shapes, run_augment
from fgcore.errors import ConfigError, FuncGraspError

from .test_loaders import make_shapenet

ROOT = Path(__file__).resolve().parents[2]
SMALL = AugmentConfig(n_base={"mug": 2, "bowl": 2, "bottle": 2}, test_fraction=0.5, contact_sheet_columns=2)


def _digest(folder: Path) -> dict[str, str]:
    return {p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("aug") / "augment"
    metrics = run_augment(BaseConfig(), SMALL, out)
    return out, metrics, _digest(out)


def test_outputs_and_counts(small_run):
    out, metrics, _ = small_run
    assert (out / "contact_sheet.png").stat().st_size > 10_000
    saved = json.loads((out / "metrics.json").read_text())
    assert saved["objects"] == metrics["objects"] and saved["per_category"]["mug"]["test"] == 9
    table = read_objects(out / "objects.parquet")
    assert table.num_rows == 2 * 9 + 2 * 9 + 2 * 5 == metrics["objects"]
    assert metrics["per_category"]["mug"]["objects"] == 18 and metrics["per_category"]["bottle"]["objects"] == 10
    assert len(list((out / "meshes").glob("*.ply"))) == table.num_rows
    rows = table.to_pylist()
    assert {r["augmentation"] for r in rows if r["category"] == "bottle"} == {
        "orig", "stretch0.7", "stretch0.8", "stretch1.2", "stretch1.4"}
    for r in rows[:: 7]:
        m = load_mesh(r)
        assert m.is_watertight and np.allclose(m.extents, r["extents"], atol=1e-6)
        assert abs(m.volume - r["volume"]) < 1e-9 and r["watertight"]
        assert r["mesh_path"] == (out / "meshes" / f"{r['object_id']}.ply").as_posix()


def test_split_by_base_shape(small_run):
    rows = read_objects(small_run[0] / "objects.parquet").to_pylist()
    by_base: dict[str, set] = {}
    for r in rows:
        by_base.setdefault(r["base_shape"], set()).add(r["split"])
    assert all(len(s) == 1 for s in by_base.values())  # no sibling of a test shape in train
    for c in ("mug", "bowl", "bottle"):
        assert {next(iter(by_base[b])) for b in by_base if b.startswith(c)} == {"train", "test"}


def test_keypoints_follow_augmentation(small_run):
    table = read_objects(small_run[0] / "objects.parquet")
    rows = {r["object_id"]: r for r in table.to_pylist()}
    orig, tall = rows["mug_000_orig"], rows["mug_000_stretch1.4"]
    k0, k1 = keypoints(orig), keypoints(tall)
    assert set(k0) == set(k1) >= {"handle_top", "rim_front", "bottom_centre"}
    h0 = k0["rim_front"][2] - k0["bottom_centre"][2]
    assert k1["rim_front"][2] - k1["bottom_centre"][2] == pytest.approx(1.4 * h0, rel=1e-4)
    assert tall["extents"][2] == pytest.approx(1.4 * orig["extents"][2], rel=1e-5)
    assert extents(table).shape == (table.num_rows, 3)


def test_byte_identical_rerun(small_run):
    out, _, first = small_run
    run_augment(BaseConfig(), SMALL, out)  # same params, same folder
    assert _digest(out) == first


def test_other_seed_differs(small_run, tmp_path):
    out = tmp_path / "augment"
    run_augment(BaseConfig(seed=1), SMALL, out)
    a = read_objects(out / "objects.parquet").column("volume").to_pylist()
    b = read_objects(small_run[0] / "objects.parquet").column("volume").to_pylist()
    assert a != b


@pytest.mark.acronym
def test_acronym_source(acronym_dir, tmp_path):
    cfg = AugmentConfig(source="acronym", root=str(acronym_dir), test_fraction=0.5)
    m = run_augment(BaseConfig(), cfg, tmp_path / "augment")
    table = read_objects(tmp_path / "augment" / "objects.parquet")
    assert m["objects"] == 2 * 9 + 9 + 5 and m["rejected"] == 0
    orig = [r for r in accepted(table) if r["augmentation"] == "orig"]
    ext = {r["base_shape"]: r["extents"] for r in orig}
    assert np.allclose(ext["bottle_acronym_3108a736282eec1bc58e834f0b160845"], [0.052, 0.052, 0.191], atol=1.5e-3)
    assert np.allclose(ext["mug_acronym_10f6e09036350e92b3f21f1137c3c347"], [0.101, 0.076, 0.101], atol=1.5e-3)
    assert {r["source"] for r in orig} == {"acronym"} and all(r["keypoints_json"] == "{}" for r in orig)


def test_shapenet_source_scaled_to_real_size(tmp_path, generated):
    root = make_shapenet(tmp_path / "sn", generated)
    cfg = AugmentConfig(source="shapenet", root=str(root), augment=False, test_fraction=0.5)
    m = run_augment(BaseConfig(categories=("bottle",)), cfg, tmp_path / "augment")
    rows = read_objects(tmp_path / "augment" / "objects.parquet").to_pylist()
    assert m["objects"] == 2 and [r["split"] for r in rows].count("test") == 1
    for r in rows:
        assert 0.15 <= r["extents"][2] <= 0.35 and r["source"] == "shapenet"


def test_mixed_source_takes_real_share_of_n_base_and_splits_each_source(tmp_path, generated):
    """procedural+shapenet: round(real_share * n_base) real shapes and the rest generated, the
    procedural ones exactly those of a procedural run with that n_base, test_fraction of each."""
    root = make_shapenet(tmp_path / "sn", generated)
    base = BaseConfig(categories=("bottle",))
    cfg = AugmentConfig(source="procedural+shapenet", root=str(root), real_share=0.5, n_base={"bottle": 4},
                        augment=False, test_fraction=0.5)
    m = run_augment(base, cfg, tmp_path / "mixed")
    rows = read_objects(tmp_path / "mixed" / "objects.parquet").to_pylist()
    assert m["objects"] == 4 and sorted(r["source"] for r in rows) == ["procedural"] * 2 + ["shapenet"] * 2
    for source in ("procedural", "shapenet"):
        assert sorted(r["split"] for r in rows if r["source"] == source) == ["test", "train"]
    alone = AugmentConfig(n_base={"bottle": 2}, augment=False, test_fraction=0.5)
    run_augment(base, alone, tmp_path / "proc")
    proc = {r["object_id"]: r for r in read_objects(tmp_path / "proc" / "objects.parquet").to_pylist()}
    for r in rows:
        if r["source"] == "procedural":
            assert r["extents"] == proc[r["object_id"]]["extents"]
            assert (tmp_path / r["mesh_path"]).read_bytes() == (tmp_path / proc[r["object_id"]]["mesh_path"]).read_bytes()


def test_rejected_mesh_recorded_and_stage_goes_on(tmp_path, generated):
    root = make_shapenet(tmp_path / "sn", generated)
    d = root / "02876657" / "model2" / "models"
    d.mkdir(parents=True)
    (d / "model_normalized.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 3 4\n")  # open
    cfg = AugmentConfig(source="shapenet", root=str(root), augment=False, remesh_resolution=0)
    m = run_augment(BaseConfig(categories=("bottle",)), cfg, tmp_path / "augment")
    assert m["rejected"] == 1 and m["rejections"] == {"not_watertight": 1} and m["objects"] == 2
    rows = read_objects(tmp_path / "augment" / "objects.parquet").to_pylist()
    bad = [r for r in rows if r["rejection_reason"]]
    assert len(bad) == 1 and bad[0]["mesh_path"] is None and bad[0]["split"] is None
    with pytest.raises(FuncGraspError, match="rejected"):
        load_mesh(bad[0])


def test_bad_file_stops_with_no_partial_output(tmp_path, generated):
    root = make_shapenet(tmp_path / "sn", generated)
    (root / "02876657" / "model1" / "models" / "model_normalized.obj").write_text("garbage\n")
    out = tmp_path / "augment"
    cfg = AugmentConfig(source="shapenet", root=str(root))
    with pytest.raises(FuncGraspError, match="model1/models/model_normalized.obj"):
        run_augment(BaseConfig(categories=("bottle",)), cfg, out)
    assert not out.exists() and list(tmp_path.glob(".augment*")) == []


@pytest.mark.parametrize(
    "section,match",
    [("augment: {n_bse: 3}", r"augment.n_bse: unknown key"),
     ("augment: {source: lidar}", r"augment.source: must be one of"),
     ("augment: {source: acronym}", r"augment.root"),
     ("augment: {source: procedural+shapenet, root: x, real_share: 1.0}", r"augment.real_share: must be in \(0, 1\)"),
     ("augment: {test_fraction: 1.5}", r"augment.test_fraction"),
     ("augment: {n_base: {mug: 0}}", r"augment.n_base.mug"),
     ("augment: {fill: {share: 2}}", r"augment.fill.share: must be in \[0, 1\]"),
     ("augment: {fill: {level: [0.9, 0.2]}}", r"augment.fill.level"),
     ("categories: {bowl: {size: [0.3, 0.1]}}", r"categories.bowl.size: must be \[min, max\]"),
     ("categories: {bowl: {up_axis: w}}", r"categories.bowl.up_axis: must be one of"),
     ("categories: {mug: {width: [0.09, 0.05]}}", r"categories.mug.width: must be \[\] or \[min, max\]"),
     ("categories: {mug: {width: [0.05]}}", r"categories.mug.width: must be \[\] or \[min, max\]"),
     ("categories: {Bowl: {}}", r"categories: category names must be lower-case identifiers"),
     ("base: {categories: [cup]}", r"base.categories: unknown category 'cup'")],
)
def test_bad_params(tmp_path, section, match):
    p = tmp_path / "params.yaml"
    p.write_text("base: {seed: 0}\n" + section + "\n")
    with pytest.raises(ConfigError, match=match):
        load_stage(p, "augment", AugmentConfig)


def test_a_width_for_a_generator_without_one_is_an_error(tmp_path):
    p = tmp_path / "params.yaml"
    p.write_text("base: {seed: 0, categories: [bowl]}\ncategories: {bowl: {width: [0.1, 0.2]}}\naugment: {}\n")
    base, cfg = load_stage(p, "augment", AugmentConfig)
    with pytest.raises(ConfigError, match=r"^categories.bowl.width: the bowl generator takes no body width"):
        next(procedural_shapes(base, cfg, ("bowl",)))


def test_cli_bad_input_exit_code(tmp_path):
    p = tmp_path / "params.yaml"
    p.write_text(f"base: {{seed: 0}}\naugment: {{source: acronym, root: {tmp_path / 'nope'}}}\n")
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    res = subprocess.run([sys.executable, "-m", "fgcore.cli", "augment", "--params", str(p), "--out", str(out)],
                         capture_output=True, text=True, cwd=ROOT, env=env, timeout=120)
    assert res.returncode == 2
    err = [line for line in res.stderr.splitlines() if line.startswith("error:")]
    assert len(err) == 1 and "nope/grasps" in err[0]
    assert not out.exists()


def test_stage_main_writes_the_folder(tmp_path):
    from stages.augment import main

    p = tmp_path / "params.yaml"
    p.write_text("base: {seed: 3, categories: [bowl]}\naugment: {n_base: {bowl: 2}, augment: false}\n")
    main(params=str(p), out=str(tmp_path / "augment"))
    rows = read_objects(tmp_path / "augment" / "objects.parquet").to_pylist()
    assert [r["object_id"] for r in rows] == ["bowl_000_orig", "bowl_001_orig"]
    assert sorted(r["split"] for r in rows) == ["test", "train"]


def test_a_dataset_without_usable_meshes_is_an_error(tmp_path):
    """Missing or self-linking model files leave a category empty: a one-line error, no folder."""
    root = tmp_path / "ShapeNetCore.v2"
    models = root / "03797390" / "m0" / "models"
    models.mkdir(parents=True)
    (models / "model_normalized.obj").symlink_to(models / "model_normalized.obj")  # a self-link
    (root / "03797390" / "m1").mkdir()  # no model file at all
    cfg = AugmentConfig(source="shapenet", root=str(root), n_base={"mug": 2})
    with pytest.raises(FuncGraspError, match=r"augment: no usable mug mesh from source shapenet .*none found"):
        run_augment(BaseConfig(categories=("mug",)), cfg, tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_sheet_captions_of_real_meshes_are_cut():
    from fgcore.dataset.sheet import short_caption

    assert short_caption("mug_000") == "mug_000" and short_caption("mug_000 variants") == "mug_000 variants"
    cut = short_caption("bottle_shapenet_1071fa4cddb2da2fc8724d5673a063a6")
    assert len(cut) == 20 and cut.startswith("bottle_shapenet_107") and cut.endswith("\u2026")
