"""Depth rendering with open3d, table-top cameras, and procedural category shapes.

The pipeline's views come from the render stage; this module renders *extra* training views of
the training meshes (same camera model), the views of a known mesh for ``ShapeField.from_mesh``,
and the tiny scenes the tests and benchmarks use. Frames: world z = 0 is the table, objects stand
on it upright; cameras are OpenCV (x right, y down, z forward).
"""

from __future__ import annotations

import numpy as np
import trimesh

from fgcore import transforms as tf
from fgcore.views import View


def backproject(depth: np.ndarray, mask: np.ndarray, K: np.ndarray) -> np.ndarray:
    """(H, W) depth (m) and mask -> (N, 3) camera points; pixel (u, v) is at (u - cx) / fx as in
    ``fgcore.views.View.partial_cloud``."""
    v, u = np.nonzero(mask & np.isfinite(depth) & (depth > 0))
    z = depth[v, u].astype(np.float64)
    return np.stack([(u - K[0, 2]) * z / K[0, 0], (v - K[1, 2]) * z / K[1, 1], z], axis=1)


def intrinsics(width: int = 160, height: int = 120, fov_deg: float = 55.0) -> np.ndarray:
    """(3, 3) pinhole K with a horizontal field of view ``fov_deg``, principal point at the centre."""
    f = 0.5 * width / np.tan(np.radians(fov_deg) / 2)
    return np.array([[f, 0, width / 2], [0, f, height / 2], [0, 0, 1.0]])


def render_depth(mesh: trimesh.Trimesh, K: np.ndarray, width: int, height: int,
                 T_world_cam: np.ndarray, T_world_obj: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ray-cast ``mesh`` (canonical frame) placed at ``T_world_obj`` from an OpenCV camera.

    Returns depth (H, W) float32 (z in the camera, 0 = miss) and mask (H, W) bool. Pixel (u, v)
    looks along ((u - cx) / fx, (v - cy) / fy, 1), matching ``View.partial_cloud``.
    """
    import open3d as o3d

    T_cam_obj = tf.invert(T_world_cam) @ T_world_obj
    verts = tf.apply(T_cam_obj, np.asarray(mesh.vertices, dtype=np.float64)).astype(np.float32)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(verts), o3d.core.Tensor(np.asarray(mesh.faces, dtype=np.uint32)))
    u, v = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
    dirs = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], axis=-1)
    rays = np.concatenate([np.zeros_like(dirs), dirs], axis=-1).astype(np.float32)
    t_hit = scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy()  # along unnormalised dir = z
    mask = np.isfinite(t_hit)
    depth = np.where(mask, t_hit, 0.0).astype(np.float32)
    return depth, mask


def table_camera(rng: np.random.Generator, target: np.ndarray, distance: tuple[float, float] = (0.45, 0.75),
                 elevation_deg: tuple[float, float] = (20.0, 60.0)) -> np.ndarray:
    """T_world_cam of a camera looking at ``target`` (3,) from a random azimuth / elevation / distance."""
    az = rng.uniform(0, 2 * np.pi)
    el = np.radians(rng.uniform(*elevation_deg))
    d = rng.uniform(*distance)
    eye = np.asarray(target, float) + d * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    return tf.look_at(eye, target)


def upright_pose(mesh: trimesh.Trimesh, yaw: float, xy: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    """T_world_obj standing the canonical ``mesh`` on the table z = 0 with a yaw about +z."""
    zmin = float(mesh.bounds[0, 2])
    return tf.make_transform(tf.rotation_about_z(yaw), [xy[0], xy[1], -zmin])


def render_table_view(mesh: trimesh.Trimesh, rng: np.random.Generator, K: np.ndarray | None = None,
                      width: int = 160, height: int = 120, depth_noise: float = 0.0,
                      view_id: str = "synth", object_id: str | None = None, category: str | None = None,
                      distance: tuple[float, float] = (0.45, 0.75),
                      elevation_deg: tuple[float, float] = (20.0, 60.0), split: str | None = None) -> View:
    """One table-top view of ``mesh`` with a random yaw and camera; Gaussian depth noise (m) if > 0."""
    K = intrinsics(width, height) if K is None else np.asarray(K, float)
    T_world_obj = upright_pose(mesh, rng.uniform(0, 2 * np.pi), tuple(rng.uniform(-0.05, 0.05, 2)))
    target = T_world_obj[:3, 3] + rng.normal(0, 0.01, 3)
    T_world_cam = table_camera(rng, target, distance, elevation_deg)
    depth, mask = render_depth(mesh, K, width, height, T_world_cam, T_world_obj)
    if depth_noise > 0:
        depth = np.where(mask, depth + rng.normal(0, depth_noise, depth.shape), 0).astype(np.float32)
    return View(view_id=view_id, depth=depth, K=K, T_world_cam=T_world_cam, mask=mask, T_world_obj=T_world_obj,
                object_id=object_id, category=category, split=split)


def canonical(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """Translate ``mesh`` so its axis-aligned bounding-box centre is the origin (z already up)."""
    mesh = mesh.copy()
    mesh.apply_translation(-mesh.bounds.mean(axis=0))
    return mesh


def _revolve(profile: list[tuple[float, float]], sections: int = 48) -> trimesh.Trimesh:
    """Closed (r, z) profile revolved about +z -> watertight mesh."""
    mesh = trimesh.creation.revolve(np.asarray(profile, float), sections=sections)
    mesh.fix_normals()
    return mesh


def procedural_shape(category: str, rng: np.random.Generator) -> trimesh.Trimesh:
    """A random watertight mug / bowl / bottle in the canonical frame (metres, z up, handle +x).

    Small test shapes only; the pipeline's shapes come from the augment stage.
    """
    if category == "bottle":
        r, h = rng.uniform(0.025, 0.045), rng.uniform(0.14, 0.24)
        rn, hn = r * rng.uniform(0.3, 0.45), h * rng.uniform(0.15, 0.3)
        hs = h - hn - rng.uniform(0.02, 0.04)
        prof = [(0, 0), (r, 0), (r, hs), (rn, h - hn), (rn, h), (0, h)]
        return canonical(_revolve(prof))
    if category == "bowl":
        r, h, t = rng.uniform(0.06, 0.09), rng.uniform(0.04, 0.07), rng.uniform(0.006, 0.01)
        rb = r * rng.uniform(0.4, 0.6)
        prof = [(0, 0), (rb, 0), (r, h), (r - t, h), (rb - t, t), (0, t)]
        return canonical(_revolve(prof))
    if category == "mug":
        r, h, t = rng.uniform(0.035, 0.05), rng.uniform(0.08, 0.12), rng.uniform(0.005, 0.008)
        body = _revolve([(0, 0), (r, 0), (r, h), (r - t, h), (r - t, t), (0, t)])
        hr = h * rng.uniform(0.25, 0.35)
        handle = trimesh.creation.torus(major_radius=hr, minor_radius=rng.uniform(0.006, 0.009),
                                        major_sections=32, minor_sections=12)
        handle.apply_transform(tf.make_transform(np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0.0]]), [r, 0, h / 2]))
        mesh = trimesh.boolean.union([body, handle], engine="manifold")
        return canonical(mesh)
    raise ValueError(f"unknown category {category!r}")
