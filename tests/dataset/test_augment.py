"""Taper/stretch augmentation: identity, known scalings, keypoints follow, split by base shape."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from fgcore.dataset import augment as aug


def _cylinder() -> trimesh.Trimesh:
    return trimesh.creation.cylinder(radius=0.03, height=0.1, sections=32)


def test_identity(generated):
    g = generated["mug"][0]
    m, kp = aug.augment(g.mesh, 1.0, 1.0, g.keypoints)
    assert np.allclose(m.vertices, g.mesh.vertices, atol=1e-12)
    for k in g.keypoints:
        assert np.allclose(kp[k], g.keypoints[k], atol=1e-12)


@pytest.mark.parametrize("stretch", [0.7, 0.8, 1.2, 1.4])
def test_stretch_scales_height(generated, stretch):
    g = generated["bottle"][0]
    m, _ = aug.augment(g.mesh, 1.0, stretch)
    assert m.extents[2] == pytest.approx(stretch * g.mesh.extents[2], rel=1e-9)
    assert np.allclose(m.extents[:2], g.mesh.extents[:2])
    assert m.volume == pytest.approx(stretch * g.mesh.volume, rel=1e-6)
    assert m.is_watertight and np.allclose(m.bounds.sum(axis=0), 0, atol=1e-12)


@pytest.mark.parametrize("taper", [0.7, 0.8, 1.2, 1.4])
def test_taper_linear_in_height(taper):
    c = _cylinder()
    m, _ = aug.augment(c, taper, 1.0)
    z = m.vertices[:, 2]
    r = np.linalg.norm(m.vertices[:, :2], axis=1)
    assert r[z > z.max() - 1e-9].max() == pytest.approx(0.03 * taper)  # top scaled by taper
    assert r[z < z.min() + 1e-9].max() == pytest.approx(0.03)  # bottom unchanged
    assert m.extents[2] == pytest.approx(0.1)
    mid = aug.taper_stretch_points(np.array([[0.03, 0.0, 0.0]]), taper, 1.0, (-0.05, 0.05))
    assert mid[0, 0] == pytest.approx(0.03 * (1 + taper) / 2)  # linear: halfway at mid height


def test_keypoints_follow_vertices(generated):
    g = generated["mug"][2]
    i = 17
    kps = {"v": g.mesh.vertices[i], **g.keypoints}
    for taper, stretch in aug.MUG_BOWL_VARIANTS:
        m, kp = aug.augment(g.mesh, taper, stretch, kps)
        assert np.allclose(kp["v"], m.vertices[i], atol=1e-12)
        assert m.is_watertight and m.volume > 0
        assert not m.contains([kp["handle_hole"]])[0]


def test_variants_and_names():
    assert len(aug.variants("taper_stretch")) == 8
    assert len(aug.variants("stretch")) == 4 and all(t == 1.0 for t, _ in aug.variants("stretch")) and aug.variants("none") == ()
    assert aug.variant_name(1.0, 1.0) == "orig"
    assert aug.variant_name(0.7, 1.0) == "taper0.7" and aug.variant_name(1.0, 1.4) == "stretch1.4"


def test_split_by_base_shape():
    names = [f"mug_{i:03d}" for i in range(10)]
    s = aug.split_base_shapes(names, 0.2, np.random.default_rng(0))
    assert sorted(s) == names and sum(v == "test" for v in s.values()) == 2
    assert s == aug.split_base_shapes(names[::-1], 0.2, np.random.default_rng(0))  # order-free
    assert set(aug.split_base_shapes(names[:2], 0.01, np.random.default_rng(0)).values()) == {"train", "test"}
    assert set(aug.split_base_shapes(names, 0.0, np.random.default_rng(0)).values()) == {"train"}
