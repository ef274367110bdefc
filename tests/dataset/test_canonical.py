"""Canonicalisation: up/front axes, bbox centring, round trips, handle detection, bad axes."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from fgcore.categories import BUILTIN
from fgcore.dataset.canonical import axis_vector, canonicalize, detect_handle_axis, detect_up_axis, rotation_to_canonical
from fgcore.errors import FuncGraspError
from fgcore.transforms import apply, invert, is_rigid


def _tall_box() -> trimesh.Trimesh:
    """A box 1 x 2 x 3 (x, y, z) away from the origin."""
    m = trimesh.creation.box(extents=(0.01, 0.02, 0.03))
    m.apply_translation((0.1, -0.2, 0.3))
    return m


@pytest.mark.parametrize("up", ["x", "y", "z", "-x", "-y", "-z", "+y"])
def test_up_axis_becomes_z_and_round_trip(up):
    src = _tall_box()
    canon, T = canonicalize(src, up)
    assert is_rigid(T)
    assert np.allclose(canon.vertices, apply(T, src.vertices))  # T maps the source mesh onto it
    assert np.allclose(apply(invert(T), canon.vertices), src.vertices)
    assert np.allclose(canon.bounds.sum(axis=0), 0.0, atol=1e-12)  # bbox centre at the origin
    i = "xyz".index(up.lstrip("+-"))
    assert canon.extents[2] == pytest.approx(src.extents[i])  # the up extent is now the height
    assert np.allclose(T[:3, :3] @ axis_vector(up), [0, 0, 1])


def test_front_axis_becomes_x():
    R = rotation_to_canonical("y", "-z")
    assert np.allclose(R @ [0, 1, 0], [0, 0, 1]) and np.allclose(R @ [0, 0, -1], [1, 0, 0])
    assert np.linalg.det(R) == pytest.approx(1.0)
    assert np.allclose(rotation_to_canonical("z"), np.eye(3))


@pytest.mark.parametrize("bad", ["w", "xy", "", "up"])
def test_unknown_axis_names_it(bad):
    with pytest.raises(FuncGraspError, match="up_axis"):
        canonicalize(_tall_box(), bad)


def test_front_parallel_to_up_is_an_error():
    with pytest.raises(FuncGraspError, match="front_axis"):
        rotation_to_canonical("y", "-y")


@pytest.mark.parametrize("angle,up,expect", [(0, "z", "x"), (90, "z", "y"), (180, "z", "-x"), (270, "z", "-y")])
def test_detect_handle_axis_on_rotated_mug(generated, angle, up, expect):
    mug = generated["mug"][0].mesh.copy()
    mug.apply_transform(trimesh.transformations.rotation_matrix(np.deg2rad(angle), [0, 0, 1]))
    assert detect_handle_axis(mug, up) == expect
    canon, _ = canonicalize(mug, up, detect_handle_axis(mug, up))
    assert np.allclose(canon.extents, generated["mug"][0].mesh.extents, atol=1e-9)


@pytest.mark.parametrize("up,angle", [("y", -90.0), ("-y", 90.0)])
def test_y_up_mug_round_trip(generated, up, angle):
    ref = generated["mug"][1].mesh
    mug = ref.copy()
    mug.apply_transform(trimesh.transformations.rotation_matrix(np.deg2rad(angle), [1, 0, 0]))  # z -> +-y
    assert mug.extents[1] == pytest.approx(ref.extents[2])
    front = detect_handle_axis(mug, up)
    assert front == "x"
    canon, _ = canonicalize(mug, up, front)
    assert np.allclose(canon.vertices, ref.vertices, atol=1e-9)  # back where it started


def test_up_axis_found_from_the_shape():
    """Procedural mugs, bowls and bottles (z up) turned so another axis is up: found again."""
    from fgcore.dataset.procedural import generate

    turns = {"-y": trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]),  # z -> -y
             "x": trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]),  # z -> x
             "-z": trimesh.transformations.rotation_matrix(np.pi, [1, 0, 0])}
    for category in ("mug", "bowl", "bottle"):
        open_top = BUILTIN[category].open_top
        for seed in (0, 1):
            mesh = generate(category, np.random.default_rng(seed)).mesh
            assert detect_up_axis(mesh, open_top) == "z", (category, seed)
            for name, R in turns.items():
                turned = mesh.copy()
                turned.apply_transform(R)
                assert detect_up_axis(turned, open_top) == name, (category, seed, name)


def _nearly_full_mug() -> trimesh.Trimesh:
    """A mug full to 1.2 cm below its rim (z up) with a thin loop handle on -y: rays from the
    handle side travel ~2.5 cm before meeting the body, further than into its shallow top."""
    body = trimesh.creation.cylinder(radius=0.035, height=0.08, sections=64)
    dent = trimesh.creation.cylinder(radius=0.03, height=0.024, sections=64)
    dent.apply_translation((0, 0, 0.04))
    parts = [body.difference(dent)]
    for z in (-0.03, 0.03):  # the loop's two arms and its outer bar
        arm = trimesh.creation.box(extents=(0.006, 0.03, 0.006))
        arm.apply_translation((0, -0.048, z))
        parts.append(arm)
    bar = trimesh.creation.box(extents=(0.006, 0.006, 0.066))
    bar.apply_translation((0, -0.06, 0))
    return trimesh.boolean.union(parts + [bar])


def test_up_axis_of_a_nearly_full_mug_with_a_loop_handle():
    """The cavity rule alone takes the handle side for up here; the flat foot keeps it upright,
    in every turn."""
    from fgcore.dataset.canonical import cavity_depth, flat_base

    mug = _nearly_full_mug()
    assert mug.is_volume
    assert cavity_depth(mug, 1, -1.0) > cavity_depth(mug, 2, 1.0)  # the failure this guards against
    assert flat_base(mug, 2, 1.0) > 0.5 > flat_base(mug, 1, -1.0)  # a foot, against the near-flat facets of a side
    assert detect_up_axis(mug, True) == "z"
    turns = {"-y": trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]),
             "x": trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]),
             "-z": trimesh.transformations.rotation_matrix(np.pi, [1, 0, 0])}
    for name, R in turns.items():
        turned = mug.copy()
        turned.apply_transform(R)
        assert detect_up_axis(turned, True) == name
