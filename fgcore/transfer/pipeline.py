"""Transfer of the source NSGF to one target (paper Sec. III-C), as plain functions.

For one target with a completed shape (``ShapeField`` + its mesh, metric canonical frame):

1. approximate the source NSGF by its primitives: at most ``max_per_primitive`` valid grasps per
   source primitive, assigned by their left contact (``select_per_primitive``);
2. move each to the target by the primitive offsets and re-align its baseline with the target's
   normals (``transfer_grasps``);
3. filter them in the simulator on the *completed* mesh (``sim_filter``; ablation A3 turns it off);
4. fine-tune the target NSGF from the source weights on the simulator's verdicts (``pre_fit``;
   ablation A2 starts from a fresh initialisation), for ``fit.iterations`` (paper: 40) of 2k
   points: contacts of survivors are valid, contacts of rejected grasps invalid, and by default
   (``targets.n_surface: 0``) no other surface point is labelled, so the pre-fitted field keeps
   its prior away from the transferred grasps instead of being pushed to "invalid" everywhere
   (with ~30 survivors on a bottle that left no valid point at all; measured); the validity BCE
   is class-balanced (``fit.balance_validity``) because survivors are often a few percent;
5. query it at ``infer.n_points`` surface points: valid, collision-free, ranked grasps (ablation
   A1 keeps the coarse width instead of the width search on the completed occupancy); the
   collision check keeps the hand off the completed mesh and, when given, off the observed depth
   points (``infer.observed_points``; not in the paper);
6. simulate the ``verify_top`` best-ranked on the completed mesh and put those that hold first
   (``verify_top``; not in the paper, which ranks by the shape-aware confidence alone).

The two baselines run on the same target: ``fixed_transfer`` moves the *whole* successful source
label set through the same primitive correspondences (a fixed-size set as TransGrasp, no field,
no filtering) and ``antipodal_cloud`` samples model-free antipodal grasps on the partial cloud.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from fgcore import gripper
from fgcore.config import check
from fgcore.errors import FuncGraspError
from fgcore.grasps import make_grasps_table, poses_and_widths, take_ranked
from fgcore.nsgf.fit import FitConfig, fit_nsgf
from fgcore.geometry.sampling import sample_surface
from fgcore.nsgf.infer import InferConfig, as_table_plane, check_rolls, infer_grasps, roll_free
from fgcore.nsgf.model import build_model
from fgcore.nsgf.targets import TargetConfig, build_targets, check_mesh
from fgcore.primitives.infer import primitive_centres
from fgcore.sim import REASONS, GraspSimulator, object_spec, run_trials, start_free
from fgcore.sim.config import DECOMPOSITION_EFFORTS
from fgcore.transforms import apply, invert
from fgcore.transfer.primitive_transfer import select_per_primitive, transfer_grasps
from fgcore.nsgf.surface import closest_fn, exit_fn

log = logging.getLogger(__name__)


VERIFY_ORDERS = ("confidence", "torque_arm")
"""``TransferConfig.verify_order``'s choices."""


@dataclass(frozen=True)
class TransferConfig:
    """The ``transfer`` section of params.yaml."""

    max_targets: int = 12
    """Test objects per category that get a transfer (one view each, first by view id); 0 = all."""
    max_per_primitive: int = 5
    """Source grasps kept per primitive to approximate the source NSGF (paper: <= 5)."""
    primitive_points: int = 2048
    """Surface points of the completed mesh given to the segmentation net for primitive centres."""
    sim_filter: bool = True
    """Filter transferred grasps in the simulator on the completed mesh (False = ablation A3)."""
    pre_fit: bool = True
    """Fine-tune from the source NSGF weights (False = ablation A2: train from scratch)."""
    width_from_completion: bool = True
    """Geometry-aware width by search on the completed occupancy (False = ablation A1)."""
    filter_decomposition_threshold: float = 0.15
    """CoACD concavity threshold for the completed mesh in the simulator filter: coarser than the
    evaluation's (sim.decomposition_threshold) because each completed mesh is new (no cache hit)
    and only as fine as the 64^3 decoder grid."""
    filter_max_hulls: int = 12
    """At most this many convex parts for the completed mesh in the simulator filter."""
    filter_decomposition_faces: int = 4000
    """The completed mesh is decimated to at most this many faces before its filter decomposition
    (``sim.decomposition_faces``; 0 = as it is). With the fast search at 0.15 / 12 parts: 6.1 / 3.3 s
    a cold mug / bowl target instead of 12.0 / 8.6 s at 0.2 / 8 undecimated, and the filter's verdicts
    agree with a fine (0.05 / 32) decomposition of the same mesh 0.965 / 0.978 of the time
    instead of 0.942 / 0.944 (``benchmarks.filter_decomposition``, docs/sim.md)."""
    filter_decomposition_effort: str = "fast"
    """The filter's decomposition (``standard`` | ``fast`` CoACD search, or ``vhacd``: pybullet's V-HACD,
    faster on new meshes and a little further from a fine decomposition; ``sim.decomposition_effort``)."""
    filter_open_start: bool = True
    """Filter trials start fully open (as ACRONYM's labels, our calibration and ``evaluate.open_start``
    do) rather than at the transferred width + margin (``false``: the pre-shaped protocol,
    measured in docs/evaluation.md)."""
    verify_top: int = 10
    """The top-ranked inferred grasps simulated on the completed mesh (as the filter, same
    decomposition and start); those that hold move to the front, in confidence order, so the best
    grasp is one the simulator accepts on the pipeline's own shape estimate (0 = off, the paper's
    ranking by confidence alone; needs ``sim_filter``)."""
    verify_perturbations: int = 4
    """Each verified grasp is also simulated under this many object-pose errors (``pose_errors``:
    the object turned by ``verify_rotation_deg`` about a random axis through its origin and shifted
    by ``verify_translation`` in a random direction); among the grasps that hold at the estimated
    pose, those that hold under more of the errors go first (0 = the estimated pose only)."""
    verify_order: str = "torque_arm"
    """How the verification orders grasps it ranks equal (held at the estimate and under as many
    pose errors): ``torque_arm`` (smallest ``gravity_torque_arm`` first: the lever of gravity about
    the closing axis, which a two-finger grasp resists only by its pads' torsional friction; on the
    real tuning half it separates the simulator's failures within objects with AUC 0.67, the
    confidence 0.46, ``benchmarks/real_failure_features.py``) or ``confidence`` (the NSGF's
    shape-aware confidence, the order before 25 Dec 2026). Table I's best grasp 97.2 -> 100 %, the
    real validation half's best grasp near a FleX label 83.3 -> 88.9 % (docs/nsgf.md)."""
    verify_translation: float = 0.005
    """m, the shift of each ``verify_perturbations`` pose error (the pose net's test translation
    error: median 0.1-0.5 cm)."""
    verify_rotation_deg: float = 5.0
    """deg, the turn of each ``verify_perturbations`` pose error (the pose net's test rotation error:
    median 1.4-7.2 deg)."""
    max_contact_shift: float = 0.02
    """Drop a transferred grasp whose moved contact lies farther than this from the target surface (m)."""
    reseat_rolls_deg: tuple[float, ...] = ()
    """A moved grasp whose hand starts inside the filter's object (``fgcore.sim.start_free``, the
    trial's own start test) is tried again rolled about its closing axis by these angles (deg, in
    order, each from the moved pose; the contacts stay put) and goes to the filter at the first
    roll that starts free; () = filter the moved poses as they are (the paper)."""
    fit: FitConfig = field(default_factory=lambda: FitConfig(iterations=40, balance_validity=True))
    """Fine-tuning (paper: 40 iterations, 2k points, Adam). Class-balanced validity BCE by default:
    with few survivors among many rejected grasps (the predict demo mug: 5 of 253) the plain BCE
    left 4 valid points of 5,000 (3 grasps), balanced 23 grasps; on Table I (with verify_top)
    omni 71.9 vs 74.9 %, best 91.7 vs 83.3 % (docs/evaluation.md)."""
    targets: TargetConfig = field(default_factory=lambda: TargetConfig(n_surface=0))
    """How fine-tuning targets are built from the transferred grasps and their verdicts
    (``n_surface`` > 0 also labels that many uniform surface points, invalid unless near a survivor)."""
    infer: InferConfig = field(default_factory=lambda: InferConfig(pregrasp_margin=0.08, penetration_tolerance=-0.002,
                                                                  collision_rolls_deg=(45.0, -45.0, 90.0, -90.0),
                                                                  reaim=("off_cone", "object")))
    """Dense inference on the target (paper: 5k points), the hand checked fully open and 2 mm clear
    of the completed surface and the observed points (``InferConfig.penetration_tolerance``);
    grasps the cone or the object rejects re-aimed along the normal (``InferConfig.reaim``)."""
    baselines: bool = True
    """Also produce the two baselines' grasps for the same targets."""

    def validate(self) -> None:
        check(self.max_targets >= 0, "max_targets", "must be >= 0")
        check(self.max_per_primitive >= 1, "max_per_primitive", "must be >= 1")
        check(self.primitive_points >= 16, "primitive_points", "must be >= 16")
        check(self.max_contact_shift > 0, "max_contact_shift", "must be > 0")
        check(self.verify_top >= 0, "verify_top", "must be >= 0")
        check(self.verify_perturbations >= 0, "verify_perturbations", "must be >= 0")
        check(self.verify_order in VERIFY_ORDERS, "verify_order", f"expected one of {', '.join(VERIFY_ORDERS)}, got {self.verify_order!r}")
        check(self.verify_translation >= 0, "verify_translation", "must be >= 0")
        check(0 <= self.verify_rotation_deg < 180, "verify_rotation_deg", "must be in [0, 180)")
        check(self.filter_decomposition_threshold > 0, "filter_decomposition_threshold", "must be > 0")
        check(self.filter_max_hulls >= 1, "filter_max_hulls", "must be >= 1")
        check(self.filter_decomposition_faces == 0 or self.filter_decomposition_faces >= 100, "filter_decomposition_faces", "must be 0 (off) or >= 100")
        check(self.filter_decomposition_effort in DECOMPOSITION_EFFORTS, "filter_decomposition_effort",
              f"must be one of {', '.join(DECOMPOSITION_EFFORTS)}")
        check_rolls(self.reseat_rolls_deg, "reseat_rolls_deg")


@dataclass
class Source:
    """Everything about the source object a transfer needs (metric canonical frame).

    mesh : trimesh; field : its ShapeField; model : its fitted NSGF; centres : (S, 3) primitive
    centres; T, width : (N, 4, 4), (N,) the NSGF's own valid grasps (dense inference);
    labels_T, labels_w : the successful source labels (for the fixed-set baseline).
    """

    mesh: object
    field: object
    model: object
    centres: np.ndarray
    T: np.ndarray
    width: np.ndarray
    labels_T: np.ndarray
    labels_w: np.ndarray


def field_fns(shape_field):
    """(feature_fn, occupancy_fn, confidence_fn) of a ShapeField for the NSGF."""
    return shape_field.features, shape_field.occupancy, shape_field.confidence


def infer_config(cfg: TransferConfig) -> InferConfig:
    """The inference config with ablation A1 applied."""
    return dataclasses.replace(cfg.infer, width_from_completion=cfg.width_from_completion)


def primitive_centres_of(seg_model, mesh, n_points: int, rng: np.random.Generator) -> np.ndarray:
    """(S, 3) primitive centres of a mesh from ``n_points`` uniform surface points."""
    check_mesh(mesh)
    pts, _ = sample_surface(mesh, n_points, rng, np.float32)
    centres, _ = primitive_centres(seg_model, pts.astype(np.float64), seed=int(rng.integers(2**31)))
    return centres


def prepare_source(mesh, shape_field, model, seg_model, labels_T, labels_w, cfg: TransferConfig, rng, sim_config=None) -> Source:
    """Dense grasps of the source NSGF and its primitive centres, computed once per category.

    ``sim_config``: when given, the source grasps whose hand starts inside the simulator's source
    object are dropped (``fgcore.sim.start_free``; fully open unless ``cfg.filter_open_start`` is
    False), as fit_source does: the source mesh is known, so only grasps that can start are transferred.
    """
    f, o, c = field_fns(shape_field)
    table, stats = infer_grasps(model, mesh, f, o, c, infer_config(cfg), rng, scale=shape_field.scale, origin="nsgf_source")
    T, w = poses_and_widths(table)
    n_inferred = len(T)
    if sim_config is not None and len(T):
        free = start_free(mesh, T, None if cfg.filter_open_start else w, sim_config)
        T, w = T[free], w[free]
    log.info("source NSGF: %d valid grasps from %d points (%d start in collision)", len(T), stats["n_points"], n_inferred - len(T))
    centres = primitive_centres_of(seg_model, mesh, cfg.primitive_points, rng)
    return Source(mesh, shape_field, model, centres, T, w, labels_T, labels_w)


def observed_in(view, T_cam_obj: np.ndarray) -> np.ndarray:
    """(P, 3) the view's partial cloud (camera frame) in the frame of ``T_cam_obj`` (4, 4; the
    estimated metric canonical frame of a completed target) for ``transfer_target(observed=...)``."""
    return apply(invert(np.asarray(T_cam_obj, np.float64)), view.partial_cloud().astype(np.float64))


def pose_errors(n: int, translation: float, rotation_deg: float, rng: np.random.Generator) -> np.ndarray:
    """(n, 4, 4) rigid motions of an object frame, each a turn by exactly ``rotation_deg`` about a
    random axis through the origin, then a shift by exactly ``translation`` (m) in a random
    direction: the estimated pose's errors a grasp (T_obj_gripper, left-multiplied) should survive."""
    axes = rng.normal(size=(n, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    shift = rng.normal(size=(n, 3))
    shift /= np.linalg.norm(shift, axis=1, keepdims=True)
    D = np.tile(np.eye(4), (n, 1, 1))
    D[:, :3, :3] = Rotation.from_rotvec(axes * np.radians(rotation_deg)).as_matrix()
    D[:, :3, 3] = translation * shift
    return D


def centre_of_mass(mesh) -> np.ndarray:
    """(3,) a mesh's centre of mass (uniform density; its bounding-box centre if it is not closed), its frame."""
    return np.asarray(mesh.center_mass if mesh.is_watertight else mesh.bounding_box.centroid, np.float64)


def gravity_torque_arm(T_obj_gripper: np.ndarray, width: np.ndarray, com: np.ndarray, down: np.ndarray) -> np.ndarray:
    """(N,) |((com - c) x down) . x| (m) of (N, 4, 4) grasps with openings (N,): the lever of the
    object's weight about each grasp's closing axis x through the middle c of its contacts;
    ``com`` (3,) the centre of mass and ``down`` (3,) the unit gravity direction, all in one frame."""
    T = np.asarray(T_obj_gripper, np.float64).reshape(-1, 4, 4)
    r = np.asarray(com, np.float64) - gripper.contacts(T, width).mean(axis=1)
    return np.abs(np.einsum("ij,ij->i", np.cross(r, np.asarray(down, np.float64)), T[:, :3, 0]))


def verify_top(table, mesh, cfg: TransferConfig, filter_config, runner, progress: bool = False, rng: np.random.Generator | None = None,
               down: np.ndarray | None = None):
    """Simulate the ``cfg.verify_top`` best-ranked grasps on the completed ``mesh`` and move the
    ones that hold to the front -> (table, how many held, how many held under every pose error).

    With ``cfg.verify_perturbations`` P > 0 (``rng`` draws the errors, ``pose_errors``) each is
    also simulated with the object moved by P pose errors; the order is then: held at the
    estimate first, and within each group more errors held first; ties keep confidence order, or
    with ``cfg.verify_order: torque_arm`` go smallest ``gravity_torque_arm`` first (``down``: the
    gravity direction in the mesh frame, default -z).
    """
    T, w = poses_and_widths(table)
    k = min(cfg.verify_top, len(T))
    n_err = cfg.verify_perturbations
    if n_err and rng is None:
        raise ValueError("verify_top: verify_perturbations > 0 needs an rng for the pose errors")
    errors = pose_errors(n_err, cfg.verify_translation, cfg.verify_rotation_deg, rng) if n_err else np.zeros((0, 4, 4))
    T_all = np.concatenate([T[:k]] + [np.einsum("ij,njk->nik", e, T[:k]) for e in errors])
    w_all = None if cfg.filter_open_start else np.tile(w[:k], n_err + 1)
    res = run_trials(mesh, T_all, w_all, filter_config, runner, progress=progress)
    held = np.array([r.success for r in res], dtype=bool).reshape(n_err + 1, k)
    robust = held[1:].sum(axis=0)
    tie = np.arange(k, dtype=np.float64)  # confidence order: the table's
    if cfg.verify_order == "torque_arm":
        tie = gravity_torque_arm(T[:k], w[:k], centre_of_mass(mesh), np.array([0.0, 0.0, -1.0]) if down is None else down)
    order = np.lexsort((np.arange(k), tie, -robust, ~held[0]))
    order = np.concatenate([order, np.arange(k, len(T))])
    return take_ranked(table, order), int(held[0].sum()), int(held.all(axis=0).sum())


@dataclass
class TargetResult:
    """One target's outputs: the grasps tables of each method and the step statistics."""

    funcgrasp: object
    fixed_transfer: object | None
    stats: dict
    model_state: dict | None = None
    centres: np.ndarray | None = None
    """(S, 3) the target's primitive centres (NaN rows = missing)."""


def _move_source_grasps(source: Source, centres_tgt: np.ndarray, closest, exits, cfg: TransferConfig, rng):
    """At most ``cfg.max_per_primitive`` source grasps per primitive (by left contact), moved to the
    target by the primitive offsets -> (chosen indices (K,), the moved grasps (``transfer_grasps``))."""
    left = gripper.contacts(source.T, source.width)[:, 0]
    chosen = select_per_primitive(left, source.centres, cfg.max_per_primitive, rng) if len(left) else np.zeros(0, int)
    moved = transfer_grasps(source.T[chosen], source.width[chosen], source.centres, centres_tgt, closest, exit_fn=exits,
                            max_contact_shift=cfg.max_contact_shift)
    return chosen, moved


def _reseat(mesh, moved, cfg: TransferConfig, filter_config):
    """Roll the moved grasps whose hand starts in collision with the filter's object by
    ``cfg.reseat_rolls_deg`` (``nsgf.infer.roll_free`` with ``sim.start_free`` as the test)
    -> (moved with the freed poses rolled, how many were rolled)."""
    if not cfg.reseat_rolls_deg or not cfg.sim_filter or not len(moved.T):
        return moved, 0
    sim = GraspSimulator(object_spec(mesh, filter_config), filter_config)
    try:
        def collide(T_sub, w_sub):
            return ~start_free(mesh, T_sub, None if cfg.filter_open_start else w_sub, filter_config, simulator=sim)

        T, _, used = roll_free(moved.T, moved.width, collide(moved.T, moved.width), cfg.reseat_rolls_deg, collide)
    finally:
        sim.close()
    return dataclasses.replace(moved, T=T), int((used != 0).sum())


def _sim_filter(mesh, moved, cfg: TransferConfig, filter_config, runner, progress: bool) -> tuple[list, np.ndarray]:
    """(trial results, (K,) bool survivors) of the moved grasps on the completed mesh; all survive
    without ``cfg.sim_filter``."""
    if cfg.sim_filter and len(moved.T):
        results = run_trials(mesh, moved.T, None if cfg.filter_open_start else moved.width, filter_config, runner, progress=progress)
        ok = np.array([r.success for r in results], dtype=bool)
    else:
        results, ok = [], np.ones(len(moved.T), dtype=bool)
    return results, ok


def _transfer_stats(source: Source, chosen, moved, ok: np.ndarray, results: list, centres_tgt: np.ndarray) -> dict:
    """Counts of the selection, move and filter steps (the first keys of ``TargetResult.stats``)."""
    return {
        "n_source_grasps": int(len(source.T)),
        "n_selected": int(len(chosen)),
        "n_transferred": int(len(moved.T)),
        "n_survived": int(ok.sum()),
        "n_primitives_target": int(np.isfinite(centres_tgt).all(axis=1).sum()),
        **{f"filter_{r}": sum(x.reason == r for x in results) for r in REASONS if r != "success"},  # why the filter rejected
        **{f"dropped_{k}": v for k, v in moved.dropped.items()},
    }


def _finetune(source: Source, mesh, moved, ok: np.ndarray, features, cfg: TransferConfig, rng, stats: dict,
              object_id: str | None, progress: bool):
    """The target NSGF: from the source weights (``cfg.pre_fit``) fine-tuned on the filter's
    verdicts ``ok`` (K,) of the moved grasps; the fit's losses or why it was skipped go to ``stats``."""
    model = build_model(source.model.cfg, seed=int(rng.integers(2**31)))
    init = {k: v.clone() for k, v in source.model.state_dict().items()} if cfg.pre_fit else None
    targets = None
    if ok.any():
        try:  # survivors are valid, the simulator's failures invalid; the rest of the surface only
            # where cfg.targets.n_surface samples it (0: the pre-fitted field keeps its prior there)
            targets, _ = build_targets(mesh, moved.T, moved.width, ok, cfg.targets, rng, where=f"{object_id}: transferred grasps")
        except FuncGraspError as exc:  # survivors whose fingers do not both touch the completed mesh
            stats["fit_skipped"] = str(exc)
    if targets is not None:
        model, history = fit_nsgf(model, targets.with_features(features), cfg.fit, rng, init_state=init, progress=progress)
        stats["fit_loss_first"] = history[0]["total"] if history else None
        stats["fit_loss_last"] = history[-1]["total"] if history else None
    else:
        stats.setdefault("fit_skipped", "no surviving grasp")
        if init is not None:
            model.load_state_dict(init)  # nothing to fine-tune on: the source weights as they are
    return model


def _fixed_transfer(source: Source, centres_tgt: np.ndarray, closest, exits, cfg: TransferConfig, object_id: str | None):
    """The fixed-set baseline: every successful source label moved to the target, ranked by
    contact residual -> (grasps table, its number of grasps)."""
    fx = transfer_grasps(source.labels_T, source.labels_w, source.centres, centres_tgt, closest, exit_fn=exits, max_contact_shift=cfg.max_contact_shift)
    order = np.argsort(fx.residual, kind="stable")  # non-learned rank: best-landing contacts first
    fixed = make_grasps_table(fx.T[order], fx.width[order], object_id=object_id, origin="fixed_transfer",
                              confidence=-fx.residual[order], rank=np.arange(len(order)))
    return fixed, int(len(fx.T))


def transfer_target(source: Source, mesh, shape_field, seg_model, cfg: TransferConfig, sim_config, runner, rng, *,
                    object_id: str | None = None, progress: bool = False, centres_tgt: np.ndarray | None = None,
                    table=None, observed: np.ndarray | None = None) -> TargetResult:
    """Transfer the source NSGF to one completed target (metric canonical frame of the estimate).

    ``centres_tgt`` (S, 3): the target's primitive centres when already known; otherwise they are
    computed with ``seg_model`` from ``cfg.primitive_points`` surface points. ``table``: the
    observed table plane in that frame (``fgcore.transforms.table_plane`` of T_world_cam @
    T_cam_obj_est) for the inference's table check; None = z at the completed mesh's lowest point.
    ``observed``: (P, 3) the view's partial cloud in that frame; the inference's collision check
    also keeps the hand off ``cfg.infer.observed_points`` of them (None = the completed mesh only).
    """
    times = {}
    t0 = time.perf_counter()
    if centres_tgt is None:
        centres_tgt = primitive_centres_of(seg_model, mesh, cfg.primitive_points, rng)
    times["s_primitives"] = time.perf_counter() - t0
    closest, exits = closest_fn(mesh), exit_fn(mesh)

    t = time.perf_counter()
    chosen, moved = _move_source_grasps(source, centres_tgt, closest, exits, cfg, rng)
    times["s_transfer"] = time.perf_counter() - t

    t = time.perf_counter()
    filter_config = dataclasses.replace(sim_config, decomposition_threshold=cfg.filter_decomposition_threshold, max_convex_hulls=cfg.filter_max_hulls,
                                        decomposition_faces=cfg.filter_decomposition_faces, decomposition_effort=cfg.filter_decomposition_effort)
    moved, n_reseated = _reseat(mesh, moved, cfg, filter_config)
    results, ok = _sim_filter(mesh, moved, cfg, filter_config, runner, progress)
    times["s_sim_filter"] = time.perf_counter() - t
    stats = _transfer_stats(source, chosen, moved, ok, results, centres_tgt)
    stats["n_reseated"] = n_reseated

    t = time.perf_counter()
    f, o, c = field_fns(shape_field)
    model = _finetune(source, mesh, moved, ok, f, cfg, rng, stats, object_id, progress)
    times["s_finetune"] = time.perf_counter() - t

    t = time.perf_counter()
    plane = as_table_plane(table)
    down = np.array([0.0, 0.0, -1.0]) if plane is None else -plane[:3]
    table, inf = infer_grasps(model, mesh, f, o, c, infer_config(cfg), rng, scale=shape_field.scale, table=table, object_id=object_id, origin="funcgrasp",
                              observed=observed)
    times["s_infer"] = time.perf_counter() - t
    stats.update({f"infer_{k}": v for k, v in inf.items()})

    t = time.perf_counter()
    if cfg.verify_top and cfg.sim_filter and table.num_rows:
        table, stats["n_verified_top"], stats["n_verified_robust"] = verify_top(table, mesh, cfg, filter_config, runner, progress, rng, down)
    times["s_verify"] = time.perf_counter() - t

    fixed = None
    if cfg.baselines:
        fixed, stats["n_fixed_transfer"] = _fixed_transfer(source, centres_tgt, closest, exits, cfg, object_id)
    times["s_total"] = time.perf_counter() - t0
    stats.update(times)
    return TargetResult(table, fixed, stats, {k: v.detach().clone() for k, v in model.state_dict().items()}, centres_tgt)
