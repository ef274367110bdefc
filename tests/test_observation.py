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


# ---- lens distortion (plumb_bob) -----------------------------------------------------------

D_LENS = (-0.28, 0.09, 0.0008, -0.0005, -0.012)  # a typical wide-angle RGB-D lens (k1, k2, p1, p2, k3)


def _plane_depth(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Depth z (m) along normalised rays (x, y, 1) of a tilted plane 0.8 m ahead, with a 6 cm step."""
    n, d = np.array([0.1, -0.25, 1.0]), 0.8
    z = d / (n[0] * x + n[1] * y + n[2])
    return np.where((np.abs(x) < 0.1) & (np.abs(y) < 0.1), z - 0.06, z)


def _undistorted_rays(xd: np.ndarray, yd: np.ndarray, D, iters: int = 30) -> tuple[np.ndarray, np.ndarray]:
    """Invert the distortion (fixed point, as OpenCV's undistortPoints)."""
    from fgcore.observation import distort_points

    x, y = xd.copy(), yd.copy()
    for _ in range(iters):
        xx, yy = distort_points(x, y, D)
        x, y = x + (xd - xx), y + (yd - yy)
    return x, y


def test_undistortion_gives_the_pinhole_cloud():
    """A depth camera with a distorted lens sees a plane with a step; undistorting its image
    gives the ideal pinhole camera's image of the same scene (nearest neighbour: within a pixel)."""
    from fgcore.observation import back_project, distort_points, undistort

    h, w = 240, 320
    K = np.array([[250.0, 0, 160.0], [0, 250.0, 120.0], [0, 0, 1]])
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    xd, yd = (u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1]
    x, y = _undistorted_rays(xd, yd, D_LENS)
    np.testing.assert_allclose(np.stack(distort_points(x, y, D_LENS)), np.stack([xd, yd]), atol=1e-9)  # the inversion is exact
    distorted = _plane_depth(x, y).astype(np.float32)  # what the real (distorted) camera records
    ideal = _plane_depth(xd, yd).astype(np.float32)  # an ideal pinhole camera at the same pixels
    mask = (np.abs(x) < 0.1) & (np.abs(y) < 0.1)
    fixed, fixed_mask = undistort(distorted, K, D_LENS, mask)
    valid = fixed > 0
    assert valid.mean() > 0.9  # the image corners a barrel lens does not see become holes
    step = np.abs(np.diff(ideal, axis=0, prepend=ideal[:1])) + np.abs(np.diff(ideal, axis=1, prepend=ideal[:, :1])) > 0.01
    near_edge = np.zeros_like(step)
    for dv in (-1, 0, 1):
        for du in (-1, 0, 1):
            near_edge |= np.roll(np.roll(step, dv, 0), du, 1)
    err = np.abs(fixed - ideal)[valid & ~near_edge]
    assert np.median(err) < 1e-3 and err.max() < 0.01  # off the step edges: within a pixel of the slope
    # no blending across the step: every undistorted depth is one the camera recorded
    assert np.isin(fixed[valid], distorted).all()
    assert abs(int(fixed_mask.sum()) - int(((np.abs(xd) < 0.1) & (np.abs(yd) < 0.1)).sum())) < 0.05 * fixed_mask.sum()
    # the clouds: the same pixels back-projected agree with the ideal camera's
    p_fix, _ = back_project(np.where(near_edge, 0, fixed), K)
    p_ideal, _ = back_project(np.where(near_edge | ~valid, 0, ideal), K)
    assert len(p_fix) == len(p_ideal) and np.median(np.linalg.norm(p_fix - p_ideal, axis=1)) < 1e-3
    # without distortion nothing changes
    same, same_mask = undistort(distorted, K, (), mask)
    assert same is distorted and same_mask is mask


def test_intrinsics_distortion_and_depth_scale(tmp_path):
    from fgcore.observation import load_depth, load_intrinsics

    p = tmp_path / "K.json"
    p.write_text(json.dumps({"fx": 500, "fy": 500, "cx": 320, "cy": 240, "width": 640, "height": 480, "D": list(D_LENS)}))
    assert load_intrinsics(p).D == D_LENS
    p.write_text(json.dumps({"fx": 500, "fy": 500, "cx": 320, "cy": 240, "width": 640, "height": 480, "D": [1, 2]}))
    with pytest.raises(FuncGraspError, match="key 'D' must be a list of 4, 5 or 8"):
        load_intrinsics(p)
    png = tmp_path / "d.png"
    Image.fromarray(np.full((4, 4), 8000, np.uint16)).save(png)  # 0.1 mm units (some Intel cameras)
    assert load_depth(png, png_scale=0.0001)[0, 0] == pytest.approx(0.8)
    assert load_depth(png)[0, 0] == pytest.approx(8.0)
