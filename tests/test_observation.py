"""User observations: file loading, bad inputs, table-top segmentation on a synthetic frame."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from PIL import Image

from fgcore.errors import FuncGraspError
from fgcore.observation import (
    Intrinsics,
    SegmentConfig,
    back_project,
    check_intrinsics,
    load_depth,
    load_intrinsics,
    load_mask,
    segment_object,
    table_frame,
)
from fgcore.transforms import apply, invert, look_at

INTR = Intrinsics(300.0, 300.0, 160.0, 120.0, 320, 240)


def raycast(meshes, T_world_cam, intr=INTR):
    """Depth (H, W) float32 of meshes (world frame) seen by an OpenCV camera; also the mesh id."""
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    for m in meshes:
        scene.add_triangles(o3d.core.Tensor(m.vertices.astype(np.float32)), o3d.core.Tensor(m.faces.astype(np.uint32)))
    v, u = np.mgrid[0 : intr.height, 0 : intr.width]
    d = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones_like(u, dtype=float)], -1).reshape(-1, 3)
    R, t = T_world_cam[:3, :3], T_world_cam[:3, 3]
    dirs = d @ R.T
    rays = np.concatenate([np.broadcast_to(t, dirs.shape), dirs], 1).astype(np.float32)
    ans = scene.cast_rays(o3d.core.Tensor(rays))
    tt = ans["t_hit"].numpy().reshape(intr.height, intr.width)
    geo = ans["geometry_ids"].numpy().reshape(intr.height, intr.width)
    depth = np.where(np.isfinite(tt), tt, 0).astype(np.float32)  # |d_z| = 1 so t = z
    return depth, geo


@pytest.fixture(scope="module")
def scene():
    table = trimesh.creation.box([1.0, 1.0, 0.02])
    table.apply_translation([0, 0, -0.01])
    obj = trimesh.creation.cylinder(radius=0.035, height=0.12)
    obj.apply_translation([0, 0, 0.06])
    T_world_cam = look_at([0.45, 0.1, 0.45], [0, 0, 0.05])
    depth, geo = raycast([table, obj], T_world_cam)
    return depth, geo == 1, T_world_cam


def test_back_project_hits_the_cylinder(scene):
    depth, true_mask, T_world_cam = scene
    pts, _ = back_project(depth, INTR.K, true_mask)
    world = apply(T_world_cam, pts)
    r = np.linalg.norm(world[:, :2], axis=1)
    on_side = world[:, 2] < 0.118
    np.testing.assert_allclose(r[on_side], 0.035, atol=2e-3)


def test_segmentation_finds_the_object_and_table(scene):
    depth, true_mask, T_world_cam = scene
    mask, n, d = segment_object(depth, INTR.K, SegmentConfig())
    iou = (mask & true_mask).sum() / (mask | true_mask).sum()
    assert iou > 0.85
    up_cam = invert(T_world_cam)[:3, :3] @ [0, 0, 1.0]
    assert n @ up_cam > 0.999
    pts, _ = back_project(depth, INTR.K, mask)
    T = table_frame(n, d, pts)
    world = apply(T, pts)
    assert world[:, 2].min() > 0.0 and world[:, 2].max() == pytest.approx(0.12, abs=0.01)


def test_no_object_on_empty_table():
    table = trimesh.creation.box([1.0, 1.0, 0.02])
    depth, _ = raycast([table], look_at([0.45, 0.1, 0.45], [0, 0, 0.05]))
    with pytest.raises(FuncGraspError, match="no object found"):
        segment_object(depth, INTR.K, SegmentConfig())


def test_file_loaders_and_bad_inputs(tmp_path):
    depth = np.full((240, 320), 0.5, dtype=np.float32)
    np.save(tmp_path / "d.npy", depth)
    Image.fromarray((depth * 1000).astype(np.uint16)).save(tmp_path / "d.png")
    np.testing.assert_allclose(load_depth(tmp_path / "d.png"), load_depth(tmp_path / "d.npy"))
    np.save(tmp_path / "zero.npy", np.zeros((4, 4), np.float32))
    with pytest.raises(FuncGraspError, match="zero.npy: depth has no valid pixel"):
        load_depth(tmp_path / "zero.npy")
    np.save(tmp_path / "nan.npy", np.full((4, 4), np.nan, np.float32))
    with pytest.raises(FuncGraspError, match="no valid pixel"):
        load_depth(tmp_path / "nan.npy")
    Image.fromarray(np.zeros((4, 4), np.uint8)).save(tmp_path / "8bit.png")
    with pytest.raises(FuncGraspError, match="16-bit"):
        load_depth(tmp_path / "8bit.png")
    (tmp_path / "k.json").write_text(json.dumps({"fx": 300, "fy": 300, "cx": 160, "cy": 120, "width": 320}))
    with pytest.raises(FuncGraspError, match="k.json: missing key 'height'"):
        load_intrinsics(tmp_path / "k.json")
    (tmp_path / "k.json").write_text(json.dumps({"fx": -1, "fy": 300, "cx": 160, "cy": 120, "width": 320, "height": 240}))
    with pytest.raises(FuncGraspError, match="'fx' must be a positive number"):
        load_intrinsics(tmp_path / "k.json")
    with pytest.raises(FuncGraspError, match="does not match the depth image"):
        check_intrinsics(np.zeros((100, 100)), INTR)
    Image.fromarray(np.zeros((10, 10), np.uint8)).save(tmp_path / "m.png")
    with pytest.raises(FuncGraspError, match="m.png: mask is 10x10 but depth is 320x240"):
        load_mask(tmp_path / "m.png", (240, 320))
