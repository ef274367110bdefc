"""Procedural mugs, bowls, bottles: watertight volumes, real sizes, handles, cavities, variety."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from fgcore.dataset import procedural
from fgcore.errors import FuncGraspError

REQUIRED = {
    "mug": {"handle_top", "handle_outer", "rim_front", "rim_back", "bottom_centre"},
    "bowl": {"rim_front", "rim_back", "bottom_centre"},
    "bottle": {"cap_top", "neck_base", "bottom_centre", "body_side"},
}


def _hits(mesh: trimesh.Trimesh, origin, direction) -> int:
    loc, _, _ = mesh.ray.intersects_location(np.array([origin], float), np.array([direction], float))
    return len(loc)


@pytest.mark.parametrize("category", ["mug", "bowl", "bottle"])
def test_watertight_volume_canonical(generated, category):
    for g in generated[category]:
        m = g.mesh
        assert m.is_watertight and m.is_winding_consistent and m.is_volume
        assert m.volume > 0
        assert np.allclose(m.bounds.sum(axis=0), 0.0, atol=1e-8)  # bbox centre at the origin
        assert 1000 < len(m.faces) < 10000  # modest face counts


def test_sizes_in_real_ranges(generated):
    for g in generated["mug"]:
        assert 0.08 - 1e-3 <= g.mesh.extents[2] <= 0.13 + 1e-6
        assert 0.06 <= g.mesh.extents[1] <= 0.095  # body diameter (y: no handle)
        assert 2 * g.params["handle_half_height"] < 0.02 and 2 * g.params["handle_half_width"] < 0.02
    for g in generated["bowl"]:
        assert 0.10 - 1e-3 <= max(g.mesh.extents[:2]) <= 0.25 + 1e-3
        assert g.mesh.extents[2] < 0.6 * max(g.mesh.extents[:2])
    for g in generated["bottle"]:
        assert 0.15 - 1e-3 <= g.mesh.extents[2] <= 0.35 + 1e-6
        assert max(g.mesh.extents[:2]) <= 0.08  # the gripper's opening


def test_size_range_argument():
    g = procedural.generate("mug", np.random.default_rng(0), (0.1, 0.1))
    assert g.mesh.extents[2] == pytest.approx(0.1, abs=1e-3)  # rim fillets round to < 1 mm


def test_width_range_sets_the_body_diameter_and_nothing_else():
    """A mug or bottle sampled with a body width range: the body diameter lies in it (a
    bottle's also within 0.45 of its height); every other parameter is the same draw."""
    for i in range(6):
        d, w = procedural.sample_mug_params(np.random.default_rng(i)), (0.045, 0.055)
        n = procedural.sample_mug_params(np.random.default_rng(i), procedural.MUG_HEIGHT, w)
        assert {k for k in d if d[k] != n[k]} <= {"radius", "radius_bottom", "radius_top"}
        assert w[0] <= 2 * n["radius"] <= w[1]
        g = procedural.build_mug(n)
        assert g.mesh.is_watertight and g.mesh.extents[1] <= w[1] * 1.15 + 1e-6  # tapered or bulged bodies
        b = procedural.sample_bottle_params(np.random.default_rng(i), (0.15, 0.35), (0.085, 0.108))
        assert 0.085 - 1e-9 <= 2 * b["radius"] <= min(0.108, max(0.085, 0.45 * b["height"])) + 1e-9
        d = procedural.sample_bottle_params(np.random.default_rng(i), (0.15, 0.35))
        derived = {"radius", "neck_radius", "cap_radius", "shoulder_height", "neck_length"}  # follow the body radius
        assert {k for k in d if d[k] != b[k]} <= derived and d["height"] == b["height"]
    assert procedural.sample_mug_params(np.random.default_rng(0)) == \
        procedural.sample_mug_params(np.random.default_rng(0), procedural.MUG_HEIGHT, procedural.MUG_WIDTH)


def test_every_mug_has_a_handle_with_a_hole(generated):
    for g in generated["mug"]:
        m, kp = g.mesh, g.keypoints
        hole = kp["handle_hole"]
        assert not m.contains([hole])[0]
        assert _hits(m, hole - [0, 0.2, 0], [0, 1, 0]) == 0  # a through-hole along y
        assert _hits(m, hole, [1, 0, 0]) >= 2  # the handle beyond the hole (+x) ...
        assert _hits(m, hole, [-1, 0, 0]) >= 2  # ... and the body before it
        assert kp["handle_outer"][0] == pytest.approx(m.bounds[1][0], abs=2e-3)  # handle along +x


@pytest.mark.parametrize("category", ["mug", "bowl"])
def test_real_cavity(generated, category):
    for g in generated[category]:
        m, kp = g.mesh, g.keypoints
        assert m.volume < 0.45 * m.convex_hull.volume
        above = kp["cavity_bottom"] + [0, 0, 0.01]
        below = (kp["cavity_bottom"] + kp["bottom_centre"]) / 2
        assert not m.contains([above])[0]
        assert m.contains([below])[0]
        assert _hits(m, above, [0, 0, 1]) == 0  # open at the top


def test_bottles_are_solid_with_a_neck(generated):
    for g in generated["bottle"]:
        m, kp = g.mesh, g.keypoints
        assert m.volume > 0.7 * m.convex_hull.volume
        assert kp["neck_base"][0] < kp["body_side"][0]


@pytest.mark.parametrize("category", ["mug", "bowl", "bottle"])
def test_keypoints_named_and_on_surface(generated, category):
    for g in generated[category]:
        assert REQUIRED[category] <= set(g.keypoints)
        names = [k for k in g.keypoints if k != "handle_hole"]
        pts = np.array([g.keypoints[k] for k in names])
        _, dist, _ = trimesh.proximity.closest_point(g.mesh, pts)
        assert dist.max() < 1.5e-3, dict(zip(names, dist))


def test_variety():
    mugs = [procedural.sample_mug_params(np.random.default_rng(i)) for i in range(40)]
    bowls = [procedural.sample_bowl_params(np.random.default_rng(i)) for i in range(40)]
    bottles = [procedural.sample_bottle_params(np.random.default_rng(i)) for i in range(40)]
    assert {p["body"] for p in mugs} == {"straight", "tapered", "curved"}
    assert {p["handle"] for p in mugs} == {"round", "d_shaped", "squarish"}
    assert {p["style"] for p in bowls} == {"hemispherical", "conical", "flat_bottomed"}
    assert {p["foot"] for p in bowls} == {True, False} and {p["lip"] for p in bowls} == {True, False}
    assert {p["section"] for p in bottles} == {"round", "rounded_square"}
    assert {p["shoulder"] for p in bottles} == {"round", "conical", "s_curve"}
    assert np.ptp([p["wall"] for p in mugs]) > 0.002
    assert np.ptp([p["neck_length"] for p in bottles]) > 0.03


def test_rounded_square_bottle_has_flat_sides():
    rng = np.random.default_rng(0)
    p = procedural.sample_bottle_params(rng)
    p.update(section="rounded_square", square_exponent=4.0)
    m = procedural.build_bottle(p).mesh
    assert m.is_watertight
    z = m.bounds[0][2] + 0.2 * m.extents[2]

    def radius(theta: float) -> float:  # distance from the axis to the surface at height z
        d = np.array([np.cos(theta), np.sin(theta), 0.0])
        loc, _, _ = m.ray.intersects_location([d * 0.2 + [0, 0, z]], [-d])
        return float(np.linalg.norm(loc[:, :2], axis=1).max())

    flat, corner = radius(0.0), radius(np.pi / 4)
    assert flat == pytest.approx(p["radius"], rel=0.02)
    assert corner / flat == pytest.approx(2 ** (0.5 - 1 / 4), rel=0.03)  # superellipse n = 4


def test_deterministic():
    a = procedural.generate("mug", np.random.default_rng(5))
    b = procedural.generate("mug", np.random.default_rng(5))
    assert np.array_equal(a.mesh.vertices, b.mesh.vertices) and np.array_equal(a.mesh.faces, b.mesh.faces)


def test_unknown_category():
    with pytest.raises(FuncGraspError, match="category"):
        procedural.generate("chair", np.random.default_rng(0))


def _descriptors(mesh: trimesh.Trimesh) -> dict[str, float]:
    """Scale and shape descriptors of a canonical mesh (handle along +x for mugs)."""
    e = mesh.extents
    return {"height": e[2], "width": e[1], "protrusion": e[0] - e[1], "aspect": e[2] / e[1],
            "hull_ratio": mesh.volume / mesh.convex_hull.volume}


@pytest.mark.acronym
def test_real_acronym_objects_inside_procedural_envelope(acronym_dir):
    """The real ShapeNetSem objects of the shared sample lie inside the generator's range."""
    from fgcore.dataset import loaders
    from fgcore.dataset.canonical import canonicalize, detect_handle_axis

    envelope: dict[str, list] = {}
    for src in loaders.iter_acronym(acronym_dir, ["mug", "bowl", "bottle"]):
        front = detect_handle_axis(src.mesh, src.up_axis) if src.category == "mug" else None
        real = _descriptors(canonicalize(src.mesh, src.up_axis, front)[0])
        if src.category not in envelope:
            envelope[src.category] = [_descriptors(procedural.generate(src.category, np.random.default_rng(i)).mesh)
                                      for i in range(30)]
        proc = envelope[src.category]
        for k, v in real.items():
            lo, hi = min(d[k] for d in proc), max(d[k] for d in proc)
            assert lo - 1e-3 <= v <= hi + 1e-3, (src.key, k, v, lo, hi)
