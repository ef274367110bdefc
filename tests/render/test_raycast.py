"""Ray-cast depth and masks against known geometry."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from fgcore.render.raycast import ObjectRaycaster, Table, project_box, raycast_view, render_depth, table_depth
from fgcore.transforms import apply, invert, look_at, make_transform, rotation_about_z
from fgcore.views import View

W, H = 160, 120
K = np.array([[126.0, 0, 79.5], [0, 126.0, 59.5], [0, 0, 1]])


def _box_distance(p: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Unsigned distance of (N, 3) points to the surface of an origin-centred box."""
    q = np.abs(p) - half
    outside = np.linalg.norm(np.maximum(q, 0), axis=1)
    inside = np.minimum(np.max(q, axis=1), 0)
    return np.abs(outside + inside)


def test_top_down_box_known_depth_and_mask():
    half = np.array([0.03, 0.02, 0.05])
    box = trimesh.creation.box(2 * half)
    T_wo = make_transform(np.eye(3), [0, 0, half[2]])  # standing on the table
    T_wc = look_at([0, 0, 0.8], [0, 0, 0], up=(0, 1, 0))
    depth, mask = render_depth(box, K, W, H, T_wc, T_wo)
    assert depth.dtype == np.float32 and depth.shape == (H, W)
    # object top at z = 0.1: depth 0.7 on the box, 0.8 on the table
    assert np.allclose(depth[mask], 0.7, atol=1e-5)
    assert np.allclose(depth[~mask], 0.8, atol=1e-5)
    # the mask is exactly the pixels whose ray hits the top face |x| < 0.03, |y| < 0.02 at z = 0.7
    u, v = np.meshgrid(np.arange(W), np.arange(H))
    x = (u - K[0, 2]) / K[0, 0] * 0.7
    y = (v - K[1, 2]) / K[1, 1] * 0.7
    # camera x = world x, camera y = -world y for this look-at (up = +y): symmetric anyway
    expect = (np.abs(x) < half[0]) & (np.abs(y) < half[1])
    assert (mask != expect).sum() <= 2 * (W + H) * 0.02  # at most boundary pixels differ
    assert mask.sum() == pytest.approx(expect.sum(), rel=0.05)


def test_back_projection_lies_on_geometry():
    """A tilted camera: object pixels back-project onto the box, the rest onto the table/floor."""
    half = np.array([0.04, 0.03, 0.06])
    box = trimesh.creation.box(2 * half)
    T_wo = make_transform(rotation_about_z(0.4), [0.02, -0.01, half[2]])
    T_wc = look_at([0.5, -0.3, 0.45], [0, 0, 0.05])
    depth, mask = render_depth(box, K, W, H, T_wc, T_wo)
    obj = View("v", depth, K, T_wc, mask, T_wo).partial_cloud("object")
    assert len(obj) == mask.sum() > 200
    assert _box_distance(obj.astype(np.float64), half).max() < 1e-4
    rest = View("v", depth, K, T_wc, ~mask).partial_cloud("world")
    z = rest[:, 2]
    on_table, on_floor = np.abs(z) < 1e-4, np.abs(z + 0.75) < 1e-4
    assert (on_table | on_floor).all()
    assert on_table.sum() > 0.5 * len(z)


def test_finite_table_and_ranges():
    box = trimesh.creation.box((0.05, 0.05, 0.05))
    T_wo = make_transform(np.eye(3), [0, 0, 0.025])
    T_wc = look_at([0.0, 0.0, 0.8], [0, 0, 0], up=(0, 1, 0))
    small = Table(-0.05, 0.05, -0.05, 0.05, floor_z=None)
    depth, mask = render_depth(box, K, W, H, T_wc, T_wo, table=small)
    assert (depth[~mask] == 0).sum() > 0.5 * W * H  # nothing outside the small table
    depth_far, _ = render_depth(box, K, W, H, T_wc, T_wo, max_range=0.76)
    assert (depth_far[mask] > 0).all() and (depth_far[~mask] == 0).all()
    depth_none, mask_none = render_depth(box, K, W, H, T_wc, T_wo, table=None)
    assert np.array_equal(mask_none, mask) and (depth_none[~mask] == 0).all()


def test_table_depth_is_the_scene_without_its_object():
    box = trimesh.creation.box((0.05, 0.05, 0.05))
    T_wo = make_transform(np.eye(3), [0.01, 0, 0.025])
    T_wc = look_at([0.4, -0.3, 0.5], [0, 0, 0])
    depth, mask = render_depth(box, K, W, H, T_wc, T_wo)
    empty = table_depth(K, W, H, T_wc)
    assert empty.dtype == np.float32 and np.array_equal(empty[~mask], depth[~mask])
    assert (empty[mask] > depth[mask]).all()  # behind the box: the table
    small = Table(-0.05, 0.05, -0.05, 0.05, floor_z=None)
    top = table_depth(K, W, H, look_at([0.0, 0.0, 0.8], [0, 0, 0], up=(0, 1, 0)), small, max_range=0.79)
    assert not top.any()  # straight down onto the table at 0.8 m, beyond max_range: no return


def test_roi_cast_equals_full_cast():
    """Casting only the projected box region gives the same image as the full image."""
    mesh = trimesh.creation.cylinder(radius=0.04, height=0.1, sections=32)
    rc = ObjectRaycaster(mesh)
    T_wo = make_transform(rotation_about_z(1.0), [0, 0, 0.05])
    T_wc = look_at([0.4, 0.3, 0.4], [0, 0, 0.05])
    hits = raycast_view(rc, K, W, H, T_wc, T_wo)
    box = project_box(rc.bounds, invert(T_wc) @ T_wo, K, W, H)
    assert box is not None and box[1] - box[0] < W
    # full cast by hand
    u, v = np.meshgrid(np.arange(W), np.arange(H))
    d_cam = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u, float)], -1).reshape(-1, 3)
    T_oc = invert(T_wo) @ T_wc
    t, _ = rc.cast(T_oc[:3, 3].astype(np.float32), (d_cam @ T_oc[:3, :3].T).astype(np.float32))
    assert np.array_equal(np.isfinite(t).reshape(H, W), hits.is_object)
    np.testing.assert_allclose(hits.depth[hits.is_object], t.reshape(H, W)[hits.is_object], rtol=0, atol=0)


def test_bad_mesh():
    from fgcore.errors import FuncGraspError

    with pytest.raises(FuncGraspError, match="render"):
        ObjectRaycaster(trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), int)))
    bad = trimesh.creation.box((0.1, 0.1, 0.1))
    v = bad.vertices.copy()
    v[0, 0] = np.nan
    with pytest.raises(FuncGraspError, match="non-finite"):
        ObjectRaycaster(trimesh.Trimesh(v, bad.faces, process=False))


def test_apply_consistent_with_view_frames():
    half = np.array([0.03, 0.03, 0.03])
    box = trimesh.creation.box(2 * half)
    T_wo = make_transform(rotation_about_z(0.2), [0, 0, 0.03])
    T_wc = look_at([0.3, 0.2, 0.35], [0, 0, 0.03])
    depth, mask = render_depth(box, K, W, H, T_wc, T_wo)
    view = View("v", depth, K, T_wc, mask, T_wo)
    world = view.partial_cloud("world")
    np.testing.assert_allclose(apply(invert(T_wo), world.astype(np.float64)), view.partial_cloud("object"), atol=1e-6)
