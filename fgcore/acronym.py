"""ACRONYM grasp files (h5): read the labelled grasps, and write our own labels in the same format.

ACRONYM layout (Eppner et al. 2021): ``grasps/transforms`` (N, 4, 4) float64 gripper poses
``T_obj_gripper`` in the *scaled* object frame (metres, panda convention of ``fgcore.gripper``),
``grasps/qualities/flex/object_in_gripper`` (N,) 0/1 labels, ``gripper/type`` ("panda"),
``gripper/configuration`` ([0.04], the half opening), ``object/file`` (mesh path relative to the
dataset root), ``object/scale`` (mesh units -> metres), ``object/mass``, ``object/friction``,
``object/density``, ``object/volume``, ``object/com``, ``object/inertia``.

``write_acronym_h5`` writes the same keys so ACRONYM's own tools (``acronym_tools``) read our
labels; our verdicts go under ``grasps/qualities/flex/object_in_gripper`` (the key those tools
read) and also under ``grasps/qualities/funcgrasp/*`` with the failure reasons.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path, PurePosixPath

import h5py
import numpy as np
import trimesh

from fgcore.artifacts import atomic_path
from fgcore.errors import FuncGraspError

TRANSFORMS_KEY = "grasps/transforms"
SUCCESS_KEY = "grasps/qualities/flex/object_in_gripper"


@dataclass(frozen=True)
class AcronymGrasps:
    """The content of one ACRONYM h5 file.

    Attributes
    ----------
    transforms : (N, 4, 4) float64 ``T_obj_gripper`` in the scaled object frame (m).
    success : (N,) bool FleX ``object_in_gripper``.
    mesh_file : str, mesh path relative to the dataset root.
    scale : float, mesh units -> metres.
    mass, friction, density : float (nan where the file lacks them).
    """

    transforms: np.ndarray
    success: np.ndarray
    mesh_file: str
    scale: float
    mass: float = float("nan")
    friction: float = float("nan")
    density: float = float("nan")


def _get(h5, key: str, path: Path):
    if key not in h5:
        raise FuncGraspError(f"{path}: missing key {key!r} (not an ACRONYM grasp file?)")
    return h5[key][()]


def read_acronym(path: str | Path) -> AcronymGrasps:
    """Read an ACRONYM h5 file; a missing file or key is a one-line ``FuncGraspError``."""
    path = Path(path)
    if not path.is_file():
        raise FuncGraspError(f"{path}: ACRONYM grasp file not found")
    try:
        h5 = h5py.File(path, "r")
    except OSError:
        raise FuncGraspError(f"{path}: not a readable HDF5 file") from None
    with h5:
        T = np.asarray(_get(h5, TRANSFORMS_KEY, path), dtype=np.float64)
        ok = np.asarray(_get(h5, SUCCESS_KEY, path)).reshape(-1)
        mesh_file = _get(h5, "object/file", path)
        scale = float(np.asarray(_get(h5, "object/scale", path)).reshape(-1)[0])
        extra = {}
        for k in ("mass", "friction", "density"):
            extra[k] = float(np.asarray(h5[f"object/{k}"][()]).reshape(-1)[0]) if f"object/{k}" in h5 else float("nan")
    if T.ndim != 3 or T.shape[1:] != (4, 4):
        raise FuncGraspError(f"{path}: {TRANSFORMS_KEY} must be (N, 4, 4), got {T.shape}")
    if len(ok) != len(T):
        raise FuncGraspError(f"{path}: {SUCCESS_KEY} has {len(ok)} labels for {len(T)} grasps")
    if isinstance(mesh_file, bytes):
        mesh_file = mesh_file.decode()
    return AcronymGrasps(T, ok.astype(bool), str(mesh_file), scale, **extra)


MIN_EXTENT = 0.005
"""Smallest plausible object size (m, largest bounding-box side) after ``object/scale``."""
MAX_EXTENT = 3.0
"""Largest plausible object size (m): a graspable household object, not a building."""


def mesh_path_under(root: str | Path, mesh_file: str, h5_path: str | Path) -> Path:
    """``root / mesh_file`` for an h5's ``object/file``; an absolute path or one with ``..`` (it
    could leave the data root) is a one-line ``FuncGraspError``."""
    rel = PurePosixPath(str(mesh_file).replace("\\", "/"))
    if not str(mesh_file) or rel.is_absolute() or ".." in rel.parts or Path(str(mesh_file)).is_absolute():
        raise FuncGraspError(f"{h5_path}: object/file {mesh_file!r} must be a path inside the data root {root}")
    return Path(root) / rel


def check_metric_size(extents, h5_path: str | Path, scale: float) -> None:
    """Refuse an ``object/scale`` that makes the mesh (bounding-box ``extents``, m) implausible."""
    size = float(np.max(extents)) if len(extents) else 0.0
    if not (MIN_EXTENT <= size <= MAX_EXTENT):
        raise FuncGraspError(f"{h5_path}: object/scale {scale:g} makes the object {size:.3g} m across "
                             f"(expected {MIN_EXTENT}-{MAX_EXTENT} m)")


def load_acronym_grasps(h5_path: str | Path) -> tuple[np.ndarray, np.ndarray, str, float]:
    """(T (N, 4, 4), success (N,) bool, mesh_file, scale) of an ACRONYM h5 file."""
    g = read_acronym(h5_path)
    return g.transforms, g.success, g.mesh_file, g.scale


def load_acronym_mesh(h5_path: str | Path, root: str | Path | None = None):
    """The object mesh of an ACRONYM file, scaled to metres (``trimesh.Trimesh``).

    ``root`` is the dataset root the ``object/file`` path is relative to (default: the folder
    above ``grasps/``).
    """
    h5_path = Path(h5_path)
    g = read_acronym(h5_path)
    root = Path(root) if root is not None else h5_path.resolve().parent.parent
    mesh_path = mesh_path_under(root, g.mesh_file, h5_path)
    if not mesh_path.is_file():
        raise FuncGraspError(f"{h5_path}: object/file {g.mesh_file!r} not found under {root}")
    mesh = trimesh.load(mesh_path, force="mesh", process=True)
    mesh.apply_scale(g.scale)
    check_metric_size(mesh.extents, h5_path, g.scale)
    return mesh


def write_acronym_h5(
    path: str | Path,
    T_obj_gripper: np.ndarray,
    success: np.ndarray,
    *,
    mesh_file: str,
    scale: float = 1.0,
    mass: float | None = None,
    friction: float | None = None,
    density: float | None = None,
    volume: float | None = None,
    com: np.ndarray | None = None,
    inertia: np.ndarray | None = None,
    failure_reason: list[str | None] | None = None,
    widths: np.ndarray | None = None,
    gripper_type: str = "panda",
    half_opening: float = 0.04,
) -> None:
    """Write labelled grasps as an ACRONYM-format h5 file (atomically).

    Parameters
    ----------
    T_obj_gripper : (N, 4, 4) poses in the (scaled) object frame, metres.
    success : (N,) bool verdicts, stored as int64 0/1 under ``grasps/qualities/flex/object_in_gripper``.
    mesh_file : the mesh path to record under ``object/file``.
    failure_reason : optional (N,) strings ("" on success) under ``grasps/qualities/funcgrasp/failure_reason``.
    widths : optional (N,) start openings under ``grasps/qualities/funcgrasp/width``.
    gripper_type, half_opening : ``gripper/type`` and ``gripper/configuration`` (ACRONYM's Franka
        hand: "panda", [0.04]).
    """
    T = np.asarray(T_obj_gripper, dtype=np.float64).reshape(-1, 4, 4)
    ok = np.asarray(success).reshape(-1)
    if len(ok) != len(T):
        raise FuncGraspError(f"{path}: {len(ok)} labels for {len(T)} grasps")
    str_dt = h5py.string_dtype()
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w", track_order=True) as h5:  # no timestamps: byte-identical files
            h5.create_dataset(TRANSFORMS_KEY, data=T, track_times=False)
            h5.create_dataset(SUCCESS_KEY, data=ok.astype(np.int64), track_times=False)
            h5.create_dataset("gripper/type", data=gripper_type, dtype=str_dt, track_times=False)
            h5.create_dataset("gripper/configuration", data=np.array([float(half_opening)]), track_times=False)
            h5.create_dataset("object/file", data=mesh_file, dtype=str_dt, track_times=False)
            h5.create_dataset("object/scale", data=float(scale), track_times=False)
            for key, val in (("mass", mass), ("friction", friction), ("density", density), ("volume", volume)):
                if val is not None:
                    h5.create_dataset(f"object/{key}", data=float(val), track_times=False)
            if com is not None:
                h5.create_dataset("object/com", data=np.asarray(com, dtype=np.float64).reshape(3), track_times=False)
            if inertia is not None:
                h5.create_dataset("object/inertia", data=np.asarray(inertia, dtype=np.float64).reshape(3, 3), track_times=False)
            if failure_reason is not None:
                h5.create_dataset(
                    "grasps/qualities/funcgrasp/failure_reason",
                    data=[r or "" for r in failure_reason],
                    dtype=str_dt,
                    track_times=False,
                )
            if widths is not None:
                h5.create_dataset("grasps/qualities/funcgrasp/width", data=np.asarray(widths, dtype=np.float64).reshape(-1), track_times=False)
