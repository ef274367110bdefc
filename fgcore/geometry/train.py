"""The train_pose and train_completion stage bodies: data, training, test metrics, model files.

Model files are ``.pt`` dicts ``{"kind", "category", "config", "state_dict"}`` (config: the
constructor arguments and the stage config it was trained with).
"""

from __future__ import annotations

import dataclasses
import logging
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from fgcore.artifacts import write_json
from fgcore.checkpoint import load_checkpoint, restore, save_checkpoint
from fgcore.config import BaseConfig, stage_seed
from fgcore.errors import ArtifactError
from fgcore.geometry import completion as comp
from fgcore.geometry import data as gdata
from fgcore.geometry import pose as gpose
from fgcore.geometry.config import TrainCompletionConfig, TrainPoseConfig
from fgcore.geometry.tsdf import tsdf_volume
from fgcore import transforms as tf
from fgcore.lazy import lazy

log = logging.getLogger(__name__)

dvclive = lazy("dvclive")


def save_model(path: Path, model: torch.nn.Module, kind: str, category: str, arch: dict, cfg) -> None:
    """Write a model ``.pt`` (state dict + the config it was built from), atomically."""
    save_checkpoint(path, {"kind": kind, "category": category, "arch": arch, "config": dataclasses.asdict(cfg),
                           "state_dict": model.state_dict()})


def _load(path, kind: str) -> dict:
    stage = {"pose": "train_pose", "completion": "train_completion"}[kind]
    return load_checkpoint(path, f"{kind} model", f"dvc repro {stage}", ("arch", "config", "state_dict"),
                           accept=lambda b: b.get("kind") == kind)


def _build(cls, blob: dict, path, kind: str):
    made_by = f"dvc repro {'train_pose' if kind == 'pose' else 'train_completion'}"
    try:
        model = cls(**blob["arch"])
    except (TypeError, ValueError) as exc:
        raise ArtifactError(f"{path}: {kind} model has a bad 'arch' ({exc}); rebuild it with `{made_by}`") from None
    return restore(model, blob["state_dict"], path, f"{kind} model", made_by).eval()


def load_pose_model(path) -> tuple[gpose.PoseNet, dict]:
    """(PoseNet in eval mode, its saved dict) from a train_pose ``model.pt``."""
    blob = _load(path, "pose")
    return _build(gpose.PoseNet, blob, path, "pose"), blob


def load_completion_model(path) -> tuple[comp.CompletionNet, dict]:
    """(CompletionNet in eval mode, its saved dict) from a train_completion ``model.pt``."""
    blob = _load(path, "completion")
    return _build(comp.CompletionNet, blob, path, "completion"), blob


def _live(out_dir: Path):
    return dvclive.Live(str(out_dir / "dvclive"), save_dvc_exp=False, dvcyaml=None)


def _records(views, objects, min_points: int) -> tuple[list[dict], int]:
    scale = {o.object_id: o.scale for o in objects}
    recs = [gdata.cloud_record(v, scale[v.object_id], min_points, seed=i) for i, v in enumerate(views)]
    return [r for r in recs if r is not None], sum(r is None for r in recs)


def run_train_pose(base: BaseConfig, cfg: TrainPoseConfig, category: str, objects_path, views_path, out_dir: Path,
                   train_objects=None, test_objects=None, root=".") -> dict:
    """Train the pose estimator of ``category``; write model.pt, metrics.json, dvclive/ into ``out_dir``.

    ``train_objects`` / ``test_objects`` (lists of ``ObjectRecord``) override loading from
    ``objects_path`` (used by tests and benchmarks).
    """
    torch.set_num_threads(base.threads)
    seed = stage_seed(base, "geometry_views", category)
    tr = train_objects or gdata.require_objects(gdata.load_objects(objects_path, category, "train", root), category, "train", objects_path)
    te = test_objects or gdata.require_objects(gdata.load_objects(objects_path, category, "test", root), category, "test", objects_path)
    t0 = time.perf_counter()
    train_views, train_src = gdata.view_set(tr, views_path, category, "train", cfg.synth, seed)
    train, skipped = _records(train_views, tr, cfg.min_points)
    del train_views
    test_views, test_src = gdata.view_set(te, views_path, category, "test", cfg.synth, seed + 1)
    test, skipped_test = _records(test_views, te, cfg.min_points)
    del test_views
    t_data = time.perf_counter() - t0
    log.info("train_pose %s: %d train views (%s), %d test views (%s)", category, len(train), train_src, len(test), test_src)
    sym = gpose.is_symmetric(category, base.registry)
    t0 = time.perf_counter()
    live = _live(out_dir)
    model = gpose.train_pose_net(train, sym, stage_seed(base, "train_pose", category), cfg.iterations, cfg.batch_size,
                                 cfg.n_points, cfg.width, cfg.lr, cfg.aug_deg, cfg.jitter, live=live)
    t_train = time.perf_counter() - t0
    err_test = gpose.evaluate_pose(model, test, sym, cfg.n_points)
    err_train = gpose.evaluate_pose(model, train[: len(test) or 1], sym, cfg.n_points)
    live.end()
    save_model(out_dir / "model.pt", model, "pose", category, {"width": cfg.width}, cfg)
    metrics = {"test": err_test.summary(), "train_subset": err_train.summary(), "symmetric": sym,
               "n_train_views": len(train), "train_views_source": train_src, "test_views_source": test_src,
               "skipped_views": skipped + skipped_test, "train_seconds": t_train, "data_seconds": t_data}
    write_json(metrics, out_dir / "metrics.json")
    return metrics


def perturb(T: np.ndarray, s: float, rng: np.random.Generator, rot_deg: float, trans: float, scale: float):
    """A random perturbation of a pose: rotation about a random axis through the object centre."""
    Q = gpose.random_rotations(rng, 1, rot_deg)[0]
    R = Q @ T[:3, :3]
    t = T[:3, 3] + rng.normal(0, trans, 3)
    return tf.make_transform(R, t), s * float(np.exp(rng.normal(0, scale)))


def completion_examples(views, objects, pose_model, cfg: TrainCompletionConfig, variants, seed: int, min_points: int = 50,
                        n_points: int = 256):
    """TSDF volumes (M, 2, R, R, R) float16, targets (M, R, R, R) uint8, per-example variant names,
    object ids and (M, 3, 4) float32 ``comp.pose_to_true_affine`` maps (pose frame -> true frame).

    Each view is canonicalised with each of ``variants``: "truth" (ground-truth pose), "estimated"
    (``pose_model``), "perturbed" (true pose + noise of ``cfg.perturb_*``).
    """
    by_id = {o.object_id: o for o in objects}
    fine: dict[str, np.ndarray] = {}
    rng = np.random.default_rng(seed)
    vols, tgts, names, ids, affs = [], [], [], [], []
    R = cfg.resolution
    for i, v in enumerate(tqdm(views, desc="completion data", mininterval=5)):
        cloud = v.partial_cloud()
        if len(cloud) < min_points:
            continue
        obj = by_id[v.object_id]
        if obj.object_id not in fine:
            fine[obj.object_id] = comp.fine_occupancy(obj.mesh, obj.scale, cfg.fine_resolution)
        T_true, s_true = v.T_cam_obj, obj.scale
        for name in variants:
            if name == "truth":
                T, s = T_true, s_true
            elif name == "estimated":
                T, s = gpose.estimate_pose(pose_model, cloud, n_points, seed=i)
            else:
                T, s = perturb(T_true, s_true, rng, cfg.perturb_rot_deg, cfg.perturb_trans, cfg.perturb_scale)
            vols.append(tsdf_volume(v.depth, v.mask, v.K, T, s, R, cfg.trunc_voxels).astype(np.float16))
            tgts.append(comp.target_occupancy(fine[obj.object_id], s_true, T_true, T, s, R, cfg.occupancy_threshold, sub=2).astype(np.uint8))
            names.append(name)
            ids.append(obj.object_id)
            affs.append(comp.pose_to_true_affine(s_true, T_true, T, s))
    if not vols:
        return np.zeros((0, 2, R, R, R), np.float16), np.zeros((0, R, R, R), np.uint8), [], [], np.zeros((0, 3, 4), np.float32)
    return np.stack(vols), np.stack(tgts), names, ids, np.stack(affs)


def decoder_points(objects, object_ids, cfg: TrainCompletionConfig, seed: int):
    """The decoder's training points: ({object_id: (P, 3)} true-normalised points, {object_id: (P,)}
    labels) from ``comp.object_points`` for every object in ``object_ids``."""
    by_id = {o.object_id: o for o in objects}
    pts, inside = {}, {}
    for k, oid in enumerate(sorted(set(object_ids))):
        o = by_id[oid]
        pts[oid], inside[oid] = comp.object_points(o.mesh, o.scale, np.random.default_rng(seed + k), cfg.n_near,
                                                   cfg.n_uniform, cfg.near_sigma)
    return pts, inside


def run_train_completion(base: BaseConfig, cfg: TrainCompletionConfig, category: str, objects_path, views_path,
                         pose_model_path, out_dir: Path, train_objects=None, test_objects=None, root=".") -> dict:
    """Train the completion network of ``category``; write model.pt, metrics.json, dvclive/."""
    torch.set_num_threads(base.threads)
    seed = stage_seed(base, "geometry_views", category)
    pose_model, pose_blob = load_pose_model(pose_model_path)
    n_points = int(pose_blob["config"].get("n_points", 256))
    tr = train_objects or gdata.require_objects(gdata.load_objects(objects_path, category, "train", root), category, "train", objects_path)
    te = test_objects or gdata.require_objects(gdata.load_objects(objects_path, category, "test", root), category, "test", objects_path)
    t0 = time.perf_counter()
    views, train_src = gdata.view_set(tr, views_path, category, "train", cfg.synth, seed)
    if cfg.max_views and len(views) > cfg.max_views:
        views = [views[i] for i in np.linspace(0, len(views) - 1, cfg.max_views).round().astype(int)]
    X, Y, _, ids, affs = completion_examples(views, tr, pose_model, cfg, cfg.variants,
                                             stage_seed(base, "train_completion", "data", category), n_points=n_points)
    del views
    pts, inside = decoder_points(tr, ids, cfg, stage_seed(base, "train_completion", "points", category))
    order = sorted(pts)
    points = ([pts[o] for o in order], [inside[o] for o in order], np.array([order.index(i) for i in ids]), affs)
    test_views, test_src = gdata.view_set(te, views_path, category, "test", cfg.synth, seed + 1)
    Xt, Yt, names_t, ids_t, affs_t = completion_examples(test_views, te, pose_model, cfg, ("estimated", "truth"), 0, n_points=n_points)
    del test_views
    pts_t, inside_t = decoder_points(te, ids_t, cfg, stage_seed(base, "train_completion", "test_points", category))
    t_data = time.perf_counter() - t0
    log.info("train_completion %s: %d train volumes (%s), %d test volumes", category, len(X), train_src, len(Xt))
    live = _live(out_dir)
    t0 = time.perf_counter()
    model = comp.train_completion_net(X, Y, stage_seed(base, "train_completion", category), cfg.iterations, cfg.batch_size,
                                      cfg.channels, cfg.lr, pos_weight=cfg.pos_weight, live=live, points=points,
                                      decoder_hidden=cfg.decoder_hidden, out_resolution=cfg.out_resolution,
                                      query_points=cfg.query_points, point_weight=cfg.point_weight)
    t_train = time.perf_counter() - t0

    def iou(x, oid, aff, pts_by, in_by):  # decoder IoU on the uniform points of the object's cube
        u = slice(cfg.n_near, None)
        return comp.point_iou(model, x.astype(np.float32), comp.true_to_pose(pts_by[oid][u], aff), in_by[oid][u])

    ious = {"estimated": [], "truth": []}
    for x, name, oid, aff in zip(Xt, names_t, ids_t, affs_t):
        ious[name].append(iou(x, oid, aff, pts_t, inside_t))
    train_iou = [iou(x, oid, aff, pts, inside) for x, oid, aff in zip(X[:32], ids[:32], affs[:32])]
    metrics = {"test_iou_estimated_pose": float(np.nanmean(ious["estimated"])) if ious["estimated"] else None,
               "test_iou_true_pose": float(np.nanmean(ious["truth"])) if ious["truth"] else None,
               "train_iou_subset": float(np.nanmean(train_iou)) if train_iou else None,
               "n_train_volumes": int(len(X)), "n_test_views": int(len(Xt) // 2),
               "train_views_source": train_src, "test_views_source": test_src,
               "train_seconds": t_train, "data_seconds": t_data}
    live.log_metric("test/iou_estimated_pose", metrics["test_iou_estimated_pose"] or 0.0, plot=False)
    live.end()
    save_model(out_dir / "model.pt", model, "completion", category,
               {"channels": cfg.channels, "features": comp.FEATURES, "decoder_hidden": cfg.decoder_hidden,
                "out_resolution": cfg.out_resolution}, cfg)
    write_json(metrics, out_dir / "metrics.json")
    return metrics
