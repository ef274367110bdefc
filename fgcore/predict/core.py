"""``predict``: shape, transfer and the table check for one observed view -> ``PredictResult``."""

from __future__ import annotations

import dataclasses
import logging
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import pyarrow as pa
import trimesh

from fgcore import artifacts as fg_artifacts
from fgcore import grasps as fg_grasps
from fgcore.errors import FuncGraspError
from fgcore.lazy import lazy, loaded
from fgcore.predict.bundle import Bundle, Models, load_models
from fgcore.predict.frame import Observation, ObservedView, observe
from fgcore.predict.settings import Settings
from fgcore.sim import decompose, make_runner
from fgcore.transforms import table_plane

log = logging.getLogger(__name__)


# torch, open3d and the fgcore modules that import torch load on first use (fgcore.lazy), so that
# ``import fgcore.predict`` loads no torch. trimesh and pyarrow are imported above: ``fgcore.sim``
# (imported for the runner) loads both.
torch = lazy("torch")
geometry_field = lazy("fgcore.geometry.field")
nsgf_infer = lazy("fgcore.nsgf.infer")
pipeline = lazy("fgcore.transfer.pipeline")


@dataclass
class PredictResult:
    """Grasps for one observation.

    grasps : ``grasps/v1`` table ranked (rank 0 = best: the verified top grasps, then by
        confidence, the re-aimed grasps after the network's own), ``T_obj_gripper`` in the
        estimated metric canonical frame, ``T_cam_gripper`` in the camera frame.
    T_world_gripper : (N, 4, 4) the same grasps in the world (table) frame.
    observed : the ObservedView (View, mask and world sources).
    field : the ShapeField; mesh : completed trimesh (estimated canonical frame).
    T_cam_obj : (4, 4) estimated pose; scale : estimated bbox diagonal (m).
    centres : (S, 3) target primitive centres (canonical frame, NaN rows for missing labels).
    timings : {step: seconds}; stats : counts of the transfer and inference steps.
    """

    grasps: Any
    T_world_gripper: np.ndarray
    observed: ObservedView
    field: Any
    mesh: Any
    T_cam_obj: np.ndarray
    scale: float
    centres: np.ndarray
    timings: dict
    stats: dict
    category: str

    @property
    def n_grasps(self) -> int:
        return int(self.grasps.num_rows)

    def poses(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(T_obj_gripper (N,4,4), T_cam_gripper (N,4,4), width (N,)) in rank order."""
        T, w = fg_grasps.poses_and_widths(self.grasps)
        return T, fg_artifacts.arrow_to_poses(self.grasps.column("T_cam_gripper")), w


CLEAN_RETRY_FACTORS = (2.0, 1.5, 3.0)
"""When the decimation to its face budget is not clean, ``decimate`` tries these multiples of it, in order."""


def decimate(mesh, max_faces: int):
    """Quadric decimation (open3d) of a trimesh to about ``max_faces`` faces, same frame, metres.

    The first of ``max_faces`` and ``CLEAN_RETRY_FACTORS`` x ``max_faces`` faces (below the mesh's
    own count) whose result is clean (``fgcore.sim.decompose.is_clean``) is returned; when none is, the decimation
    to ``max_faces`` as it is (the input when that is unusable). The simulator filter's CoACD runs
    on this mesh: a self-intersecting one costs it its manifold pre-processing, 10-12 s instead of
    1-3 s (4 of the 44 real objects' completed meshes fold at 4,000 faces; each decimated clean at
    one of the multiples; docs/predict.md)."""
    m = decompose.as_open3d(mesh)
    first = _tidy_decimation(m, max_faces, mesh)
    if first is not mesh and decompose.is_clean(first):
        return first
    for factor in CLEAN_RETRY_FACTORS:  # decimated one at a time: the first clean one ends the search
        n = int(round(factor * max_faces))
        out = _tidy_decimation(m, n, mesh) if n < len(mesh.faces) else mesh
        if out is not mesh and decompose.is_clean(out):
            return out
    return first


def _tidy_decimation(m, n: int, mesh):
    """open3d's quadric decimation of ``m`` (``mesh`` as an open3d mesh) to ``n`` faces, degenerate
    triangles and unused vertices removed, as a trimesh; ``mesh`` itself when that is unusable."""
    d = m.simplify_quadric_decimation(target_number_of_triangles=int(n))
    d.remove_degenerate_triangles()
    d.remove_unreferenced_vertices()
    out = trimesh.Trimesh(np.asarray(d.vertices), np.asarray(d.triangles), process=True)
    return mesh if len(out.faces) < 4 or out.area <= 0 else out


def below_table(T_world_gripper: np.ndarray, width: np.ndarray, clearance: float, infer_cfg) -> np.ndarray:
    """(N,) bool: the gripper box model (pre-grasp opening) of (N, 4, 4) world poses dips below
    the table plane z = ``clearance`` of the world frame."""
    if len(T_world_gripper) == 0:
        return np.zeros(0, bool)
    cfg = dataclasses.replace(infer_cfg, table_clearance=float(clearance))
    never = lambda q: torch.zeros(len(q))  # noqa: E731 - only the table is tested here
    _, hit_tab = nsgf_infer.gripper_collisions(T_world_gripper, width, never, 0.0, cfg, bounds=np.zeros((2, 3)))
    return hit_tab


def _rerank(table, keep: np.ndarray, T_cam: np.ndarray):
    """Keep rows ``keep`` of a ranked grasps table (order kept), renumber ids and ranks, fill T_cam_gripper."""
    idx = np.flatnonzero(keep)
    t = fg_grasps.keep_ranked(table, keep)
    col = fg_artifacts.poses_to_arrow(T_cam[idx]) if len(idx) else pa.nulls(0, t.schema.field("T_cam_gripper").type)
    return t.set_column(t.schema.get_field_index("T_cam_gripper"), t.schema.field("T_cam_gripper"), col)


def _empty_transfer(reason: str):
    """A TargetResult with no grasps and the reason (transfer could not fine-tune on this frame)."""
    stats = {"transfer_error": reason, **{k: 0.0 for k in ("s_primitives", "s_transfer", "s_sim_filter", "s_finetune", "s_infer", "s_verify")}}
    return pipeline.TargetResult(fg_grasps.make_grasps_table(np.zeros((0, 4, 4)), np.zeros(0), origin="funcgrasp"), None, stats)


def _shape(view, models: Models, settings: Settings, timings: dict[str, float]):
    """(ShapeField, completed mesh in the estimated metric canonical frame, faces before
    decimation) of ``view``; adds ``pose_and_completion`` and ``mesh`` seconds to ``timings``."""
    loaded(geometry_field)  # imported before the clock starts, as before
    t = time.perf_counter()
    sf = geometry_field.ShapeField.from_view(view, models.pose, models.completion, n_points=models.pose_n_points,
                              min_points=settings.predict.min_points, res=models.resolution, trunc_voxels=models.trunc_voxels)
    timings["pose_and_completion"] = time.perf_counter() - t
    t = time.perf_counter()
    g = settings.geometry
    mesh = sf.mesh(g.mise_base_resolution, g.mise_steps, g.threshold)
    if len(mesh.faces) == 0:
        raise FuncGraspError(f"view {view.view_id}: the completed shape is empty (no occupancy >= {g.threshold}); is the category right?")
    assert isinstance(mesh, trimesh.Trimesh)
    n_faces_full = len(mesh.faces)
    if settings.predict.mesh_faces and len(mesh.faces) > settings.predict.mesh_faces:
        mesh = decimate(mesh, settings.predict.mesh_faces)
    timings["mesh"] = time.perf_counter() - t
    return sf, mesh, n_faces_full


def _table_check(grasps, sf, view, settings: Settings, tcfg):
    """Drop grasps below the observed table -> (re-ranked table, T_world_gripper (N, 4, 4) of all
    transferred grasps, keep (N,) bool)."""
    T_obj, w = fg_grasps.poses_and_widths(grasps)
    T_cam = sf.T_cam_obj @ T_obj if len(T_obj) else np.zeros((0, 4, 4))
    T_world = view.T_world_cam @ T_cam if len(T_obj) else np.zeros((0, 4, 4))
    keep = np.ones(len(T_obj), bool)
    if settings.predict.check_table:
        keep &= ~below_table(T_world, w, settings.predict.table_clearance, pipeline.infer_config(tcfg))
    return _rerank(grasps, keep, T_cam), T_world, keep


def predict(obs: Observation | ObservedView, category: str, bundle: Bundle, settings: Settings,
            rng: np.random.Generator, *, runner=None, progress: bool = False) -> PredictResult:
    """Grasps for one observation of an unseen ``category`` object (see the module docstring).

    Parameters
    ----------
    obs : where the frame comes from (``Observation``) or an already loaded ``ObservedView``.
    category : a name of ``settings.base.registry`` (its trained artifacts must be in ``bundle``).
    bundle : the trained artifacts.
    settings : ``load_settings(params)``.
    rng : seeded generator for surface sampling, transfer and fine-tuning.
    runner : the simulator's TrialRunner (default ``make_runner(base.threads)``: local unless ``$FUNCGRASP_RUNNER=ray``).

    Returns
    -------
    PredictResult with per-step timings (s) in ``timings``.
    """
    for module in (torch, pipeline):
        loaded(module)  # imported before the clock starts, as before
    settings.base.category(category)  # an unknown name is a one-line error naming the registry
    timings: dict[str, float] = {}
    t_all = time.perf_counter()
    bundle.require(category)  # cheap checks first: missing artifacts, then the observation
    t = time.perf_counter()
    ov = obs if isinstance(obs, ObservedView) else observe(obs, settings.predict, seed=settings.base.seed)
    timings["observation"] = time.perf_counter() - t
    t = time.perf_counter()
    models, hit = load_models(bundle, category, settings)
    timings["load_models"] = time.perf_counter() - t
    if not hit:  # first call in this process: networks loaded and the source prepared
        timings["prepare_source"] = models.seconds["s_prepare_source"]
        timings["load_models"] -= models.seconds["s_prepare_source"]
    view = ov.view
    torch.set_num_threads(settings.base.threads)
    torch.set_grad_enabled(True)

    sf, mesh, n_faces_full = _shape(view, models, settings, timings)

    tcfg = dataclasses.replace(settings.transfer, baselines=False)
    t = time.perf_counter()
    centres = pipeline.primitive_centres_of(models.segmentation, mesh, tcfg.primitive_points, rng)
    t_primitives = time.perf_counter() - t
    runner = runner or make_runner(settings.base.threads)
    t_transfer = time.perf_counter()
    try:
        res = pipeline.transfer_target(models.source, mesh, sf, models.segmentation, tcfg, settings.sim, runner, rng,
                                       object_id=view.object_id or "observation", progress=progress, centres_tgt=centres,
                                       table=table_plane(view.T_world_cam @ sf.T_cam_obj),
                                       observed=pipeline.observed_in(view, sf.T_cam_obj))
    except FuncGraspError as exc:
        if "transferred grasps" not in str(exc):
            raise
        # the simulator kept grasps whose contacts do not lie on the completed mesh, so there is
        # nothing to fine-tune on: no grasps for this frame (reported, outputs still written)
        log.warning("no grasps: %s", exc)
        res = _empty_transfer(str(exc))
    for k in ("s_primitives", "s_transfer", "s_sim_filter", "s_finetune", "s_infer", "s_verify"):
        timings[k[2:]] = float(res.stats[k])
    timings["primitives"] = t_primitives
    if "transfer_error" in res.stats:
        timings["failed_transfer"] = time.perf_counter() - t_transfer

    t = time.perf_counter()
    table, T_world, keep = _table_check(res.funcgrasp, sf, view, settings, tcfg)
    timings["table_check"] = time.perf_counter() - t
    stats = {k: v for k, v in res.stats.items() if not k.startswith("s_")}
    stats["n_mesh_faces_mise"] = int(n_faces_full)
    stats["n_mesh_faces"] = int(len(mesh.faces))
    stats["n_below_table"] = int((~keep).sum())
    stats["n_grasps"] = int(keep.sum())
    timings["total"] = time.perf_counter() - t_all
    return PredictResult(table, T_world[keep], ov, sf, mesh, sf.T_cam_obj, sf.scale, centres, timings, stats, category)


