"""The ``annotate_source`` stage: one source object per category and its grasp labels.

Two modes (``AnnotateSourceConfig.mode``):

- ``procedural`` (embedded default): the first train object of the category in
  ``artifacts/augment/objects.parquet`` (already canonical), labelled by our antipodal sampler
  and the simulator;
- ``acronym`` (paper profile): an ACRONYM h5 file and its mesh, canonicalised with
  ``fgcore.dataset.canonical.canonicalize`` (explicit up axis; the mug handle to +x), with the
  FleX labels (``labels: flex``) or our simulator's (``labels: sim``).

Writes ``source_grasps.parquet`` (grasps/v1, canonical frame), ``source.h5`` (ACRONYM format),
``mesh.ply``, ``metrics.json``, ``grasps.png`` and ``grasps.mcap`` into ``<out>/<category>``.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fgcore import gripper
from fgcore.acronym import load_acronym_mesh, read_acronym, write_acronym_h5
from fgcore.artifacts import SIDECARS, atomic_dir, write_json
from fgcore.config import BaseConfig, check, rng
from fgcore.dataset.canonical import canonicalize_as
from fgcore.dataset.objects import accepted, load_mesh, read_objects
from fgcore.errors import FuncGraspError
from fgcore.grasps import make_grasps_table, write_grasps
from fgcore.labelling.antipodal import AntipodalConfig, label_mesh
from fgcore.labelling.width import contact_widths
from fgcore.lazy import lazy
from fgcore.sim import make_runner, run_trials
from fgcore.sim.config import SimConfig
from fgcore.viz.scene import SceneWriter
from fgcore.viz.wire import success_colors

log = logging.getLogger(__name__)

plots = lazy("fgcore.viz.plots")


@dataclass(frozen=True)
class AnnotateSourceConfig:
    """params.yaml ``annotate_source``."""

    mode: str = "procedural"
    """"procedural" (first train object of artifacts/augment, our labeller) or "acronym" (the
    registry's ``acronym_source`` h5 of the category, in its ``up_axis``, handle to +x where
    ``front: handle``)."""
    n_grasps: int = 1500
    """Antipodal candidates labelled per source object (procedural mode)."""
    labels: str = "flex"
    """acronym mode: "flex" keeps ACRONYM's labels, "sim" re-labels with our simulator."""
    antipodal: AntipodalConfig = AntipodalConfig()
    """Antipodal sampler settings."""
    open_start: bool = True
    """procedural mode: label with the hand fully open at the start (as ACRONYM, the calibration,
    the transfer filter and ``evaluate.open_start``); False: at the contact distance + margin."""
    processes: int = 2
    """Simulator worker processes."""
    plot_grasps: int = 80
    """Grasps drawn in grasps.png."""
    scene_grasps: int = 500
    """Grasps written to grasps.mcap."""

    def validate(self) -> None:
        check(self.mode in ("procedural", "acronym"), "mode", "must be 'procedural' or 'acronym'")
        check(self.labels in ("flex", "sim"), "labels", "must be 'flex' or 'sim'")
        check(self.n_grasps >= 1, "n_grasps", "must be >= 1")
        check(self.processes >= 1, "processes", "must be >= 1")
        check(self.plot_grasps >= 0 and self.scene_grasps >= 0, "plot_grasps", "must be >= 0")


@dataclass
class SourceLabels:
    """One source object and its labelled grasps (canonical frame)."""

    object_id: str
    mesh: object
    T_obj_gripper: np.ndarray
    widths: np.ndarray
    success: np.ndarray
    reasons: list
    origin: str
    info: dict


def _procedural(category: str, base: BaseConfig, cfg: AnnotateSourceConfig, sim: SimConfig, objects: Path) -> SourceLabels:
    table = read_objects(objects)
    rows = accepted(table, category, split="train")
    if not rows:
        raise FuncGraspError(f"{objects}: no accepted train object of category {category!r}")
    row = rows[0]
    mesh = load_mesh(row, root=".")  # mesh_path is relative to the repository root (the cwd of dvc)
    T, w, res, stats = label_mesh(mesh, cfg.n_grasps, rng(base, "annotate_source", category), sim,
                                  make_runner(cfg.processes), cfg.antipodal, open_start=cfg.open_start)
    return SourceLabels(row["object_id"], mesh, T, w, np.array([r.success for r in res]), [r.reason for r in res],
                        "antipodal_sim", {"source_file": str(objects), **stats})


def _acronym(category: str, base: BaseConfig, cfg: AnnotateSourceConfig, sim: SimConfig) -> SourceLabels:
    spec = base.category(category)
    if not spec.acronym_source:
        raise FuncGraspError(f"categories.{category}.acronym_source: no ACRONYM source file for category {category!r}")
    path = Path(spec.acronym_source)
    g = read_acronym(path)
    mesh_src = load_acronym_mesh(path)
    mesh, T_canon_src, up, front = canonicalize_as(mesh_src, spec)
    T = np.einsum("ij,njk->nik", T_canon_src, g.transforms)
    w = contact_widths(mesh, T)
    if cfg.labels == "flex":
        ok = g.success.copy()
        reasons = ["success" if s else "flex_failure" for s in ok]
        origin = "acronym_flex"
    else:
        res = run_trials(mesh, T, None, sim, make_runner(cfg.processes))
        ok, reasons, origin = np.array([r.success for r in res]), [r.reason for r in res], "acronym_sim"
    oid = path.stem.split("_")[0] + "_" + path.stem.split("_")[1]
    return SourceLabels(oid, mesh, T, w, ok, reasons, origin, {"source_file": str(path), "up_axis": up, "front_axis": front})


def annotate_source(category: str, base: BaseConfig, cfg: AnnotateSourceConfig, sim: SimConfig,
                    objects: str | Path = "artifacts/augment/objects.parquet") -> SourceLabels:
    """Pick the category's source object and label its grasps (see module docstring)."""
    t0 = time.perf_counter()
    out = _procedural(category, base, cfg, sim, Path(objects)) if cfg.mode == "procedural" else _acronym(category, base, cfg, sim)
    log.info("%s: %d grasps labelled in %.1f s (%s)", category, len(out.success), time.perf_counter() - t0, out.origin)
    return out


def write_source(labels: SourceLabels, category: str, out_dir: str | Path, cfg: AnnotateSourceConfig, sim: SimConfig) -> Path:
    """Write the stage's artifacts for one category into ``out_dir`` (replaced atomically)."""
    L = labels
    n = len(L.T_obj_gripper)
    volume = float(abs(L.mesh.volume)) if L.mesh.is_watertight else float(L.mesh.convex_hull.volume)
    mass = max(sim.min_mass, volume * sim.density)  # as the simulator's (fgcore.sim.runner.object_spec)
    com = np.asarray(L.mesh.center_mass if L.mesh.is_watertight else L.mesh.bounds.mean(axis=0), dtype=np.float64)
    with atomic_dir(out_dir, SIDECARS) as tmp:
        table = make_grasps_table(
            L.T_obj_gripper, L.widths, object_id=L.object_id, origin=L.origin, success=L.success.tolist(),
            failure_reason=[None if s else r for s, r in zip(L.success, L.reasons)],
        )
        write_grasps(table, tmp / "source_grasps.parquet")
        L.mesh.export(tmp / "mesh.ply", encoding="binary")
        write_acronym_h5(
            tmp / "source.h5", L.T_obj_gripper, L.success, mesh_file="mesh.ply", scale=1.0, mass=mass,
            friction=sim.friction, density=sim.density, volume=volume, com=com, failure_reason=[None if s else r for s, r in zip(L.success, L.reasons)],
            widths=L.widths, gripper_type=gripper.h5_type(sim.gripper), half_opening=0.5 * sim.gripper.max_width,
        )
        metrics = {
            "category": category,
            "object_id": L.object_id,
            "mode": cfg.mode,
            "origin": L.origin,
            "n_grasps": n,
            "n_success": int(L.success.sum()),
            "success_rate": float(L.success.mean()) if n else float("nan"),
            "reasons": dict(sorted(Counter(L.reasons).items())),
            "mass_kg": mass,
            **{k: v for k, v in L.info.items() if k.startswith("n_")},
        }
        write_json(metrics, tmp / "metrics.json")
        idx = _spread(n, cfg.plot_grasps)
        plots.save_mesh_grasps(tmp / "grasps.png", L.mesh, L.T_obj_gripper[idx], L.widths[idx], L.success[idx],
                               title=f"{category} {L.object_id}: {int(L.success.sum())}/{n} succeed (green)")
        idx = _spread(n, cfg.scene_grasps)
        with SceneWriter(tmp / "grasps.mcap", metadata={"category": category, "object_id": L.object_id}) as scene:
            scene.mesh("/scene/object", "object", L.mesh.vertices, L.mesh.faces, frame_id="object")
            scene.grippers("/scene/grasps", "grasps", L.T_obj_gripper[idx], L.widths[idx],
                           colors=success_colors(L.success[idx], len(idx)), frame_id="object", per_grasp=False)
    return Path(out_dir)


def _spread(n: int, k: int) -> np.ndarray:
    """Up to ``k`` indices spread evenly over ``range(n)``."""
    if n <= k:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, k).astype(int))


def config_dict(cfg: AnnotateSourceConfig) -> dict:
    """The config as a plain dict (for logs)."""
    return dataclasses.asdict(cfg)
