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
import itertools
import json
import logging
import time
from collections import Counter
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any, Iterator

import numpy as np
import trimesh
from tqdm import tqdm

from fgcore.artifacts import atomic_dir, write_json, write_table
from fgcore.categories import BUILTIN, Category
from fgcore.config import BaseConfig, rng
from fgcore.dataset import augment as aug
from fgcore.dataset import fill, loaders, procedural
from fgcore.dataset.canonical import canonicalize, detect_handle_axis
from fgcore.dataset.config import AugmentConfig, n_base_of, source_parts
from fgcore.errors import ConfigError, FuncGraspError
from fgcore.dataset.objects import OBJECTS_SCHEMA
from fgcore.dataset.repair import repair
from fgcore.dataset.shapes import canonical_order
from fgcore.dataset.sheet import contact_sheet, short_caption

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


def procedural_shapes(base: BaseConfig, cfg: AugmentConfig, categories: tuple[str, ...]) -> Iterator[BaseShape]:
    """Generated base shapes of ``categories`` (the registry's ``generator``), seeded per
    (category, index), sized in the registry's ``size`` (and ``width``, for generators that take one)."""
    for category in categories:
        spec = base.category(category)
        if spec.generator not in procedural.BUILDERS:
            raise ConfigError(f"categories.{category}.generator: {spec.generator!r} is not a procedural generator "
                              f"(known: {', '.join(procedural.BUILDERS)}); give the category a mesh_folder "
                              "or use augment.source shapenet / acronym")
        builder = procedural.BUILDERS[spec.generator]
        if spec.width and not builder.takes_width:
            raise ConfigError(f"categories.{category}.width: the {spec.generator} generator takes no body width "
                              "(its size is the registry's size); leave width empty")
        width = (tuple(spec.width),) if spec.width else ()
        for i in range(n_base_of(cfg, category, procedural=True)):
            params = builder.sample(rng(base, STAGE, category, i), tuple(spec.size), *width)
            g = builder.build(params, builder.segments(cfg.segments))
            fixed = repair(g.mesh)
            yield BaseShape(f"{category}_{i:03d}", category, "procedural", fixed.mesh, g.keypoints, fixed.actions, fixed.rejection)


def source_meshes(base: BaseConfig, cfg: AugmentConfig, categories: tuple[str, ...], source: str,
                  root: str | Path = ".") -> Iterator[loaders.SourceMesh]:
    """The real meshes of ``categories`` from ``source`` (shapenet | acronym | folder)."""
    limit = {c: n_base_of(cfg, c, procedural=False) for c in categories}
    if source == "shapenet":
        return loaders.iter_shapenet(cfg.root, categories, limit, cfg.up_axes, base.registry)
    if source == "acronym":
        return loaders.iter_acronym(cfg.root, categories, limit, cfg.up_axes, base.registry)
    return itertools.chain.from_iterable(
        loaders.iter_folder(c, base.category(c), limit[c], cfg.up_axes, root) for c in categories)


def real_shapes(base: BaseConfig, cfg: AugmentConfig, sources: Iterable[loaders.SourceMesh]) -> Iterator[BaseShape]:
    """Real base shapes: repaired, canonicalised (handle to +x where the registry says ``front:
    handle``), metric (ShapeNet and mesh-folder meshes scaled into the category's ``size``)."""
    seen: Counter = Counter()
    for src in sources:
        spec = base.category(src.category)
        stem = f"{src.category}_{src.source}_{src.model_id}"
        seen[stem] += 1
        name = stem if seen[stem] == 1 else f"{stem}_{seen[stem] - 1}"
        fixed = repair(src.mesh, remesh_resolution=cfg.remesh_resolution)
        if fixed.mesh is None:
            yield BaseShape(name, src.category, src.source, None, {}, fixed.actions, fixed.rejection)
            continue
        front = detect_handle_axis(fixed.mesh, src.up_axis) if spec.front == "handle" else None
        mesh, _ = canonicalize(fixed.mesh, src.up_axis, front)
        if src.source in ("shapenet", "folder"):
            mesh, _ = loaders.scale_to_size(mesh, spec.size_measure, spec.size, rng(base, STAGE, "size", src.key))
            mesh, _ = canonicalize(mesh, "z")
        yield BaseShape(name, src.category, src.source, mesh, {}, fixed.actions, None)


def base_shapes(base: BaseConfig, cfg: AugmentConfig, root: str | Path = ".") -> Iterator[BaseShape]:
    """Every base shape of ``base.categories``: from ``augment.source``, except categories with a
    registry ``mesh_folder``, which come from their folder (after the others)."""
    folder = tuple(c for c in base.categories if base.category(c).mesh_folder)
    others = tuple(c for c in base.categories if c not in folder)
    for source in source_parts(cfg) if others else ():
        if source == "procedural":
            yield from procedural_shapes(base, cfg, tuple(c for c in others if n_base_of(cfg, c, True)))
        else:
            yield from real_shapes(base, cfg, source_meshes(base, cfg, others, source))
    if folder:
        yield from real_shapes(base, cfg, source_meshes(base, cfg, folder, "folder", root))


def _float32(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """Round vertices to float32 (what the PLY stores) so stats match the file."""
    v = np.asarray(mesh.vertices, dtype=np.float32).astype(np.float64)
    return trimesh.Trimesh(v, np.asarray(mesh.faces), process=False)


def _ply_bytes(mesh: trimesh.Trimesh) -> bytes:
    return trimesh.exchange.ply.export_ply(mesh, encoding="binary", vertex_normal=False, include_attributes=False)


def _kp_json(kp: dict[str, np.ndarray]) -> str:
    return json.dumps({k: [round(float(x), 6) + 0.0 for x in np.asarray(v)] for k, v in sorted(kp.items())}, sort_keys=True)


def _where(base: BaseConfig, cfg: AugmentConfig, category: str) -> str:
    folder = base.category(category).mesh_folder
    return f"folder {folder}" if folder else f"{cfg.source}" + (f" ({cfg.root})" if cfg.source != "procedural" else "")


def split_by_source(base: BaseConfig, cfg: AugmentConfig, bases: list[BaseShape]) -> dict[str, str]:
    """Train/test of one category's usable base shapes: one seeded split per source, so a mixed
    dataset holds out ``test_fraction`` of each (a single source: the category's one split)."""
    category = bases[0].category
    sources = sorted({b.source for b in bases})
    out: dict[str, str] = {}
    for source in sources:
        key = (category,) if len(sources) == 1 else (category, source)
        names = [b.name for b in bases if b.source == source]
        out.update(aug.split_base_shapes(names, cfg.test_fraction, rng(base, STAGE, "split", *key)))
    return out


def run_augment(base: BaseConfig, cfg: AugmentConfig, out_dir: str | Path) -> dict[str, Any]:
    """Build the whole dataset into ``out_dir`` (replaced atomically); returns the metrics.

    ``mesh_path`` in objects.parquet is ``<out_dir as given>/meshes/<object_id>.ply``, so run
    from the repository root with ``out_dir="artifacts/augment"`` it is relative to the root.
    """
    t0 = time.perf_counter()
    out_dir = Path(out_dir)
    shapes_it = base_shapes(base, cfg)
    with atomic_dir(out_dir) as tmp:
        bases = list(tqdm(shapes_it, desc="base shapes", unit="shape", leave=False))
        splits: dict[str, str] = {}
        for category in base.categories:
            usable = [b for b in bases if b.category == category and b.mesh is not None]
            if not usable:
                rejected = Counter(b.rejection for b in bases if b.category == category)
                why = f"all {sum(rejected.values())} rejected ({', '.join(f'{k}: {v}' for k, v in sorted(rejected.items()))})" \
                    if rejected else "none found"
                raise FuncGraspError(f"augment: no usable {category} mesh from source {_where(base, cfg, category)}: {why}")
            splits.update(split_by_source(base, cfg, usable))
        rows, meshes = write_variants(bases, splits, cfg, tmp / "meshes", out_dir / "meshes", base.registry, base)
        write_table({f.name: [r[f.name] for r in rows] for f in OBJECTS_SCHEMA}, OBJECTS_SCHEMA, tmp / "objects.parquet")
        metrics = _metrics(rows, bases)
        write_json(metrics, tmp / "metrics.json")
        _sheet(base, cfg, bases, rows, meshes, tmp / "contact_sheet.png")
    log.info("augment: %d objects (%d base shapes, %d rejected) in %.1f s", metrics["objects"],
             len(bases), metrics["rejected"], time.perf_counter() - t0)
    return metrics


def write_variants(bases: list[BaseShape], splits: dict[str, str], cfg: AugmentConfig, mesh_dir: Path,
                   final_dir: Path, registry: Mapping[str, Category] = BUILTIN,
                   base: BaseConfig | None = None) -> tuple[list[dict[str, Any]], dict[str, trimesh.Trimesh]]:
    """Write every variant (the registry's ``variants`` family) of every accepted base shape as PLY
    into ``mesh_dir``; with ``cfg.fill.share`` (and ``base`` for the seeds), some training
    variants of open-top categories filled (``filled_variant``).

    Returns the objects.parquet rows (rejected base shapes included; ``mesh_path`` under
    ``final_dir``) and {object_id: mesh} of the written meshes.
    """
    mesh_dir.mkdir(parents=True, exist_ok=True)
    rows: list[dict[str, Any]] = []
    meshes: dict[str, trimesh.Trimesh] = {}
    for b in tqdm(bases, desc="variants", unit="shape", leave=False):
        if b.mesh is None:
            rows.append(_row(b, "orig", 1.0, 1.0, None, None, None, {}))
            continue
        family = registry[b.category].variants
        for taper, stretch in [(1.0, 1.0)] + (list(aug.variants(family)) if cfg.augment else []):
            mesh, kp = aug.augment(b.mesh, taper, stretch, b.keypoints)
            name = aug.variant_name(taper, stretch)
            if base is not None and splits[b.name] == "train" and registry[b.category].open_top:
                mesh, name, shift = filled_variant(mesh, name, cfg, rng(base, STAGE, "fill", f"{b.name}_{name}"))
                kp = {k: v + shift for k, v in kp.items()}
            mesh = _float32(canonical_order(mesh))
            object_id = f"{b.name}_{name}"
            (mesh_dir / f"{object_id}.ply").write_bytes(_ply_bytes(mesh))
            rel = (final_dir / f"{object_id}.ply").as_posix()
            rows.append(_row(b, name, taper, stretch, splits[b.name], mesh, rel, kp))
            meshes[object_id] = mesh
    return rows, meshes


def filled_variant(mesh: trimesh.Trimesh, name: str, cfg: AugmentConfig,
                   gen: np.random.Generator) -> tuple[trimesh.Trimesh, str, np.ndarray]:
    """With probability ``cfg.fill.share`` (one draw from ``gen``, always made) the canonical
    ``mesh`` with its cavity filled (``fill.fill_cavity``: level, and with ``heap_share`` a heap of
    balls, drawn from ``gen``), re-centred on its bbox, its variant ``name`` + ``_fill<level>``
    (+ ``_heap<k>``) and the (3,) shift applied (m; for the keypoints); otherwise all unchanged
    (also when the mesh has no cavity), shift 0."""
    f = cfg.fill
    none = np.zeros(3)
    if gen.random() >= f.share:
        return mesh, name, none
    level = float(np.round(gen.uniform(*f.level), 2))
    heap = None
    if gen.random() < f.heap_share:
        k = int(gen.integers(f.heap_balls[0], f.heap_balls[1] + 1))
        heap = gen.uniform(*f.heap_radius, size=k) * float(np.max(mesh.extents[:2]))
    filled = fill.fill_cavity(mesh, level, heap, gen, resolution=cfg.remesh_resolution or 128)
    if filled is None:
        return mesh, name, none
    shift = -(filled.bounds[0] + filled.bounds[1]) / 2.0  # a heap may rise above the rim: re-centre on the bbox, as augment does
    filled.apply_translation(shift)
    return filled, f"{name}_fill{level:g}" + (f"_heap{len(heap)}" if heap is not None else ""), shift


def _sheet(base: BaseConfig, cfg: AugmentConfig, bases: list[BaseShape], rows: list[dict[str, Any]],
           meshes: dict[str, trimesh.Trimesh], path: Path) -> None:
    """Contact sheet: the first base shapes of each category, then the variants of the first one."""
    sheet_rows = []
    for c in base.categories:
        items = [(r["base_shape"], meshes[r["object_id"]]) for r in rows
                 if r["category"] == c and r["augmentation"] == "orig" and r["object_id"] in meshes]
        if items:
            sheet_rows.append((c, items[: cfg.contact_sheet_columns]))
    first = next((b for b in bases if b.mesh is not None), None)
    if cfg.augment and first is not None:
        variants = [(r["augmentation"], meshes[r["object_id"]]) for r in rows if r["base_shape"] == first.name]
        sheet_rows.append((f"{short_caption(first.name)} variants", variants))
    if sheet_rows:
        contact_sheet(sheet_rows, path)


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
