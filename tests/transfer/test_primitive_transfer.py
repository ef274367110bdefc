"""Primitive-based grasp transfer on cylinders of known size."""

from __future__ import annotations

import numpy as np
import trimesh

from fgcore import gripper
from fgcore.transfer.primitive_transfer import nearest_primitive, select_per_primitive, transfer_grasps
from fgcore.nsgf.surface import closest_fn


def side_grasps(radius, n=16, z=0.0):
    """Horizontal grasps across a z-axis cylinder of ``radius``: contacts on opposite sides."""
    ang = np.linspace(0, np.pi, n, endpoint=False)
    b = np.stack([np.cos(ang), np.sin(ang), np.zeros(n)], axis=1)
    left = -radius * b + [0, 0, z]
    approach = np.stack([-np.sin(ang), np.cos(ang), np.zeros(n)], axis=1)
    w = np.full(n, 2 * radius)
    return gripper.grasp_pose(left, approach, b, w), w


def ring_centres(radius, k=8, z=0.0):
    ang = np.linspace(0, 2 * np.pi, k, endpoint=False)
    return np.stack([radius * np.cos(ang), radius * np.sin(ang), np.full(k, z)], axis=1)


def test_identity_transfer_keeps_grasps():
    cyl = trimesh.creation.cylinder(radius=0.03, height=0.1, sections=128)
    T, w = side_grasps(0.03)
    centres = ring_centres(0.03)
    res = transfer_grasps(T, w, centres, centres, closest_fn(cyl))
    assert len(res.T) == len(T)
    np.testing.assert_allclose(res.width, w, atol=5e-4)
    assert gripper.grasp_distance(res.T, T[res.source_index]).max() < 2e-3


def test_transfer_to_thinner_shifted_cylinder():
    tgt = trimesh.creation.cylinder(radius=0.02, height=0.1, sections=128)
    tgt.apply_translation([0.0, 0.0, 0.01])
    T, w = side_grasps(0.03, z=0.0)
    res = transfer_grasps(T, w, ring_centres(0.03, z=0.0), ring_centres(0.02, z=0.01), closest_fn(tgt))
    assert len(res.T) == len(T)
    c = gripper.contacts(res.T, res.width)
    r = np.linalg.norm(c[..., :2], axis=-1)
    np.testing.assert_allclose(r, 0.02, atol=1e-3)  # both fingers on the target surface
    np.testing.assert_allclose(c[..., 2], 0.01, atol=1e-3)  # moved up with the primitives
    np.testing.assert_allclose(res.width, 0.04, atol=1e-3)


def test_missing_primitive_and_off_surface_are_dropped():
    cyl = trimesh.creation.cylinder(radius=0.03, height=0.1, sections=64)
    T, w = side_grasps(0.03, n=4)
    centres = ring_centres(0.03)
    res = transfer_grasps(T, w, centres, np.full_like(centres, np.nan), closest_fn(cyl))
    assert len(res.T) == 0 and res.dropped["missing_primitive"] == 4
    far = centres + [0.2, 0, 0]
    res = transfer_grasps(T, w, centres, far, closest_fn(cyl))
    assert len(res.T) == 0 and res.dropped["off_surface"] == 4


def test_select_per_primitive_caps_and_is_seeded():
    rng = np.random.default_rng(0)
    centres = np.array([[0, 0, 0], [1, 0, 0], [np.nan] * 3])
    pts = np.concatenate([rng.normal(0, 0.01, (20, 3)), rng.normal(0, 0.01, (3, 3)) + [1, 0, 0]])
    assert (nearest_primitive(pts, centres) == np.r_[np.zeros(20), np.ones(3)]).all()
    a = select_per_primitive(pts, centres, 5, np.random.default_rng(1))
    b = select_per_primitive(pts, centres, 5, np.random.default_rng(1))
    assert (a == b).all() and len(a) == 8 and (a >= 20).sum() == 3


def test_choose_targets_spreads_over_objects():
    import pyarrow as pa

    from fgcore.transfer.run import choose_targets

    rows = [{"view_id": f"o{i // 2}/{i % 2}", "object_id": f"o{i // 2}", "status": "ok"} for i in range(20)]
    picked = choose_targets(pa.Table.from_pylist(rows), 4)
    assert [r["object_id"] for r in picked] == ["o0", "o3", "o6", "o9"]
    assert all(r["view_id"].endswith("/0") for r in picked)
    assert len(choose_targets(pa.Table.from_pylist(rows), 0)) == 10


def test_width_from_the_exit_ray_follows_a_thicker_target():
    from fgcore.nsgf.surface import exit_fn

    tgt = trimesh.creation.cylinder(radius=0.03, height=0.1, sections=128)
    T, w = side_grasps(0.02)
    centres = ring_centres(0.02)
    res = transfer_grasps(T, w, centres, ring_centres(0.03), closest_fn(tgt), exit_fn=exit_fn(tgt))
    assert len(res.T) == len(T)
    np.testing.assert_allclose(res.width, 0.06, atol=1e-3)  # the full diameter of the target
    c = gripper.contacts(res.T, res.width)
    np.testing.assert_allclose(np.linalg.norm(c[..., :2], axis=-1), 0.03, atol=1e-3)


def test_a_grasp_around_a_hollow_tube_stays_around_it():
    """Both contacts on the outside of a thin-walled tube (a mug's body): the moved width is the
    target's outer diameter at the exit nearest the moved right contact, not the 4 mm wall the
    ray from the left contact leaves first (that turned grasps around a body into wall pinches)."""
    from fgcore.nsgf.surface import exit_fn

    def tube(r):
        return trimesh.creation.annulus(r_min=r - 0.004, r_max=r, height=0.1, sections=128)

    T, w = side_grasps(0.03)
    tgt = tube(0.025)
    res = transfer_grasps(T, w, ring_centres(0.03), ring_centres(0.025), closest_fn(tgt), exit_fn=exit_fn(tgt))
    assert len(res.T) == len(T)
    np.testing.assert_allclose(res.width, 0.05, atol=1e-3)
    c = gripper.contacts(res.T, res.width)
    np.testing.assert_allclose(np.linalg.norm(c[..., :2], axis=-1), 0.025, atol=1e-3)  # both on the outer face
    # a pinch of the same wall stays a pinch: its right contact is on the inner face
    left = np.array([[-0.03, 0.0, 0.0]])
    Tp = gripper.grasp_pose(left, np.array([[0.0, 0.0, -1.0]]), np.array([[1.0, 0.0, 0.0]]), np.array([0.004]))
    pinch = transfer_grasps(Tp, np.array([0.004]), ring_centres(0.03), ring_centres(0.025), closest_fn(tgt), exit_fn=exit_fn(tgt))
    np.testing.assert_allclose(pinch.width, 0.004, atol=5e-4)
