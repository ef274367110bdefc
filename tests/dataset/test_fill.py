"""Filled containers (fgcore.dataset.fill) and their place in augment: known volumes, watertight
results, balls inside the footprint, only training objects of open-top categories, determinism."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import trimesh

from fgcore.config import BaseConfig
from fgcore.dataset.config import AugmentConfig, FillConfig
from fgcore.dataset.fill import cavity, fill_cavity, solid_grid
from fgcore.dataset.objects import accepted, read_objects
from fgcore.dataset.pipeline import filled_variant, run_augment
from fgcore.errors import ConfigError

R_OUT, R_IN, H, FLOOR = 0.04, 0.035, 0.10, 0.01


def cup() -> trimesh.Trimesh:
    """An open cylindrical cup: outer radius 4 cm, wall 5 mm, 10 cm tall, floor 1 cm, base at z = 0."""
    outer = trimesh.creation.cylinder(R_OUT, H, sections=64)
    inner = trimesh.creation.cylinder(R_IN, H, sections=64)
    inner.apply_translation([0, 0, FLOOR])
    out = outer.difference(inner, engine="manifold")
    out.apply_translation([0, 0, H / 2])
    return out


def height_at_axis(mesh: trimesh.Trimesh) -> float:
    """z of the first surface a ray from above meets on the axis (m)."""
    loc, _, _ = mesh.ray.intersects_location([[0.0, 0.0, 1.0]], [[0.0, 0.0, -1.0]])
    return float(loc[:, 2].max())


def test_a_cup_filled_halfway_gains_half_its_cavity():
    m = cup()
    f = fill_cavity(m, 0.5, resolution=96)
    assert f.is_watertight and f.is_winding_consistent
    cavity_volume = np.pi * R_IN ** 2 * (H - FLOOR)
    assert f.volume - m.volume == pytest.approx(0.5 * cavity_volume, rel=0.08)
    assert height_at_axis(f) == pytest.approx(FLOOR + 0.5 * (H - FLOOR), abs=0.003)
    assert np.allclose(f.bounds, m.bounds, atol=0.002)  # the outside is where it was
    assert height_at_axis(m) == pytest.approx(FLOOR, abs=1e-6)


def test_the_cavity_is_what_the_wall_encloses():
    solid, origin, pitch = solid_grid(cup(), 64)
    cav = cavity(solid)
    assert not (cav & solid).any()
    k_mid = int((H / 2 - origin[2]) / pitch)
    ij = np.argwhere(cav[:, :, k_mid]) + 0.5
    r = np.hypot(origin[0] + pitch * ij[:, 0], origin[1] + pitch * ij[:, 1])
    assert r.max() < R_IN + pitch and len(ij) * pitch ** 2 == pytest.approx(np.pi * R_IN ** 2, rel=0.1)


def test_a_solid_has_no_cavity():
    assert fill_cavity(trimesh.creation.cylinder(0.03, 0.08), 0.5, resolution=48) is None


def test_a_heap_stays_inside_the_footprint_and_is_seeded():
    m = cup()
    radii = np.array([0.02, 0.05])  # the second is wider than the cup: cut to fit
    a = fill_cavity(m, 0.6, radii, np.random.default_rng(3), resolution=96)
    b = fill_cavity(m, 0.6, radii, np.random.default_rng(3), resolution=96)
    flat = fill_cavity(m, 0.6, resolution=96)
    assert a.is_watertight and np.array_equal(a.vertices, b.vertices)
    assert a.volume > flat.volume
    assert np.allclose(a.bounds[:, :2], m.bounds[:, :2], atol=0.002)  # no ball through the wall
    with pytest.raises(ValueError, match="rng"):
        fill_cavity(m, 0.6, radii)
    with pytest.raises(ValueError, match="level"):
        fill_cavity(m, 0.0)


def test_filled_variant_draws_once_and_recentres():
    m = cup()
    m.apply_translation(-(m.bounds[0] + m.bounds[1]) / 2)
    cfg = AugmentConfig(fill=FillConfig(share=0.0))
    same, name, shift = filled_variant(m, "orig", cfg, np.random.default_rng(0))
    assert same is m and name == "orig" and not shift.any()
    cfg = AugmentConfig(fill=FillConfig(share=1.0, heap_share=1.0, heap_balls=(2, 2)), remesh_resolution=64)
    f, name, shift = filled_variant(m, "taper0.8", cfg, np.random.default_rng(0))
    assert name.startswith("taper0.8_fill") and name.endswith("_heap2")
    assert np.allclose(f.bounds[0] + f.bounds[1], 0.0, atol=1e-9)
    assert abs(shift[0]) < 0.002 and abs(shift[1]) < 0.002


def test_bad_fill_params_are_config_errors():
    for bad in [dict(share=1.5), dict(level=(0.9, 0.3)), dict(heap_balls=(0, 2)), dict(heap_radius=(0.1, 0.8))]:
        with pytest.raises(ConfigError):
            FillConfig(**bad).validate()


def test_augment_fills_only_training_containers(tmp_path):
    cfg = AugmentConfig(n_base={"mug": 2, "bowl": 2, "bottle": 2}, test_fraction=0.5, augment=False,
                        fill=FillConfig(share=1.0, heap_share=0.0), remesh_resolution=64, contact_sheet_columns=2)
    run_augment(BaseConfig(), cfg, tmp_path / "augment")
    rows = accepted(read_objects(tmp_path / "augment" / "objects.parquet"))
    filled = {r["object_id"] for r in rows if "_fill" in r["augmentation"]}
    for r in rows:
        should = r["split"] == "train" and r["category"] in ("mug", "bowl")
        assert (r["object_id"] in filled) == should, r["object_id"]
        assert r["watertight"]
    empty = dataclasses.replace(cfg, fill=FillConfig(share=0.0))
    run_augment(BaseConfig(), empty, tmp_path / "empty")
    other = {r["object_id"]: r for r in accepted(read_objects(tmp_path / "empty" / "objects.parquet"))}
    for r in rows:
        if r["object_id"] not in filled:
            assert other[r["object_id"]]["volume"] == r["volume"]  # the others are untouched
