"""Training and test data for the geometry stages, from the pipeline's artifacts.

Objects come from ``artifacts/augment/objects.parquet`` (canonical metric meshes); views from the
render stage's ``artifacts/render/views.mcap`` (``fgcore.views.read_views``), filtered by
category and split, plus extra views of the same meshes rendered here (``synth``) with the same
intrinsics so the small networks see enough viewpoints. Everything is deterministic in the seed.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np
import trimesh

from fgcore.dataset.objects import accepted, load_mesh, read_objects
from fgcore.errors import FuncGraspError
from fgcore.geometry import synth
from fgcore.geometry.config import SynthViewsConfig
from fgcore.views import read_views

log = logging.getLogger(__name__)

DEFAULT_K = np.array([[505.0, 0, 319.5], [0, 505.0, 239.5], [0, 0, 1]])
"""Intrinsics of extra views when the render stage gave none (its default camera, 640 x 480)."""


@dataclass
class ObjectRecord:
    """One canonical object: id, mesh (metres, z up, bbox centre at origin), scale = bbox diagonal."""

    object_id: str
    mesh: trimesh.Trimesh
    scale: float


def make_record(object_id: str, mesh: trimesh.Trimesh) -> ObjectRecord:
    """``ObjectRecord`` with s = |extents| of the mesh's axis-aligned bbox."""
    return ObjectRecord(object_id, mesh, float(np.linalg.norm(mesh.extents)))


def load_objects(objects_path: str | Path, category: str, split: str, root: str | Path = ".") -> list[ObjectRecord]:
    """Accepted objects of ``category`` and ``split`` from objects.parquet, meshes loaded."""
    rows = accepted(read_objects(objects_path), category, split)
    return [make_record(r["object_id"], load_mesh(r, root)) for r in rows]


def pipeline_views(views_path: str | Path | None, category: str, split: str | None) -> list:
    """Views of ``category`` (and ``split`` if given) from a views MCAP; [] if ``views_path`` is None."""
    if views_path is None or not Path(views_path).exists():
        return []

    return [v for v in read_views(views_path) if v.category == category and (split is None or v.split == split)]


def synthetic_views(objects: list[ObjectRecord], n_per_object: int, cfg: SynthViewsConfig, seed: int,
                    K: np.ndarray, width: int, height: int, split: str, category: str | None = None) -> Iterator:
    """``n_per_object`` table-top views per object (``fgcore.views.View``), seeded per object."""
    for k, obj in enumerate(objects):
        rng = np.random.default_rng([seed, k])
        for j in range(n_per_object):
            yield synth.render_table_view(obj.mesh, rng, K=K, width=width, height=height, depth_noise=cfg.depth_noise,
                                          view_id=f"{obj.object_id}/synth{j}", object_id=obj.object_id,
                                          category=category, split=split, distance=tuple(cfg.distance_range),
                                          elevation_deg=tuple(cfg.elevation_deg_range))


def camera_of(views: list) -> tuple[np.ndarray, int, int]:
    """(K, width, height) of the first view, or the render stage's default camera."""
    if views:
        return views[0].K, views[0].width, views[0].height
    return DEFAULT_K, 640, 480


def view_set(objects: list[ObjectRecord], views_path, category: str, split: str, cfg: SynthViewsConfig,
             seed: int) -> tuple[list, str]:
    """The views of a split: the render stage's, plus ``cfg.views_per_object`` extra per object for
    "train"; for "test", the render stage's or (if none) ``cfg.test_views_per_object`` rendered here.

    Returns (views, source) with source "render", "render+synth" or "synth". Views whose object is not
    in ``objects`` are dropped (rejected objects).
    """
    ids = {o.object_id for o in objects}
    views = [v for v in pipeline_views(views_path, category, split) if v.object_id in ids]
    K, w, h = camera_of(views)
    n_extra = cfg.views_per_object if split == "train" else (0 if views else cfg.test_views_per_object)
    extra = list(synthetic_views(objects, n_extra, cfg, seed, K, w, h, split, category)) if n_extra else []
    source = "+".join(s for s, v in (("render", views), ("synth", extra)) if v) or "none"
    return views + extra, source


def cloud_record(view, scale: float, min_points: int, max_points: int = 2048, seed: int = 0) -> dict | None:
    """{cloud (M<=max_points, 3) float32 camera m, T_cam_obj (4, 4), scale, view_id, object_id} or None
    when the view has fewer than ``min_points`` valid points."""
    cloud = view.partial_cloud()
    if len(cloud) < min_points or not np.isfinite(cloud).all():
        return None
    if len(cloud) > max_points:
        cloud = cloud[np.random.default_rng(seed).choice(len(cloud), max_points, replace=False)]
    return {"cloud": np.asarray(cloud, np.float32), "T_cam_obj": view.T_cam_obj, "scale": scale,
            "view_id": view.view_id, "object_id": view.object_id}


def require_objects(objects: list[ObjectRecord], category: str, split: str, path) -> list[ObjectRecord]:
    """``objects`` or a one-line error naming the objects file, category and split."""
    if not objects:
        raise FuncGraspError(f"{path}: no accepted {split} objects of category {category!r}")
    return objects
