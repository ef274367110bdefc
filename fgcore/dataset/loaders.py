"""Real-data sources: ShapeNetCore v2 and ACRONYM folders, read into metric source meshes.

- ShapeNetCore v2: ``<root>/<synset>/<model_id>/models/model_normalized.obj``, y up, normalised
  (unit bbox diagonal). ``SHAPENET_SYNSETS`` maps our categories to synsets. The loader scales
  each mesh to a real size drawn from the configured range (see ``scale_to_size``).
- ACRONYM: ``<root>/grasps/<Cat>_<id>_<scale>.h5`` with ``object/file`` (mesh path relative to
  ``root``) and ``object/scale`` (multiply the mesh vertices by it to get metres), meshes in
  ``<root>/meshes/<Cat>/<id>.obj`` in their ShapeNetSem orientation: mugs and bowls z up,
  bottles y up (``ACRONYM_UP``; override per category or per ``<Cat>_<id>``).

Every bad file (missing, unreadable, empty, not a mesh, non-finite vertices, missing h5 key,
unknown category) raises a one-line ``FuncGraspError`` naming the file or key.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Iterator, Mapping, Sequence

import numpy as np
import trimesh

from fgcore.acronym import check_metric_size, mesh_path_under
from fgcore.errors import FuncGraspError

SHAPENET_SYNSETS = {"mug": "03797390", "bowl": "02880940", "bottle": "02876657"}
"""ShapeNetCore v2 synset id per category."""
SHAPENET_UP = "y"
"""ShapeNetCore v2 meshes are y up."""
ACRONYM_CATEGORIES = {"Mug": "mug", "Bowl": "bowl", "Bottle": "bottle"}
"""ACRONYM file-name prefix -> our category."""
ACRONYM_UP = {"mug": "z", "bowl": "z", "bottle": "y"}
"""Up axis of the ACRONYM (ShapeNetSem) meshes per category (checked on the shared sample)."""


@dataclasses.dataclass
class SourceMesh:
    """A real mesh as found on disk, made metric but not yet canonical."""

    key: str
    """Stable object key: ``<synset>/<model_id>`` or the ACRONYM h5 stem."""
    category: str
    """Our category name."""
    source: str
    """"shapenet" or "acronym"."""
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


def resolve_up(category: str, object_key: str, overrides: Mapping[str, str], default: str) -> str:
    """Up axis for an object: override by object key, then by category, then ``default``."""
    return str(overrides.get(object_key, overrides.get(category, default)))


def iter_shapenet(root: str | Path, categories: Sequence[str], limit: Mapping[str, int] | None = None,
                  up_overrides: Mapping[str, str] | None = None) -> Iterator[SourceMesh]:
    """Yield ShapeNetCore v2 meshes of ``categories``, sorted by model id, at most ``limit[c]``.

    A missing root or synset folder raises a one-line ``FuncGraspError`` naming it.
    """
    root = Path(root)
    if not root.is_dir():
        raise FuncGraspError(f"{root}: ShapeNetCore folder not found (augment.root)")
    for category in categories:
        if category not in SHAPENET_SYNSETS:
            raise FuncGraspError(f"category: unknown ShapeNet category {category!r} (known: {', '.join(SHAPENET_SYNSETS)})")
        syn = root / SHAPENET_SYNSETS[category]
        if not syn.is_dir():
            raise FuncGraspError(f"{syn}: missing ShapeNet synset folder for {category}")
        models = sorted(p for p in syn.iterdir() if (p / "models" / "model_normalized.obj").is_file())
        if limit is not None:
            models = models[: limit[category]]
        for model in models:
            path = model / "models" / "model_normalized.obj"
            key = f"{syn.name}/{model.name}"
            up = resolve_up(category, key, up_overrides or {}, SHAPENET_UP)
            yield SourceMesh(key, category, "shapenet", model.name, read_mesh_file(path), up, path)


def acronym_category(h5_path: str | Path) -> str:
    """Our category from an ACRONYM file name ``<Cat>_<id>_<scale>.h5``; unknown -> error."""
    prefix = Path(h5_path).name.split("_", 1)[0]
    if prefix not in ACRONYM_CATEGORIES:
        raise FuncGraspError(f"{h5_path}: unknown category {prefix!r} (known: {', '.join(ACRONYM_CATEGORIES)})")
    return ACRONYM_CATEGORIES[prefix]


def read_acronym_object(h5_path: str | Path) -> tuple[str, float]:
    """(``object/file``, ``object/scale``) from an ACRONYM grasp file, with one-line errors."""
    import h5py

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
                 up_overrides: Mapping[str, str] | None = None) -> SourceMesh:
    """Load the metric mesh of one ACRONYM grasp file (``root`` defaults to the h5's grandparent)."""
    h5_path = Path(h5_path)
    root = Path(root) if root is not None else h5_path.parent.parent
    category = acronym_category(h5_path)
    mesh_file, scale = read_acronym_object(h5_path)
    mesh_path = mesh_path_under(root, mesh_file, h5_path)
    mesh = read_mesh_file(mesh_path)
    mesh = trimesh.Trimesh(np.asarray(mesh.vertices, dtype=np.float64) * scale, np.asarray(mesh.faces), process=False)
    check_metric_size(mesh.extents, h5_path, scale)
    parts = h5_path.stem.split("_")
    model_id = parts[1] if len(parts) >= 3 else h5_path.stem
    up = resolve_up(category, f"{parts[0]}_{model_id}", up_overrides or {}, ACRONYM_UP[category])
    return SourceMesh(h5_path.stem, category, "acronym", model_id, mesh, up, mesh_path)


def iter_acronym(root: str | Path, categories: Sequence[str], limit: Mapping[str, int] | None = None,
                 up_overrides: Mapping[str, str] | None = None) -> Iterator[SourceMesh]:
    """Yield ACRONYM meshes of ``categories`` (other categories' files are skipped), sorted."""
    root = Path(root)
    grasps = root / "grasps"
    if not grasps.is_dir():
        raise FuncGraspError(f"{grasps}: ACRONYM grasps folder not found (augment.root)")
    count = {c: 0 for c in categories}
    for h5 in sorted(grasps.glob("*.h5")):
        prefix = h5.name.split("_", 1)[0]
        category = ACRONYM_CATEGORIES.get(prefix)
        if category not in count:
            continue
        if limit is not None and count[category] >= limit[category]:
            continue
        count[category] += 1
        yield load_acronym(h5, root, up_overrides)


def scale_to_size(mesh: trimesh.Trimesh, category: str, size_range: Sequence[float], rng: np.random.Generator) -> tuple[trimesh.Trimesh, float]:
    """Scale a canonical (z-up) mesh uniformly to a real size drawn from ``size_range``.

    The size is the bbox height for mugs and bottles and the largest horizontal extent for
    bowls. Returns the scaled mesh (scaled about the origin) and the factor.
    """
    ext = mesh.extents
    current = max(ext[0], ext[1]) if category == "bowl" else ext[2]
    target = float(rng.uniform(size_range[0], size_range[1]))
    factor = target / float(current)
    return trimesh.Trimesh(np.asarray(mesh.vertices) * factor, np.asarray(mesh.faces), process=False), factor
