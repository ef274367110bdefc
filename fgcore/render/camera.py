"""Table-top camera model: intrinsics like an Azure Kinect DK depth camera and camera/object poses.

World frame: the table top is z = 0, +z up. The object stands upright on it: ``T_world_obj`` is
a yaw about z plus a translation whose z lifts the canonical mesh's lowest point onto the table.
The camera is an OpenCV camera (x right, y down, z forward) looking at the object from a random
azimuth, elevation and distance, with a little roll.
"""

from __future__ import annotations

import numpy as np

from fgcore.render.config import RenderConfig
from fgcore.transforms import look_at, make_transform, rotation_about_z


def sample_intrinsics(cfg: RenderConfig, rng: np.random.Generator) -> np.ndarray:
    """(3, 3) K with fx = fy in ``cfg.fx_range`` and the principal point near the image centre."""
    fx = rng.uniform(*cfg.fx_range)
    cx = (cfg.width - 1) / 2 + rng.uniform(-cfg.principal_jitter, cfg.principal_jitter)
    cy = (cfg.height - 1) / 2 + rng.uniform(-cfg.principal_jitter, cfg.principal_jitter)
    return np.array([[fx, 0.0, cx], [0.0, fx, cy], [0.0, 0.0, 1.0]])


def object_on_table(mesh_bounds: np.ndarray, yaw: float, xy: np.ndarray) -> np.ndarray:
    """(4, 4) ``T_world_obj``: yaw about z, at table position (2,) ``xy``, lowest point on z = 0.

    Parameters
    ----------
    mesh_bounds : (2, 3) the canonical mesh's axis-aligned bounds (min, max).
    """
    return make_transform(rotation_about_z(yaw), [xy[0], xy[1], -float(np.asarray(mesh_bounds)[0, 2])])


def sample_object_pose(mesh_bounds: np.ndarray, cfg: RenderConfig, rng: np.random.Generator) -> np.ndarray:
    """A random upright ``T_world_obj``: uniform yaw, position within ``cfg.object_offset``."""
    yaw = rng.uniform(-np.pi, np.pi)
    xy = rng.uniform(-cfg.object_offset, cfg.object_offset, size=2)
    return object_on_table(mesh_bounds, yaw, xy)


def roll(T_world_cam: np.ndarray, angle: float) -> np.ndarray:
    """Rotate a camera about its optical (+z) axis by ``angle`` (rad)."""
    return T_world_cam @ make_transform(rotation_about_z(angle), np.zeros(3))


def sample_camera_pose(target: np.ndarray, cfg: RenderConfig, rng: np.random.Generator) -> np.ndarray | None:
    """A random table-top ``T_world_cam`` looking at about ``target`` (3,), or None if too high/low.

    Azimuth is uniform, elevation and distance uniform in their ranges; the look-at point is
    jittered by ``cfg.target_jitter`` and the camera rolled by up to ``cfg.roll_deg``.
    """
    az = rng.uniform(-np.pi, np.pi)
    el = np.deg2rad(rng.uniform(*cfg.elevation_deg_range))
    dist = rng.uniform(*cfg.distance_range)
    look = np.asarray(target, dtype=np.float64) + rng.uniform(-cfg.target_jitter, cfg.target_jitter, size=3)
    eye = look + dist * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    r = np.deg2rad(rng.uniform(-cfg.roll_deg, cfg.roll_deg))
    if not (cfg.height_range[0] <= eye[2] <= cfg.height_range[1]):
        return None
    return roll(look_at(eye, look), r)


def sample_table(cfg: RenderConfig, rng: np.random.Generator) -> tuple[float, float, float, float]:
    """Table rectangle (x0, x1, y0, y1) in the world, its centre offset by up to ``cfg.table_offset``."""
    c = rng.uniform(-cfg.table_offset, cfg.table_offset, size=2)
    hx, hy = cfg.table_half_extents
    return (c[0] - hx, c[0] + hx, c[1] - hy, c[1] + hy)
