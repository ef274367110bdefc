"""Real-data sources: ShapeNetCore v2, ACRONYM and mesh folders, read into metric source meshes.

What each category's meshes are (synset, ACRONYM prefix, up axis, size) comes from the category
registry (``fgcore.categories``, params.yaml ``categories``).

- ShapeNetCore v2: ``<root>/<synset>/<model_id>/models/model_normalized.obj``, y up, normalised
  (unit bbox diagonal); ``shapenet_synset`` names the synset. The pipeline scales each mesh to a
  real size drawn from the category's ``size`` (see ``scale_to_size``).
- ACRONYM: ``<root>/grasps/<Cat>_<id>_<scale>.h5`` with ``object/file`` (mesh path relative to
  ``root``) and ``object/scale`` (multiply the mesh vertices by it to get metres), meshes in
  ``<root>/meshes/<Cat>/<id>.obj`` in their ShapeNetSem orientation: mugs and bowls z up,
  bottles y up (the registry's ``up_axis``; override per category or per ``<Cat>_<id>``;
  ``auto`` finds it from each mesh, as acronym_more needs).
- A mesh folder (``mesh_folder``): ``<folder>/*.obj|ply|stl|off|glb``, one object per file, in
  the category's ``up_axis``, scaled into its ``size`` like ShapeNet.

Every bad file (missing, unreadable, empty, not a mesh, non-finite vertices, missing h5 key,
unknown category) raises a one-line ``FuncGraspError`` naming the file or key.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Iterator, Mapping, Sequence

import h5py
import numpy as np
import trimesh

from fgcore.acronym import check_metric_size, mesh_path_under
from fgcore.categories import BUILTIN, MESH_SUFFIXES, Category, by_acronym_prefix
from fgcore.dataset.canonical import detect_up_axis
from fgcore.errors import FuncGraspError

SHAPENET_UP = "y"
"""ShapeNetCore v2 meshes are y up."""


def _registry(registry: Mapping[str, Category] | None) -> Mapping[str, Category]:
    return BUILTIN if registry is None else registry


@dataclasses.dataclass
class SourceMesh:
    """A real mesh as found on disk, made metric but not yet canonical."""

    key: str
    """Stable object key: ``<synset>/<model_id>``, the ACRONYM h5 stem or ``<category>/<file stem>``."""
    category: str
    """Our category name."""
    source: str
    """"shapenet", "acronym" or "folder" (a registry ``mesh_folder``)."""
    model_id: str
    """The dataset's model id."""
    mesh: trimesh.Trimesh
    """Vertices in metres (ACRONYM) or ShapeNet's normalised units (scaled later)."""
    up_axis: str
    """Source axis pointing up."""
    path: Path
    """The mesh file."""


def read_mesh_file(path: str | Path) -> trimesh.Trimesh:
    """Load a mesh file as one ``Trimesh`` (scenes are concatenated), checked.

    Raises a one-line ``FuncGraspError`` naming the file when it is missing, unreadable, holds
    no triangles, or has non-finite vertices.
    """
    path = Path(path)
    if not path.is_file():
        raise FuncGraspError(f"{path}: mesh file not found")
    try:
        mesh = trimesh.load(path, force="mesh", process=False, skip_materials=True)
    except Exception as exc:
        raise FuncGraspError(f"{path}: not a readable mesh file ({type(exc).__name__})") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0 or len(mesh.vertices) == 0:
        raise FuncGraspError(f"{path}: not a mesh (no triangles)")
    if not np.isfinite(np.asarray(mesh.vertices)).all():
        raise FuncGraspError(f"{path}: mesh has NaN or infinite vertices")
    return mesh


def resolve_up(category: str, object_key: str, overrides: Mapping[str, str], default: str,
               mesh: trimesh.Trimesh | None = None, open_top: bool = False) -> str:
    """Up axis for an object: override by object key, then by category, then ``default``; ``auto``
    is found from ``mesh`` (``detect_up_axis`` with the registry's ``open_top``)."""
    up = str(overrides.get(object_key, overrides.get(category, default)))
    if up != "auto":
        return up
    if mesh is None:
        raise FuncGraspError(f"{object_key}: up_axis auto needs the mesh")
    return detect_up_axis(mesh, open_top)


def iter_shapenet(root: str | Path, categories: Sequence[str], limit: Mapping[str, int | None] | None = None,
                  up_overrides: Mapping[str, str] | None = None,
                  registry: Mapping[str, Category] | None = None) -> Iterator[SourceMesh]:
    """Yield ShapeNetCore v2 meshes of ``categories`` (the registry's ``shapenet_synset``), sorted
    by model id, at most ``limit[c]`` (None: all).

    A missing root or synset folder raises a one-line ``FuncGraspError`` naming it.
    """
    root = Path(root)
    registry = _registry(registry)
    if not root.is_dir():
        raise FuncGraspError(f"{root}: ShapeNetCore folder not found (augment.root)")
    for category in categories:
        synset = registry[category].shapenet_synset if category in registry else ""
        if not synset:
            raise FuncGraspError(f"categories.{category}.shapenet_synset: not set, so {category!r} has no ShapeNet meshes")
        syn = root / synset
        if not syn.is_dir():
            raise FuncGraspError(f"{syn}: missing ShapeNet synset folder for {category}")
        models = sorted(p for p in syn.iterdir() if (p / "models" / "model_normalized.obj").is_file())
        if limit is not None and limit.get(category) is not None:
            models = models[: limit[category]]
        for model in models:
            path = model / "models" / "model_normalized.obj"
            key = f"{syn.name}/{model.name}"
            mesh = read_mesh_file(path)
            up = resolve_up(category, key, up_overrides or {}, SHAPENET_UP, mesh, registry[category].open_top)
            yield SourceMesh(key, category, "shapenet", model.name, mesh, up, path)


def acronym_category(h5_path: str | Path, registry: Mapping[str, Category] | None = None) -> str:
    """Our category from an ACRONYM file name ``<Cat>_<id>_<scale>.h5`` (the registry's
    ``acronym_prefix``); unknown -> error."""
    prefixes = by_acronym_prefix(_registry(registry))
    prefix = Path(h5_path).name.split("_", 1)[0]
    if prefix not in prefixes:
        raise FuncGraspError(f"{h5_path}: unknown category {prefix!r} (known: {', '.join(prefixes)})")
    return prefixes[prefix]


def read_acronym_object(h5_path: str | Path) -> tuple[str, float]:
    """(``object/file``, ``object/scale``) from an ACRONYM grasp file, with one-line errors."""
    h5_path = Path(h5_path)
    if not h5_path.is_file():
        raise FuncGraspError(f"{h5_path}: ACRONYM grasp file not found")
    try:
        f = h5py.File(h5_path, "r")
    except Exception as exc:
        raise FuncGraspError(f"{h5_path}: not a readable HDF5 file ({type(exc).__name__})") from None
    with f:
        for key in ("object/file", "object/scale"):
            if key not in f:
                raise FuncGraspError(f"{h5_path}: missing key {key!r}")
        mesh_file = f["object/file"][()]
        scale = f["object/scale"][()]
    if isinstance(mesh_file, bytes):
        mesh_file = mesh_file.decode()
    try:
        scale = float(np.asarray(scale).reshape(-1)[0])
    except (ValueError, IndexError):
        raise FuncGraspError(f"{h5_path}: key 'object/scale' is not a number") from None
    if not (np.isfinite(scale) and scale > 0):
        raise FuncGraspError(f"{h5_path}: key 'object/scale' must be a positive number, got {scale}")
    return str(mesh_file), scale


def load_acronym(h5_path: str | Path, root: str | Path | None = None,
                 up_overrides: Mapping[str, str] | None = None,
                 registry: Mapping[str, Category] | None = None) -> SourceMesh:
    """Load the metric mesh of one ACRONYM grasp file (``root`` defaults to the h5's grandparent)."""
    h5_path = Path(h5_path)
    registry = _registry(registry)
    root = Path(root) if root is not None else h5_path.parent.parent
    category = acronym_category(h5_path, registry)
    mesh_file, scale = read_acronym_object(h5_path)
    mesh_path = mesh_path_under(root, mesh_file, h5_path)
    mesh = read_mesh_file(mesh_path)
    mesh = trimesh.Trimesh(np.asarray(mesh.vertices, dtype=np.float64) * scale, np.asarray(mesh.faces), process=False)
    check_metric_size(mesh.extents, h5_path, scale)
    parts = h5_path.stem.split("_")
    model_id = parts[1] if len(parts) >= 3 else h5_path.stem
    up = resolve_up(category, f"{parts[0]}_{model_id}", up_overrides or {}, registry[category].up_axis, mesh,
                    registry[category].open_top)
    return SourceMesh(h5_path.stem, category, "acronym", model_id, mesh, up, mesh_path)


def iter_acronym(root: str | Path, categories: Sequence[str], limit: Mapping[str, int | None] | None = None,
                 up_overrides: Mapping[str, str] | None = None,
                 registry: Mapping[str, Category] | None = None) -> Iterator[SourceMesh]:
    """Yield ACRONYM meshes of ``categories`` (other categories' files are skipped), sorted."""
    root = Path(root)
    registry = _registry(registry)
    prefixes = by_acronym_prefix(registry)
    grasps = root / "grasps"
    if not grasps.is_dir():
        raise FuncGraspError(f"{grasps}: ACRONYM grasps folder not found (augment.root)")
    count = {c: 0 for c in categories}
    for h5 in sorted(grasps.glob("*.h5")):
        prefix = h5.name.split("_", 1)[0]
        category = prefixes.get(prefix)
        if category not in count:
            continue
        if limit is not None and limit.get(category) is not None and count[category] >= limit[category]:
            continue
        count[category] += 1
        yield load_acronym(h5, root, up_overrides, registry)


def iter_folder(category: str, spec: Category, limit: int | None = None, up_overrides: Mapping[str, str] | None = None,
                root: str | Path = ".") -> Iterator[SourceMesh]:
    """Yield the meshes of a registry ``mesh_folder`` (``*.obj|ply|stl|off|glb``, sorted by name),
    at most ``limit``; a missing or empty folder is a one-line ``FuncGraspError``."""
    folder = Path(root) / spec.mesh_folder if not Path(spec.mesh_folder).is_absolute() else Path(spec.mesh_folder)
    if not folder.is_dir():
        raise FuncGraspError(f"{folder}: mesh folder of category {category!r} not found (categories.{category}.mesh_folder)")
    files = sorted(p for p in folder.iterdir() if p.suffix.lower() in MESH_SUFFIXES and p.is_file())
    if not files:
        raise FuncGraspError(f"{folder}: no mesh files ({', '.join(MESH_SUFFIXES)}) for category {category!r}")
    for path in files[:limit]:
        key = f"{category}/{path.stem}"
        mesh = read_mesh_file(path)
        yield SourceMesh(key, category, "folder", path.stem, mesh, resolve_up(category, key, up_overrides or {}, spec.up_axis, mesh,
                                                                               spec.open_top), path)


def scale_to_size(mesh: trimesh.Trimesh, measure: str, size_range: Sequence[float], rng: np.random.Generator) -> tuple[trimesh.Trimesh, float]:
    """Scale a canonical (z-up) mesh uniformly to a real size drawn from ``size_range``.

    ``measure`` (the registry's ``size_measure``): ``height`` is the bbox z extent, ``diameter``
    the largest horizontal extent. Returns the scaled mesh (scaled about the origin) and the factor.
    """
    ext = mesh.extents
    current = max(ext[0], ext[1]) if measure == "diameter" else ext[2]
    target = float(rng.uniform(size_range[0], size_range[1]))
    factor = target / float(current)
    return trimesh.Trimesh(np.asarray(mesh.vertices) * factor, np.asarray(mesh.faces), process=False), factor
