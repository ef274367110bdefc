"""Render single table-top views of one object: camera sampling, ray casting, noise, checks.

Each view is a fresh arrangement: a random table rectangle, the object upright at a random yaw
and position, a random camera (``fgcore.render.camera``) and intrinsics. A draw is kept when the
object's projected bounding box stays ``border_margin`` pixels inside the image (the whole object
is seen, as a detector would crop it) and the object shows at least ``min_mask_pixels`` pixels;
otherwise it is redrawn, up to ``max_tries`` times.
"""

from __future__ import annotations

import logging

import numpy as np

from fgcore.errors import FuncGraspError
from fgcore.render import camera
from fgcore.render.config import RenderConfig
from fgcore.render.noise import apply_noise
from fgcore.render.raycast import ObjectRaycaster, Table, project_box, raycast_view
from fgcore.transforms import invert
from fgcore.views import View

log = logging.getLogger(__name__)


def _inside(box: tuple[int, int, int, int] | None, cfg: RenderConfig) -> bool:
    if box is None:
        return False
    u0, u1, v0, v1 = box
    m = cfg.border_margin
    return u0 >= m and v0 >= m and u1 <= cfg.width - m and v1 <= cfg.height - m


def sample_view(raycaster: ObjectRaycaster, cfg: RenderConfig, rng: np.random.Generator, what: str = "object"):
    """Draw one accepted arrangement and render it.

    Returns
    -------
    K (3, 3), T_world_cam (4, 4), T_world_obj (4, 4), depth (H, W) float32 (noisy if enabled,
    0 = no return), mask (H, W) bool object pixels.

    Raises ``FuncGraspError`` naming ``what`` if no draw is accepted in ``cfg.max_tries``.
    """
    for _ in range(cfg.max_tries):
        K = camera.sample_intrinsics(cfg, rng)
        x0, x1, y0, y1 = camera.sample_table(cfg, rng)
        table = Table(x0, x1, y0, y1, -cfg.floor_depth)
        T_wo = camera.sample_object_pose(raycaster.bounds, cfg, rng)
        target = T_wo[:3, 3] + T_wo[:3, :3] @ (0.5 * (raycaster.bounds[0] + raycaster.bounds[1]))
        T_wc = camera.sample_camera_pose(target, cfg, rng)
        if T_wc is None:
            continue
        box = project_box(raycaster.bounds, invert(T_wc) @ T_wo, K, cfg.width, cfg.height)
        if not _inside(box, cfg):
            continue  # the object's bounding box leaves the image (cheap test before casting)
        hits = raycast_view(raycaster, K, cfg.width, cfg.height, T_wc, T_wo, table)
        mask = hits.is_object
        if mask.sum() < cfg.min_mask_pixels:
            continue
        depth = apply_noise(hits.depth, hits.cos_incidence, cfg.noise, rng, cfg.min_range, cfg.max_range)
        return K, T_wc, T_wo, depth, mask
    raise FuncGraspError(
        f"render: no acceptable view of {what} in {cfg.max_tries} draws (object too large or small for "
        "render.distance_range / render.min_mask_pixels?)"
    )


def cloud_errors(raycaster: ObjectRaycaster, view: View, max_points: int = 1000) -> np.ndarray:
    """(M,) float32 distances (m) of a view's partial cloud to the true surface (needs T_world_obj),
    on at most ``max_points`` evenly strided points of the cloud."""
    pts = view.partial_cloud("object")
    if len(pts) > max_points:
        pts = pts[np.linspace(0, len(pts) - 1, max_points).astype(int)]
    return raycaster.distance(pts) if len(pts) else np.zeros(0, dtype=np.float32)


def render_object_views(
    mesh,
    n_views: int,
    cfg: RenderConfig,
    rng: np.random.Generator,
    *,
    object_id: str | None = None,
    category: str | None = None,
    split: str | None = None,
    nthreads: int = 0,
    errors: list[np.ndarray] | None = None,
) -> list[View]:
    """``n_views`` single views of ``mesh`` (metric canonical frame, z up) on a table.

    Returns Views with ``view_id = "<object_id>/<k>"``, ground-truth ``T_world_obj`` and the
    metadata given; ``log_time_ns`` is left 0 for the writer to assign. If ``errors`` is a list,
    each view's ``cloud_errors`` are appended to it.
    """
    rc = ObjectRaycaster(mesh, nthreads=nthreads)
    views = []
    for k in range(n_views):
        K, T_wc, T_wo, depth, mask = sample_view(rc, cfg, rng, what=object_id or "object")
        views.append(
            View(
                view_id=f"{object_id or 'object'}/{k}",
                depth=depth,
                K=K,
                T_world_cam=T_wc,
                mask=mask,
                T_world_obj=T_wo,
                object_id=object_id,
                category=category,
                split=split,
            )
        )
        if errors is not None:
            errors.append(cloud_errors(rc, views[-1]))
    return views
