"""The ``augment`` stage: base shapes -> repaired canonical meshes -> variants -> split -> files.

``run_augment(base, cfg, out_dir)`` writes, atomically as one folder:

- ``meshes/<object_id>.ply``: binary PLY (float32 vertices, canonical vertex order: the same
  params give the same bytes),
- ``objects.parquet`` (``objects/v1``, one row per object, rejected base shapes included),
- ``metrics.json``: counts per category and split, rejections by reason, repairs by action,
  size ranges, face counts,
- ``contact_sheet.png``: the first base shapes of each category and the variants of one mug.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import time
from collections import Counter
from pathlib import Path
from typing import Any, Iterator

import numpy as np
import trimesh
from tqdm import tqdm

from fgcore.artifacts import atomic_dir, write_json, write_table
from fgcore.config import BaseConfig, rng
from fgcore.dataset import augment as aug
from fgcore.dataset import loaders, procedural
from fgcore.dataset.canonical import canonicalize, detect_handle_axis
from fgcore.dataset.config import AugmentConfig
from fgcore.dataset.objects import OBJECTS_SCHEMA
from fgcore.dataset.repair import repair
from fgcore.dataset.shapes import canonical_order

log = logging.getLogger(__name__)
STAGE = "augment"


@dataclasses.dataclass
class BaseShape:
    """One base shape before augmentation (canonical frame, metres) or its rejection."""

    name: str
    category: str
    source: str
    mesh: trimesh.Trimesh | None
    keypoints: dict[str, np.ndarray]
    repairs: list[str]
    rejection: str | None


def procedural_shapes(base: BaseConfig, cfg: AugmentConfig) -> Iterator[BaseShape]:
    """Generated base shapes, seeded per (category, index)."""
    seg = {"mug": cfg.segments, "bowl": cfg.segments * 4 // 3, "bottle": cfg.segments * 4 // 3}
    builders = {"mug": (procedural.sample_mug_params, procedural.build_mug),
                "bowl": (procedural.sample_bowl_params, procedural.build_bowl),
                "bottle": (procedural.sample_bottle_params, procedural.build_bottle)}
    for category in base.categories:
        sample, build = builders[category]
        for i in range(getattr(cfg.n_base, category)):
            params = sample(rng(base, STAGE, category, i), tuple(getattr(cfg.size_ranges, category)))
            g = build(params, seg[category])
            fixed = repair(g.mesh)
            yield BaseShape(f"{category}_{i:03d}", category, "procedural", fixed.mesh, g.keypoints, fixed.actions, fixed.rejection)


def real_shapes(base: BaseConfig, cfg: AugmentConfig) -> Iterator[BaseShape]:
    """ShapeNet or ACRONYM base shapes: repaired, canonicalised (mug handle to +x), metric."""
    limit = {c: getattr(cfg.n_base, c) for c in base.categories}
    it = (loaders.iter_shapenet if cfg.source == "shapenet" else loaders.iter_acronym)(
        cfg.root, base.categories, limit, cfg.up_axes)
    seen: Counter = Counter()
    for src in it:
        stem = f"{src.category}_{cfg.source}_{src.model_id}"
        seen[stem] += 1
        name = stem if seen[stem] == 1 else f"{stem}_{seen[stem] - 1}"
        fixed = repair(src.mesh)
        if fixed.mesh is None:
            yield BaseShape(name, src.category, cfg.source, None, {}, fixed.actions, fixed.rejection)
            continue
        front = detect_handle_axis(fixed.mesh, src.up_axis) if src.category == "mug" else None
        mesh, _ = canonicalize(fixed.mesh, src.up_axis, front)
        if cfg.source == "shapenet":
            mesh, _ = loaders.scale_to_size(mesh, src.category, getattr(cfg.size_ranges, src.category),
                                            rng(base, STAGE, "size", src.key))
            mesh, _ = canonicalize(mesh, "z")
        yield BaseShape(name, src.category, cfg.source, mesh, {}, fixed.actions, None)


def _float32(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """Round vertices to float32 (what the PLY stores) so stats match the file."""
    v = np.asarray(mesh.vertices, dtype=np.float32).astype(np.float64)
    return trimesh.Trimesh(v, np.asarray(mesh.faces), process=False)


def _ply_bytes(mesh: trimesh.Trimesh) -> bytes:
    return trimesh.exchange.ply.export_ply(mesh, encoding="binary", vertex_normal=False, include_attributes=False)


def _kp_json(kp: dict[str, np.ndarray]) -> str:
    return json.dumps({k: [round(float(x), 6) + 0.0 for x in np.asarray(v)] for k, v in sorted(kp.items())}, sort_keys=True)


def run_augment(base: BaseConfig, cfg: AugmentConfig, out_dir: str | Path) -> dict[str, Any]:
    """Build the whole dataset into ``out_dir`` (replaced atomically); returns the metrics.

    ``mesh_path`` in objects.parquet is ``<out_dir as given>/meshes/<object_id>.ply``, so run
    from the repository root with ``out_dir="artifacts/augment"`` it is relative to the root.
    """
    t0 = time.perf_counter()
    out_dir = Path(out_dir)
    shapes_it = procedural_shapes(base, cfg) if cfg.source == "procedural" else real_shapes(base, cfg)
    bases: list[BaseShape] = []
    rows: list[dict[str, Any]] = []
    sheet_meshes: dict[str, list] = {c: [] for c in base.categories}
    variant_row: list = []
    with atomic_dir(out_dir) as tmp:
        (tmp / "meshes").mkdir()
        for b in tqdm(shapes_it, desc="augment", unit="shape", leave=False):
            bases.append(b)
        splits: dict[str, str] = {}
        for category in base.categories:
            names = [b.name for b in bases if b.category == category and b.mesh is not None]
            splits.update(aug.split_base_shapes(names, cfg.test_fraction, rng(base, STAGE, "split", category)))
        first = next((b for b in bases if b.mesh is not None and b.category == base.categories[0]), None)
        for b in bases:
            if b.mesh is None:
                rows.append(_row(b, "orig", 1.0, 1.0, None, None, None, {}))
                continue
            todo = [(1.0, 1.0)] + (list(aug.variants(b.category)) if cfg.augment else [])
            for taper, stretch in todo:
                mesh, kp = aug.augment(b.mesh, taper, stretch, b.keypoints)
                mesh = _float32(canonical_order(mesh))
                name = aug.variant_name(taper, stretch)
                object_id = f"{b.name}_{name}"
                (tmp / "meshes" / f"{object_id}.ply").write_bytes(_ply_bytes(mesh))
                rel = (out_dir / "meshes" / f"{object_id}.ply").as_posix()
                rows.append(_row(b, name, taper, stretch, splits[b.name], mesh, rel, kp))
                if name == "orig" and len(sheet_meshes[b.category]) < cfg.contact_sheet_columns:
                    sheet_meshes[b.category].append((b.name, mesh))
                if b is first:
                    variant_row.append((name, mesh))
        write_table({f.name: [r[f.name] for r in rows] for f in OBJECTS_SCHEMA}, OBJECTS_SCHEMA, tmp / "objects.parquet")
        metrics = _metrics(rows, bases)
        write_json(metrics, tmp / "metrics.json")
        from fgcore.dataset.sheet import contact_sheet

        sheet_rows = [(c, sheet_meshes[c]) for c in base.categories if sheet_meshes[c]]
        if cfg.augment and variant_row:
            sheet_rows.append((f"{first.name} variants", variant_row))
        if sheet_rows:
            contact_sheet(sheet_rows, tmp / "contact_sheet.png")
    log.info("augment: %d objects (%d base shapes, %d rejected) in %.1f s", metrics["objects"],
             len(bases), metrics["rejected"], time.perf_counter() - t0)
    return metrics


def _row(b: BaseShape, name: str, taper: float, stretch: float, split: str | None,
         mesh: trimesh.Trimesh | None, rel: str | None, kp: dict) -> dict[str, Any]:
    return {
        "object_id": f"{b.name}_{name}",
        "category": b.category,
        "source": b.source,
        "base_shape": b.name,
        "augmentation": name,
        "taper": float(taper),
        "stretch": float(stretch),
        "split": split,
        "extents": None if mesh is None else [float(x) for x in mesh.extents],
        "volume": None if mesh is None else float(mesh.volume),
        "watertight": False if mesh is None else bool(mesh.is_watertight),
        "faces": 0 if mesh is None else len(mesh.faces),
        "mesh_path": rel,
        "rejection_reason": b.rejection if mesh is None else None,
        "keypoints_json": _kp_json(kp),
        "repairs": ";".join(b.repairs),
    }


def _metrics(rows: list[dict[str, Any]], bases: list[BaseShape]) -> dict[str, Any]:
    """Counts per category/split, rejections and repairs, size ranges, face counts."""
    ok = [r for r in rows if r["mesh_path"] is not None]
    per: dict[str, Any] = {}
    for c in sorted({r["category"] for r in rows}):
        mine = [r for r in ok if r["category"] == c]
        ext = np.array([r["extents"] for r in mine]).reshape(-1, 3)
        orig = np.array([r["extents"] for r in mine if r["augmentation"] == "orig"]).reshape(-1, 3)
        per[c] = {
            "base_shapes": sum(1 for b in bases if b.category == c),
            "objects": len(mine),
            "train": sum(1 for r in mine if r["split"] == "train"),
            "test": sum(1 for r in mine if r["split"] == "test"),
            "rejected": sum(1 for b in bases if b.category == c and b.mesh is None),
            "height_m": _range(ext[:, 2]),
            "width_m": _range(ext[:, :2].max(axis=1) if len(ext) else ext[:, 0]),
            "orig_height_m": _range(orig[:, 2]),
            "orig_width_m": _range(orig[:, :2].max(axis=1) if len(orig) else orig[:, 0]),
            "all_watertight": all(r["watertight"] for r in mine),
            "faces_mean": float(np.mean([r["faces"] for r in mine])) if mine else None,
            "faces_max": max((r["faces"] for r in mine), default=None),
        }
    return {
        "objects": len(ok),
        "rejected": sum(1 for b in bases if b.mesh is None),
        "rejections": dict(Counter(b.rejection for b in bases if b.rejection)),
        "repairs": dict(Counter(a.split(":")[0] for b in bases for a in b.repairs)),
        "per_category": per,
    }


def _range(x: np.ndarray) -> list[float] | None:
    return [float(np.min(x)), float(np.max(x))] if len(x) else None
