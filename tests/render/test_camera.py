"""Table-top camera and object pose sampling."""

from __future__ import annotations

import numpy as np
import trimesh

from fgcore.render import camera
from fgcore.render.config import RenderConfig
from fgcore.render.raycast import ObjectRaycaster
from fgcore.render.render import render_object_views
from fgcore.transforms import apply, invert, is_rigid


def test_object_pose_upright_on_table():
    cfg = RenderConfig()
    mesh = trimesh.creation.cylinder(radius=0.04, height=0.12)
    rng = np.random.default_rng(0)
    for _ in range(20):
        T = camera.sample_object_pose(mesh.bounds, cfg, rng)
        assert is_rigid(T)
        np.testing.assert_allclose(T[:3, 2], [0, 0, 1], atol=1e-12)  # z stays up: a yaw only
        world = apply(T, mesh.vertices)
        assert abs(world[:, 2].min()) < 1e-12  # lowest point on the table
        assert np.abs(T[:2, 3]).max() <= cfg.object_offset


def test_camera_pose_ranges_and_look_at():
    cfg = RenderConfig()
    rng = np.random.default_rng(1)
    target = np.array([0.0, 0.0, 0.06])
    got = 0
    for _ in range(200):
        T = camera.sample_camera_pose(target, cfg, rng)
        if T is None:
            continue
        got += 1
        assert is_rigid(T)
        eye = T[:3, 3]
        assert cfg.height_range[0] <= eye[2] <= cfg.height_range[1]
        d = np.linalg.norm(eye - target)
        assert cfg.distance_range[0] - 0.05 <= d <= cfg.distance_range[1] + 0.05
        p = apply(invert(T), target[None])[0]  # target in the camera: in front, near the axis
        assert p[2] > 0 and np.hypot(p[0], p[1]) / p[2] < 0.1
    assert got > 150


def test_intrinsics_in_range():
    cfg = RenderConfig()
    K = camera.sample_intrinsics(cfg, np.random.default_rng(2))
    assert cfg.fx_range[0] <= K[0, 0] <= cfg.fx_range[1] and K[0, 0] == K[1, 1]
    assert abs(K[0, 2] - 319.5) <= cfg.principal_jitter and abs(K[1, 2] - 239.5) <= cfg.principal_jitter


def test_views_whole_object_and_seeded():
    cfg = RenderConfig(width=160, height=120, fx_range=(125.0, 127.5), min_mask_pixels=30, principal_jitter=1.0)
    mesh = trimesh.creation.box((0.06, 0.08, 0.1))
    a = render_object_views(mesh, 3, cfg, np.random.default_rng(5), object_id="box", category="mug", split="train")
    b = render_object_views(mesh, 3, cfg, np.random.default_rng(5), object_id="box", category="mug", split="train")
    for va, vb in zip(a, b):
        assert np.array_equal(va.depth, vb.depth) and np.array_equal(va.T_world_cam, vb.T_world_cam)
        m = va.mask
        assert m.sum() >= 30 and not (m[:4].any() or m[-4:].any() or m[:, :4].any() or m[:, -4:].any())
        assert va.view_id.startswith("box/") and va.category == "mug"
    assert len({v.T_world_cam.tobytes() for v in a}) == 3
    assert ObjectRaycaster(mesh).bounds.shape == (2, 3)
