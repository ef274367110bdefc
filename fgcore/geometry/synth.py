"""Extra table-top training views, rendered with the render stage's camera sampler and ray caster.

The pipeline's views come from the render stage; this module renders *extra* training views of
the training meshes, the views of a known mesh for ``ShapeField.from_mesh``, and the small scenes
the tests use. It owns no camera model or renderer of its own: object poses and cameras come from
``fgcore.render.camera`` (the render stage's sampler) and depth from
``fgcore.render.raycast.render_depth`` with no table (the object alone, as a segmented view).
Frames: world z = 0 is the table, objects stand on it upright; cameras are OpenCV (x right, y
down, z forward).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import trimesh

from fgcore.errors import FuncGraspError
from fgcore.render import camera
from fgcore.render.config import RenderConfig
from fgcore.render.raycast import render_depth
from fgcore.views import View

_CAMERA = RenderConfig(height_range=(0.0, 10.0))
"""The render stage's default camera and object-pose ranges; any camera height is accepted (these
views have no table or floor, so no draw is ever refused)."""


def intrinsics(width: int = 160, height: int = 120, fov_deg: float = 55.0) -> np.ndarray:
    """(3, 3) pinhole K with a horizontal field of view ``fov_deg``, principal point at the centre."""
    f = 0.5 * width / np.tan(np.radians(fov_deg) / 2)
    return np.array([[f, 0, width / 2], [0, f, height / 2], [0, 0, 1.0]])


def render_table_view(mesh: trimesh.Trimesh, rng: np.random.Generator, K: np.ndarray | None = None,
                      width: int = 160, height: int = 120, depth_noise: float = 0.0,
                      view_id: str = "synth", object_id: str | None = None, category: str | None = None,
                      distance: tuple[float, float] = (0.45, 0.75),
                      elevation_deg: tuple[float, float] = (20.0, 60.0), split: str | None = None) -> View:
    """One view of the canonical ``mesh`` standing on the table, the object alone in the image.

    The object pose (uniform yaw, +-5 cm on the table) and the camera (uniform azimuth, elevation
    in ``elevation_deg``, distance in ``distance`` (m) to its bounding-box centre, look-at jitter
    and roll) are drawn with the render stage's ``sample_object_pose`` / ``sample_camera_pose``;
    depth (H, W) float32 m (0 = miss) and mask from ``render_depth`` with no table. Gaussian depth
    noise of sigma ``depth_noise`` (m) is added on the mask if > 0.
    """
    K = intrinsics(width, height) if K is None else np.asarray(K, float)
    cfg = dataclasses.replace(_CAMERA, distance_range=tuple(distance), elevation_deg_range=tuple(elevation_deg))
    T_world_obj = camera.sample_object_pose(mesh.bounds, cfg, rng)
    target = T_world_obj[:3, 3] + T_world_obj[:3, :3] @ mesh.bounds.mean(axis=0)
    T_world_cam = camera.sample_camera_pose(target, cfg, rng)
    if T_world_cam is None:  # only for a camera below the table: elevation_deg must be > 0
        raise FuncGraspError(f"synthetic view: elevation_deg {elevation_deg} puts the camera below the table")
    depth, mask = render_depth(mesh, K, width, height, T_world_cam, T_world_obj, table=None)
    if depth_noise > 0:
        depth = np.where(mask, depth + rng.normal(0, depth_noise, depth.shape), 0).astype(np.float32)
    return View(view_id=view_id, depth=depth, K=K, T_world_cam=T_world_cam, mask=mask, T_world_obj=T_world_obj,
                object_id=object_id, category=category, split=split)
