"""Real-shape check: the geometry models on renders of the real ACRONYM / ShapeNetSem meshes.

No training shape comes from these meshes (the default dataset is procedural), so this measures
how the procedural categories transfer to real objects. Meshes are scaled to metres by their h5
``object/scale``, canonicalised with the dataset's ``canonicalize`` (the registry's up axes,
as ``../shared/data/README.md``: mugs and the bowl z, the bottle y; a mug's handle found by
``detect_handle_axis``), rendered from table-top cameras like the render stage's, and run
through ``run_infer_geometry`` exactly like the test views.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fgcore.acronym import load_acronym_mesh
from fgcore.categories import BUILTIN, by_acronym_prefix
from fgcore.dataset.canonical import canonicalize_as
from fgcore.geometry.data import DEFAULT_K, make_record, synthetic_views
from fgcore.lazy import lazy

geometry_infer = lazy("fgcore.geometry.infer")


def acronym_objects(acronym_dir: str | Path, registry=None) -> dict[str, list]:
    """{category: [ObjectRecord]} of the canonicalised meshes of every grasps/*.h5 file whose
    prefix is a registry ``acronym_prefix`` (up axis and handle from the registry; default the
    built-ins)."""
    registry = BUILTIN if registry is None else registry
    prefixes = by_acronym_prefix(registry)
    out: dict[str, list] = {}
    for h5 in sorted(Path(acronym_dir, "grasps").glob("*.h5")):
        cat = prefixes.get(h5.name.split("_")[0])
        if cat is None:
            continue
        canon = canonicalize_as(load_acronym_mesh(h5), registry[cat])[0]
        out.setdefault(cat, []).append(make_record(h5.name.split("_")[1][:8], canon))
    return out


def real_views(objects: list, category: str, n_views: int, synth_cfg, seed: int) -> list:
    """``n_views`` rendered views per real object at the render stage's default camera."""
    return list(synthetic_views(objects, n_views, synth_cfg, seed, DEFAULT_K, 640, 480, "real", category))


def real_check(acronym_dir, category: str, pose_model, completion_model, infer_cfg, synth_cfg, out_dir: Path,
               res: int, trunc: float, n_points: int, n_views: int = 4, seed: int = 0) -> dict | None:
    """Metrics (``run_infer_geometry``) for the real meshes of ``category``; None if there are none."""
    objs = acronym_objects(acronym_dir).get(category, [])
    if not objs:
        return None
    views = real_views(objs, category, n_views, synth_cfg, seed)
    m = geometry_infer.run_infer_geometry(views, {o.object_id: o.mesh for o in objs}, pose_model, completion_model, infer_cfg,
                                          category, out_dir, res, trunc, n_points)
    m["objects"] = [o.object_id for o in objs]
    m["extents_m"] = [np.round(o.mesh.extents, 4).tolist() for o in objs]
    return m
