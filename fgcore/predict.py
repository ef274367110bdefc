"""``funcgrasp predict``: dense grasps for a user's own depth frame or MCAP recording.

The observation is either files (a depth image: 16-bit PNG in mm or float ``.npy`` in m, an
intrinsics JSON, an optional mask PNG, an optional ``T_world_cam`` as JSON 4x4 or ``.npy``) or one
view of an MCAP camera recording (``fgcore.views.read_views``: topic prefix or explicit topics,
world frame name, view index or log time). Then:

1. **observation** -> a ``fgcore.views.View``: without a mask the object is segmented from the
   table (``fgcore.observation.segment_object``: RANSAC plane + DBSCAN); without ``T_world_cam``
   the world frame is the fitted table (``table_frame``: z up the plane normal, origin on the
   plane below the object);
2. **shape**: ``ShapeField.from_view`` with the category's trained pose and completion networks
   -> the completed mesh (MISE) in the *estimated* metric canonical object frame;
3. **transfer**: ``fgcore.transfer.pipeline.transfer_target`` from the category's source NSGF
   (prepared once per process and cached): primitive correspondences, simulator filtering on the
   completed mesh, fine-tuning, dense inference;
4. **table check**: grasps whose gripper box model goes below the observed table (world z = 0)
   are dropped, the rest re-ranked by confidence;
5. outputs: ``grasps/v1`` with ``T_obj_gripper`` (estimated canonical frame) and
   ``T_cam_gripper`` (OpenCV camera frame), plus ``T_world_gripper = T_world_cam @ T_cam_gripper``
   as an (N, 4, 4) array in ``PredictResult``.

Frames: ``T_a_b`` maps points in b into a; camera frame OpenCV (x right, y down, z forward).
Trained artifacts come from ``artifacts/`` or a bundle folder with the same layout
(``Bundle``); a missing one is a one-line error naming the file and its ``dvc repro`` target.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fgcore.config import check
from fgcore.errors import FuncGraspError
from fgcore.observation import SegmentConfig

log = logging.getLogger(__name__)


# --------------------------------------------------------------------------------------------
# Config
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PredictConfig:
    """Settings of ``predict`` that are not the transfer/sim/infer_geometry sections' own.

    Loaded from an optional ``predict`` section of params.yaml (``load_predict_config``).
    """

    segment: SegmentConfig = field(default_factory=SegmentConfig)
    """Table-top segmentation and the minimum mask size (``segment.min_mask_pixels``)."""
    min_points: int = 50
    """Fewest valid depth points inside the mask given to the pose estimator."""
    table_clearance: float = 0.0
    """Grasps whose gripper box model comes closer than this to the observed table are dropped (m)."""
    check_table: bool = True
    """Drop grasps that go below the observed table plane (world z = 0)."""
    mesh_faces: int = 4000
    """The completed mesh (MISE, ~30k faces) is decimated to at most this many faces (open3d
    quadric decimation) before transfer: the simulator's convex decomposition of a new mesh each
    frame dominates the time otherwise. 0 keeps the full mesh."""
    scene_grasps: int = 300
    """Grippers drawn in scene.mcap (evenly spread over the ranking; the best 10 also one by one)."""
    figure_grasps: int = 10
    """Best grasps drawn in best.png."""
    max_cloud_points: int = 60000
    """Scene points (the whole depth image) written to scene.mcap, evenly subsampled."""

    def validate(self) -> None:
        check(self.min_points >= 1, "min_points", "must be >= 1")
        check(self.table_clearance >= 0, "table_clearance", "must be >= 0")
        check(self.mesh_faces == 0 or self.mesh_faces >= 100, "mesh_faces", "must be 0 (no decimation) or >= 100")
        check(self.scene_grasps >= 1, "scene_grasps", "must be >= 1")
        check(self.figure_grasps >= 1, "figure_grasps", "must be >= 1")
        check(self.max_cloud_points >= 1, "max_cloud_points", "must be >= 1")
        check(self.segment.min_mask_pixels >= 1, "segment.min_mask_pixels", "must be >= 1")


@dataclass(frozen=True)
class Settings:
    """Everything ``predict`` reads from a params file: base, predict, transfer, sim, infer_geometry."""

    base: Any
    predict: PredictConfig
    transfer: Any
    sim: Any
    geometry: Any


def load_settings(params: str | Path | None) -> Settings:
    """Typed settings from a params.yaml (sections ``base``, ``predict``, ``transfer``, ``sim``,
    ``infer_geometry``; every missing section takes its defaults). ``None``: all defaults."""
    from fgcore.config import from_dict, load_base, load_params
    from fgcore.geometry.config import InferGeometryConfig
    from fgcore.sim.config import SimConfig
    from fgcore.transfer.pipeline import TransferConfig

    data = load_params(params) if params is not None else {}
    return Settings(
        base=load_base(data),
        predict=from_dict(PredictConfig, data.get("predict"), "predict"),
        transfer=from_dict(TransferConfig, data.get("transfer"), "transfer"),
        sim=from_dict(SimConfig, data.get("sim"), "sim"),
        geometry=from_dict(InferGeometryConfig, data.get("infer_geometry"), "infer_geometry"),
    )


# --------------------------------------------------------------------------------------------
# Observation -> View
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Observation:
    """Where the frame comes from: files (``depth`` + ``intrinsics``) or an MCAP recording (``mcap``).

    Files: ``depth`` .png (uint16 mm) or .npy (float m); ``intrinsics`` JSON {fx, fy, cx, cy,
    width, height}; optional ``mask`` PNG (non-zero = object); optional ``T_world_cam`` JSON
    (a 4x4 nested list, or ``{"T_world_cam": ...}``) or .npy (4, 4).
    Recording: ``topic_prefix`` (or explicit ``depth_topic`` / ``mask_topic`` /
    ``calibration_topic``), ``frame`` = the world frame T_world_cam maps into, and the view by
    ``view_index`` (position among its depth frames) or ``log_time_ns`` (exact log time).
    ``mask`` and ``T_world_cam`` files also override the recording's.
    """

    depth: Path | None = None
    intrinsics: Path | None = None
    mask: Path | None = None
    T_world_cam: Path | None = None
    mcap: Path | None = None
    topic_prefix: str = "/camera"
    frame: str = "world"
    view_index: int = 0
    log_time_ns: int | None = None
    depth_topic: str | None = None
    mask_topic: str | None = None
    calibration_topic: str | None = None


@dataclass
class ObservedView:
    """The observation as a View plus how its mask and world frame were obtained.

    view : the View (mask set; ``T_world_cam`` maps the OpenCV camera into a world with the table
    at z = 0, z up). mask_source : "given" | "recording" | "segmented". world_source : "given" |
    "recording" | "table_plane". table_plane : (normal (3,), d) in the camera frame, or None.
    """

    view: Any
    mask_source: str
    world_source: str
    table_plane: tuple[np.ndarray, float] | None = None


def load_T_world_cam(path: str | Path) -> np.ndarray:
    """Read a rigid (4, 4) ``T_world_cam`` from JSON (nested list / 16 numbers / {"T_world_cam": ...}) or .npy."""
    from fgcore.transforms import is_rigid

    path = Path(path)
    if not path.is_file():
        raise FuncGraspError(f"{path}: T_world_cam file not found")
    try:
        if path.suffix.lower() == ".npy":
            T = np.load(path, allow_pickle=False)
        else:
            data = json.loads(path.read_text())
            if isinstance(data, dict):
                if "T_world_cam" not in data:
                    raise FuncGraspError(f"{path}: expected a 4x4 list or an object with key 'T_world_cam'")
                data = data["T_world_cam"]
            T = np.asarray(data, dtype=np.float64)
    except FuncGraspError:
        raise
    except Exception:
        raise FuncGraspError(f"{path}: not a readable 4x4 matrix (JSON or .npy)") from None
    T = np.asarray(T, dtype=np.float64)
    if T.size != 16:
        raise FuncGraspError(f"{path}: T_world_cam must be 4x4, got shape {T.shape}")
    T = T.reshape(4, 4)
    if not bool(is_rigid(T, atol=1e-3)):
        raise FuncGraspError(f"{path}: T_world_cam is not a rigid transform (orthonormal rotation, last row 0 0 0 1)")
    return T


def _pick_view(obs: Observation):
    """The chosen View of the recording (by index or log time) with a one-line error otherwise."""
    from fgcore.views import read_views

    it = read_views(obs.mcap, obs.topic_prefix, world_frame=obs.frame, depth_topic=obs.depth_topic,
                    mask_topic=obs.mask_topic, calibration_topic=obs.calibration_topic)
    n = 0
    for k, v in enumerate(it):
        n = k + 1
        if (obs.log_time_ns is not None and v.log_time_ns == obs.log_time_ns) or (obs.log_time_ns is None and k == obs.view_index):
            it.close()
            return v
    what = f"log time {obs.log_time_ns} ns" if obs.log_time_ns is not None else f"view index {obs.view_index}"
    raise FuncGraspError(f"{obs.mcap}: no view at {what} (the recording has {n} view(s))")


def _check_mask(mask: np.ndarray, depth: np.ndarray, cfg: PredictConfig, where: str) -> None:
    n = int(mask.sum())
    if n == 0:
        raise FuncGraspError(f"{where}: the object mask is empty")
    if n < cfg.segment.min_mask_pixels:
        raise FuncGraspError(f"{where}: the object mask has {n} pixels, fewer than the minimum {cfg.segment.min_mask_pixels} (predict.segment.min_mask_pixels)")
    valid = int((mask & (depth > 0)).sum())
    if valid < cfg.min_points:
        raise FuncGraspError(f"{where}: only {valid} mask pixels have a depth return, need >= {cfg.min_points} (predict.min_points)")


def observe(obs: Observation, cfg: PredictConfig, seed: int = 0) -> ObservedView:
    """Load the observation into a View with a mask and a table world frame.

    Raises a one-line ``FuncGraspError`` for: no or two observation sources, missing files, depth
    without valid pixels, intrinsics or mask of another size, an empty or too small mask, no
    object on the table, a non-rigid ``T_world_cam``, a view index / log time not in the recording.
    """
    from fgcore import observation as ob
    from fgcore.views import View

    if obs.mcap is not None and obs.depth is not None:
        raise FuncGraspError("observation: give either --depth (with --intrinsics) or --mcap, not both")
    if obs.mcap is None and obs.depth is None:
        raise FuncGraspError("observation: give --depth with --intrinsics, or --mcap")
    if obs.mcap is not None:
        v = _pick_view(obs)
        depth, K, frame_id = np.where(np.isfinite(v.depth) & (v.depth > 0), v.depth, 0).astype(np.float32), v.K, v.frame_id
        where = f"{obs.mcap} view {v.view_id}"
        if not (depth > 0).any():
            raise FuncGraspError(f"{where}: depth has no valid pixel (all zero or NaN)")
        mask, mask_source = (v.mask, "recording") if v.mask is not None else (None, None)
        has_tf = not np.array_equal(v.T_world_cam, np.eye(4))  # read_views gives identity without a /tf chain
        T_wc, world_source = (v.T_world_cam, "recording") if has_tf else (None, None)
        view_id, log_time, object_id = v.view_id, v.log_time_ns, v.object_id
    else:
        if obs.intrinsics is None:
            raise FuncGraspError(f"{obs.depth}: --intrinsics is required with --depth")
        depth = ob.load_depth(obs.depth)
        intr = ob.load_intrinsics(obs.intrinsics)
        ob.check_intrinsics(depth, intr, str(obs.intrinsics))
        K, frame_id, where = intr.K, "camera", str(obs.depth)
        mask = mask_source = T_wc = world_source = None
        view_id, log_time, object_id = Path(obs.depth).stem, 0, None
    if obs.mask is not None:
        mask, mask_source = ob.load_mask(obs.mask, depth.shape), "given"
        where = str(obs.mask)
    if obs.T_world_cam is not None:
        T_wc, world_source = load_T_world_cam(obs.T_world_cam), "given"
    plane = None
    if mask is None:
        mask, n, d = ob.segment_object(depth, K, cfg.segment, seed)
        mask_source, plane = "segmented", (n, d)
        where = f"{where} (segmented mask)"
    _check_mask(np.asarray(mask, bool), depth, cfg, where)
    if T_wc is None:
        if plane is None:  # a mask without a world frame: fit the table to the pixels outside it
            pts, _ = ob.back_project(depth, K, ~np.asarray(mask, bool))
            plane = ob.fit_table_plane(pts, cfg.segment, seed)
        obj_pts, _ = ob.back_project(depth, K, np.asarray(mask, bool))
        T_wc, world_source = ob.table_frame(plane[0], plane[1], obj_pts), "table_plane"
    view = View(view_id=view_id, depth=depth, K=K, T_world_cam=T_wc, mask=mask, object_id=object_id,
                log_time_ns=int(log_time), frame_id=frame_id or "camera")
    return ObservedView(view, mask_source, world_source, plane)


# --------------------------------------------------------------------------------------------
# Trained artifacts
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Bundle:
    """A folder of trained artifacts in the ``artifacts/`` layout (the default is ``artifacts``)."""

    root: Path = Path("artifacts")

    def files(self, category: str) -> dict[str, tuple[Path, str]]:
        """{name: (path, dvc target that makes it)} of everything predict needs for ``category``."""
        r, c = Path(self.root), category
        return {
            "pose": (r / "train_pose" / c / "model.pt", f"train_pose@{c}"),
            "completion": (r / "train_completion" / c / "model.pt", f"train_completion@{c}"),
            "segmentation": (r / "train_segmentation" / c / "model.pt", f"train_segmentation@{c}"),
            "nsgf": (r / "fit_source" / c / "nsgf.pt", f"fit_source@{c}"),
            "source_field": (r / "fit_source" / c / "field.npz", f"fit_source@{c}"),
            "source_mesh": (r / "annotate_source" / c / "mesh.ply", f"annotate_source@{c}"),
            "source_grasps": (r / "annotate_source" / c / "source_grasps.parquet", f"annotate_source@{c}"),
        }

    def require(self, category: str) -> dict[str, Path]:
        """The files of ``category``, or a one-line error naming the first missing one and its target."""
        out = {}
        for name, (path, target) in self.files(category).items():
            if not path.is_file():
                raise FuncGraspError(f"{path}: missing trained artifact; run `dvc repro {target}` (or pass --bundle)")
            out[name] = path
        return out


@dataclass
class Models:
    """The loaded networks and prepared source of one category (cached per process)."""

    pose: Any
    pose_n_points: int
    completion: Any
    resolution: int
    trunc_voxels: float
    segmentation: Any
    source: Any
    seconds: dict


_CACHE: dict[tuple, Models] = {}


def _stamp(paths: dict[str, Path]) -> tuple:
    return tuple((k, str(p.resolve()), p.stat().st_mtime_ns, p.stat().st_size) for k, p in sorted(paths.items()))


def load_models(bundle: Bundle, category: str, settings: Settings) -> tuple[Models, bool]:
    """The category's networks and its prepared source (``prepare_source``), cached per process
    by file identity and settings -> (models, cache_hit)."""
    import torch

    from fgcore.config import rng as make_rng
    from fgcore.geometry.train import load_completion_model, load_pose_model
    from fgcore.primitives.segnet import load_segnet
    from fgcore.transfer.run import TransferInputs, _load_source

    paths = bundle.require(category)
    key = (category, _stamp(paths), settings.transfer, settings.sim, settings.base.seed)
    if key in _CACHE:
        return _CACHE[key], True
    torch.set_num_threads(settings.base.threads)
    t0 = time.perf_counter()
    pose, pose_blob = load_pose_model(paths["pose"])
    comp, comp_blob = load_completion_model(paths["completion"])
    seg = load_segnet(paths["segmentation"])
    t1 = time.perf_counter()
    inp = TransferInputs(geometry=Path(), views_index=Path(), views_mcap=Path(), source=paths["source_mesh"].parent,
                         fit_source=paths["nsgf"].parent, segmentation=paths["segmentation"])
    source = _load_source(inp, settings.transfer, seg, make_rng(settings.base, "predict", category, "source"), settings.sim)
    t2 = time.perf_counter()
    ccfg = comp_blob["config"]
    models = Models(pose, int(pose_blob["config"]["n_points"]), comp, int(ccfg["resolution"]), float(ccfg["trunc_voxels"]),
                    seg, source, {"s_load_models": t1 - t0, "s_prepare_source": t2 - t1})
    _CACHE.clear()  # one category's models at a time keeps memory small
    _CACHE[key] = models
    return models, False


# --------------------------------------------------------------------------------------------
# Predict
# --------------------------------------------------------------------------------------------


@dataclass
class PredictResult:
    """Grasps for one observation.

    grasps : ``grasps/v1`` table ranked by confidence (rank 0 = best), ``T_obj_gripper`` in the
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
        from fgcore.artifacts import arrow_to_poses
        from fgcore.grasps import poses_and_widths

        T, w = poses_and_widths(self.grasps)
        return T, arrow_to_poses(self.grasps.column("T_cam_gripper")), w


def decimate(mesh, max_faces: int):
    """Quadric decimation (open3d) of a trimesh to at most ``max_faces`` faces; the input when
    decimation fails to give a usable mesh. Same frame, metres."""
    import open3d as o3d
    import trimesh

    m = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(np.asarray(mesh.vertices, np.float64)),
                                  o3d.utility.Vector3iVector(np.asarray(mesh.faces, np.int32)))
    d = m.simplify_quadric_decimation(target_number_of_triangles=int(max_faces))
    d.remove_degenerate_triangles()
    d.remove_unreferenced_vertices()
    out = trimesh.Trimesh(np.asarray(d.vertices), np.asarray(d.triangles), process=True)
    if len(out.faces) < 4 or out.area <= 0:
        return mesh
    return out


def below_table(T_world_gripper: np.ndarray, width: np.ndarray, clearance: float, infer_cfg) -> np.ndarray:
    """(N,) bool: the gripper box model (pre-grasp opening) of (N, 4, 4) world poses dips below
    the table plane z = ``clearance`` of the world frame."""
    import dataclasses as dc

    import torch

    from fgcore.nsgf.infer import gripper_collisions

    if len(T_world_gripper) == 0:
        return np.zeros(0, bool)
    cfg = dc.replace(infer_cfg, table_clearance=float(clearance))
    never = lambda q: torch.zeros(len(q))  # noqa: E731 - only the table is tested here
    _, hit_tab = gripper_collisions(T_world_gripper, width, never, 0.0, cfg, bounds=np.zeros((2, 3)))
    return hit_tab


def _rerank(table, keep: np.ndarray, T_cam: np.ndarray):
    """Keep rows ``keep`` of a ranked grasps table (order kept), renumber ids and ranks, fill T_cam_gripper."""
    import pyarrow as pa

    from fgcore.artifacts import poses_to_arrow
    from fgcore.grasps import keep_ranked

    idx = np.flatnonzero(keep)
    t = keep_ranked(table, keep)
    col = poses_to_arrow(T_cam[idx]) if len(idx) else pa.nulls(0, t.schema.field("T_cam_gripper").type)
    return t.set_column(t.schema.get_field_index("T_cam_gripper"), t.schema.field("T_cam_gripper"), col)


def _empty_transfer(reason: str):
    """A TargetResult with no grasps and the reason (transfer could not fine-tune on this frame)."""
    from fgcore.grasps import make_grasps_table
    from fgcore.transfer.pipeline import TargetResult

    stats = {"transfer_error": reason, **{k: 0.0 for k in ("s_primitives", "s_transfer", "s_sim_filter", "s_finetune", "s_infer", "s_verify")}}
    return TargetResult(make_grasps_table(np.zeros((0, 4, 4)), np.zeros(0), origin="funcgrasp"), None, stats)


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
    runner : the simulator's TrialRunner (default ``LocalRunner(base.threads)``).

    Returns
    -------
    PredictResult with per-step timings (s) in ``timings``.
    """
    import torch
    import trimesh

    from fgcore.geometry.field import ShapeField
    from fgcore.sim import LocalRunner
    from fgcore.transfer import pipeline
    from fgcore.transfer.pipeline import primitive_centres_of, transfer_target
    from fgcore.transforms import table_plane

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

    t = time.perf_counter()
    sf = ShapeField.from_view(view, models.pose, models.completion, n_points=models.pose_n_points,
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

    tcfg = dataclasses.replace(settings.transfer, baselines=False)
    t = time.perf_counter()
    centres = primitive_centres_of(models.segmentation, mesh, tcfg.primitive_points, rng)
    t_primitives = time.perf_counter() - t
    runner = runner or LocalRunner(processes=settings.base.threads)
    t_transfer = time.perf_counter()
    try:
        res = transfer_target(models.source, mesh, sf, models.segmentation, tcfg, settings.sim, runner, rng,
                              object_id=view.object_id or "observation", progress=progress, centres_tgt=centres,
                              table=table_plane(view.T_world_cam @ sf.T_cam_obj))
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
    from fgcore.grasps import poses_and_widths

    T_obj, w = poses_and_widths(res.funcgrasp)
    T_cam = sf.T_cam_obj @ T_obj if len(T_obj) else np.zeros((0, 4, 4))
    T_world = view.T_world_cam @ T_cam if len(T_obj) else np.zeros((0, 4, 4))
    keep = np.ones(len(T_obj), bool)
    if settings.predict.check_table:
        keep &= ~below_table(T_world, w, settings.predict.table_clearance, pipeline.infer_config(tcfg))
    table = _rerank(res.funcgrasp, keep, T_cam)
    timings["table_check"] = time.perf_counter() - t
    stats = {k: v for k, v in res.stats.items() if not k.startswith("s_")}
    stats["n_mesh_faces_mise"] = int(n_faces_full)
    stats["n_mesh_faces"] = int(len(mesh.faces))
    stats["n_below_table"] = int((~keep).sum())
    stats["n_grasps"] = int(keep.sum())
    timings["total"] = time.perf_counter() - t_all
    return PredictResult(table, T_world[keep], ov, sf, mesh, sf.T_cam_obj, sf.scale, centres, timings, stats, category)


# --------------------------------------------------------------------------------------------
# Outputs
# --------------------------------------------------------------------------------------------


def _spread(n: int, k: int) -> np.ndarray:
    """Up to ``k`` indices evenly spread over range(n), always including 0."""
    return np.unique(np.linspace(0, n - 1, min(n, k)).astype(int)) if n else np.zeros(0, int)


def summary(result: PredictResult) -> dict:
    """A JSON-able summary: counts, sources, estimated pose, the best grasp, timings."""
    from fgcore.views import matrix_to_quat

    T_obj, T_cam, w = result.poses()
    out = {
        "category": result.category,
        "view_id": result.observed.view.view_id,
        "mask_source": result.observed.mask_source,
        "world_source": result.observed.world_source,
        "n_mask_pixels": int(result.observed.view.mask.sum()),
        "n_grasps": result.n_grasps,
        "T_world_cam": result.observed.view.T_world_cam,
        "T_cam_obj_est": result.T_cam_obj,
        "scale_est": result.scale,
        "stats": result.stats,
        "timings_s": result.timings,
        "best": None,
    }
    if len(T_cam):
        conf = result.grasps.column("confidence").to_numpy()
        Tb = T_cam[0]
        out["best"] = {"T_cam_gripper": Tb, "T_world_gripper": result.T_world_gripper[0], "T_obj_gripper": T_obj[0],
                       "position_cam": Tb[:3, 3], "quaternion_xyzw_cam": matrix_to_quat(Tb[:3, :3]),
                       "width": float(w[0]), "confidence": float(conf[0])}
    return out


def format_summary(s: dict) -> str:
    """Human-readable lines of ``summary``."""
    lines = [f"{s['n_grasps']} grasps for a {s['category']} (view {s['view_id']}; mask {s['mask_source']}, "
             f"{s['n_mask_pixels']} px; world frame {s['world_source']}; estimated size {100 * s['scale_est']:.1f} cm)"]
    b = s["best"]
    if b is not None:
        p, q = np.asarray(b["position_cam"]), np.asarray(b["quaternion_xyzw_cam"])
        lines.append(f"best grasp (camera frame): position [{p[0]:.4f}, {p[1]:.4f}, {p[2]:.4f}] m, "
                     f"quaternion xyzw [{q[0]:.4f}, {q[1]:.4f}, {q[2]:.4f}, {q[3]:.4f}], width {b['width']:.4f} m, "
                     f"confidence {b['confidence']:.2f}")
        lines.append("T_cam_gripper = " + json.dumps(np.round(np.asarray(b["T_cam_gripper"]), 5).tolist()))
    st = s["stats"]
    lines.append(f"transfer: {st.get('n_transferred', 0)} transferred, {st.get('n_survived', 0)} survived the simulator, "
                 f"{st.get('n_below_table', 0)} below the table dropped")
    if st.get("transfer_error"):
        lines.append(f"no grasps: {st['transfer_error']}")
    lines.append("time per step (s): " + ", ".join(f"{k} {v:.2f}" for k, v in s["timings_s"].items()))
    return "\n".join(lines)


def save_best_png(path: str | Path, result: PredictResult, n_best: int = 10) -> Path:
    """PNG: the completed mesh with the best ``n_best`` grasps (green, the best thicker) over the
    whole input cloud (object blue, rest grey), world frame (table z = 0, z up), two views."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from fgcore import transforms as tf
    from fgcore.viz.plots import draw_grippers, draw_mesh, draw_points, save_figure, set_equal
    from fgcore.viz.wire import gripper_segments

    view = result.observed.view
    Twc = view.T_world_cam
    obj = tf.apply(Twc, view.partial_cloud().astype(np.float64))
    full = view.depth > 0
    v, u = np.nonzero(full & ~view.mask)
    z = view.depth[v, u].astype(np.float64)
    rest = np.stack([(u - view.K[0, 2]) * z / view.K[0, 0], (v - view.K[1, 2]) * z / view.K[1, 1], z], 1)
    rest = tf.apply(Twc, rest)
    lo, hi = obj.min(0), obj.max(0)
    pad = 0.08
    near = (rest >= lo - pad).all(1) & (rest <= hi + pad).all(1)
    rest = rest[near]
    T_wo = Twc @ result.T_cam_obj
    mesh = result.mesh.copy()
    mesh.apply_transform(T_wo)
    _, _, w = result.poses()
    Tw = result.T_world_gripper[:n_best]
    fig = plt.figure(figsize=(10, 5))
    pts = [obj, np.asarray(mesh.vertices)] + ([gripper_segments(Tw, w[: len(Tw)]).reshape(-1, 3)] if len(Tw) else [])
    allp = np.concatenate(pts)
    for i, (elev, azim) in enumerate(((30, -60), (65, 30))):
        ax = fig.add_subplot(1, 2, i + 1, projection="3d")
        draw_points(ax, rest, color=(0.6, 0.6, 0.6, 0.35), size=0.5, max_points=8000)
        draw_mesh(ax, mesh, color=(0.4, 0.75, 0.45, 0.55))
        draw_points(ax, obj, color=(0.2, 0.45, 1.0, 0.8), size=0.8, max_points=8000)
        if len(Tw) > 1:
            draw_grippers(ax, Tw[1:], w[1 : len(Tw)], colors=[(0.1, 0.6, 0.1, 1.0)] * (len(Tw) - 1), linewidth=0.8)
        if len(Tw):
            draw_grippers(ax, Tw[:1], w[:1], colors=[(0.85, 0.1, 0.1, 1.0)], linewidth=2.0)
        set_equal(ax, allp)
        ax.view_init(elev=elev, azim=azim)
        ax.set_axis_off()
    fig.suptitle(f"{result.category}: {result.n_grasps} grasps; best {min(n_best, result.n_grasps)} "
                 "(red = best) on the completed shape (green) over the input cloud (blue)", fontsize=9)
    fig.tight_layout()
    return save_figure(fig, path)


def write_scene(path: str | Path, result: PredictResult, cfg: PredictConfig) -> Path:
    """scene.mcap: /tf world->camera->object, /input (object cloud, camera), /scene_cloud (all depth
    points), /scene (completed mesh), /primitives (centres as spheres), /grasps (spread over the
    ranking) and /best (the 10 best, one entity each, with rank/width/confidence), log time 0."""
    from fgcore.viz.scene import SceneWriter

    view = result.observed.view
    T_obj, _, w = result.poses()
    conf = result.grasps.column("confidence").to_numpy() if result.n_grasps else np.zeros(0)
    meta = {"category": result.category, "view_id": view.view_id, "n_grasps": str(result.n_grasps),
            "frames": "world -> camera (OpenCV) -> object (estimated canonical)"}
    sw = SceneWriter(path, metadata=meta)
    sw.transform("world", "camera", view.T_world_cam)
    sw.transform("camera", "object", result.T_cam_obj)
    sw.point_cloud("/input", view.partial_cloud(), frame_id="camera", colors=(0.2, 0.45, 1.0, 1.0))
    valid = np.isfinite(view.depth) & (view.depth > 0)
    v, u = np.nonzero(valid)
    keep = _spread(len(v), cfg.max_cloud_points)
    v, u = v[keep], u[keep]
    z = view.depth[v, u].astype(np.float64)
    K = view.K
    allp = np.stack([(u - K[0, 2]) * z / K[0, 0], (v - K[1, 2]) * z / K[1, 1], z], 1)
    sw.point_cloud("/scene_cloud", allp, frame_id="camera", colors=(0.6, 0.6, 0.6, 0.6))
    sw.mesh("/scene", "completed", result.mesh.vertices, result.mesh.faces, color=(0.35, 0.75, 0.4, 0.7), frame_id="object")
    ok = np.isfinite(result.centres).all(axis=1)
    if ok.any():
        sw.spheres("/primitives", "centres", result.centres[ok], 0.004, frame_id="object")
    if len(T_obj):
        idx = _spread(len(T_obj), cfg.scene_grasps)
        sw.grippers("/grasps", "grasps", T_obj[idx], w[idx], colors=(0.55, 0.55, 0.55, 0.8), frame_id="object")
        nb = min(10, len(T_obj))
        cols = np.array([(0.9, 0.1, 0.1, 1.0)] + [(0.1, 0.7, 0.1, 1.0)] * (nb - 1))
        md = [{"rank": str(i), "width": f"{w[i]:.4f}", "confidence": f"{conf[i]:.3f}"} for i in range(nb)]
        sw.grippers("/best", "best", T_obj[:nb], w[:nb], colors=cols, frame_id="object", per_grasp=True, metadata=md, thickness=3.0)
    return sw.close()


def check_out_dir(out_dir: str | Path) -> Path:
    """``out_dir`` if ``write_outputs`` may replace it: new, empty, or an earlier predict output in
    a writable folder; else a one-line ``FuncGraspError`` (checked before any computation)."""
    out_dir = Path(out_dir)
    if out_dir.exists() and (not out_dir.is_dir() or (any(out_dir.iterdir()) and not (out_dir / "summary.json").is_file())):
        raise FuncGraspError(f"{out_dir}: exists and is not an earlier predict output; choose a new or empty --out folder")
    parent = out_dir.absolute().parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise FuncGraspError(f"{out_dir}: cannot be created ({parent} is not a folder)")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise FuncGraspError(f"{out_dir}: cannot be written (no write permission in {parent})")
    return out_dir


def write_outputs(result: PredictResult, out_dir: str | Path, cfg: PredictConfig) -> dict:
    """Write grasps.parquet, scene.mcap, best.png, summary.json (byte-identical for the same
    inputs) and timings.json into ``out_dir`` (replaced atomically as a whole) -> the summary dict."""
    from fgcore.artifacts import atomic_dir, write_json
    from fgcore.grasps import write_grasps

    out_dir = check_out_dir(out_dir)
    s = summary(result)
    with atomic_dir(out_dir) as tmp:
        write_grasps(result.grasps, tmp / "grasps.parquet")
        write_scene(tmp / "scene.mcap", result, cfg)
        save_best_png(tmp / "best.png", result, cfg.figure_grasps)
        write_json({k: v for k, v in s.items() if k != "timings_s"}, tmp / "summary.json")  # deterministic
        write_json(s["timings_s"], tmp / "timings.json")  # wall-clock seconds: differs run to run
    return s
