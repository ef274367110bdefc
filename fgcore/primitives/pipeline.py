"""The work of the ``fit_primitives`` and ``train_segmentation`` stages, per category.

``fit_category``: SDF samples of every accepted shape, the sphere auto-decoder over the training
shapes, the frozen-decoder fit of the test shapes, closest-primitive labels of surface points,
metrics and the colour-coded PNG, all written into one output folder atomically.
``train_category``: the segmentation net on those labels, evaluated on the test shapes.
Shapes that cannot be sampled or whose fit diverges are recorded (``shapes.parquet``) and skipped.
"""

from __future__ import annotations

import logging
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import torch
from tqdm import tqdm

from fgcore.artifacts import (
    SIDECARS,
    atomic_dir,
    fixed_list_to_numpy,
    read_table,
    require,
    vectors_to_arrow,
    write_json,
    write_table,
)
from fgcore.config import BaseConfig, rng, stage_seed
from fgcore.dataset.objects import keypoints as object_keypoints, load_mesh as load_object_mesh, read_objects
from fgcore.errors import FuncGraspError
from fgcore.geometry.sampling import sample_surface
from fgcore.lazy import lazy
from fgcore.primitives import model as M
from fgcore.primitives.config import FitPrimitivesConfig, TrainSegmentationConfig
from fgcore.primitives.infer import centres_from_labels, primitive_centres
from fgcore.primitives.metrics import centre_error, correspondence_score
from fgcore.primitives.model import closest_primitive
from fgcore.primitives.plot import plot_primitives
from fgcore.primitives.sdf import ShapeSkipped, sample_sdf
from fgcore.primitives.segnet import LabelledCloud, SegNetSpec, accuracy, save_segnet, train_segnet
from fgcore.schemas import SHAPES_SCHEMA, PRIMITIVES_SCHEMA, LABELS_SCHEMA  # noqa: F401 (re-exported)

log = logging.getLogger(__name__)

dvclive = lazy("dvclive")


def _set_threads(base: BaseConfig) -> None:
    torch.set_num_threads(base.threads)


def category_rows(objects: pa.Table, category: str) -> list[dict[str, Any]]:
    """Accepted rows of a category (train and test) in table order; none is a one-line error."""
    rows = [r for r in objects.to_pylist() if r["category"] == category and r["mesh_path"] is not None]
    if not any(r["split"] == "train" for r in rows):
        raise FuncGraspError(f"objects.parquet: no accepted training shapes of category {category!r}")
    return rows


def _sample_all(rows, load_mesh, base, cfg, category):
    samples, meshes, status = {}, {}, {}
    for row in tqdm(rows, desc=f"sdf samples {category}", leave=False, mininterval=2.0):
        oid = row["object_id"]
        try:
            mesh = load_mesh(row)
            samples[oid] = sample_sdf(
                mesh, rng(base, "fit_primitives", category, oid, "sdf"), cfg.n_near, cfg.n_uniform,
                cfg.sigma_near, cfg.sigma_far, cfg.cube, name=oid, min_area=cfg.min_area,
            )
            meshes[oid] = mesh
        except (ShapeSkipped, FuncGraspError) as exc:
            log.warning("skipping %s: %s", oid, exc)
            status[oid] = ("skipped", str(exc))
    return samples, meshes, status


def _label_shape(mesh, spheres_norm, scale, base, category, oid, cfg):
    pts, _ = sample_surface(mesh, cfg.label_points, int(rng(base, "fit_primitives", category, oid, "labels").integers(2**31)))
    labels, _ = closest_primitive(pts / scale, spheres_norm)
    return pts.astype(np.float32), labels


def _usable_ids(rows, samples, cfg: FitPrimitivesConfig, category: str) -> tuple[dict[str, str], list[str], list[str]]:
    """({object_id: split}, training ids, test ids): sampled shapes in table order, training ids capped."""
    split = {r["object_id"]: r["split"] for r in rows}
    train_ids = [r["object_id"] for r in rows if r["split"] == "train" and r["object_id"] in samples]
    if cfg.max_train_shapes is not None:
        train_ids = train_ids[: cfg.max_train_shapes]
    test_ids = [r["object_id"] for r in rows if r["split"] == "test" and r["object_id"] in samples]
    if len(train_ids) == 0:
        raise FuncGraspError(f"fit_primitives: no usable training shapes of category {category!r}")
    return split, train_ids, test_ids


def _fit_spheres(samples, train_ids, test_ids, cfg: FitPrimitivesConfig, seed: int, category: str):
    """The auto-decoder on the training shapes, then frozen-decoder latents of the test shapes.

    Returns (decoder, train latents (n_train, latent_dim), loss history,
    {object_id: (n_spheres, 4) spheres (centre xyz, radius) in the normalised canonical frame}).
    """
    decoder, train_lat, hist = M.fit_autodecoder([samples[i] for i in train_ids], cfg, seed)
    log.info("%s: decoder fitted on %d shapes, loss %.4f -> %.4f", category, len(train_ids), hist[0], hist[-1])
    spheres = dict(zip(train_ids, M.decode(decoder, train_lat)))
    if test_ids:
        test_lat, _ = M.fit_latents(decoder, [samples[i] for i in test_ids], cfg, seed + 1)
        spheres.update(zip(test_ids, M.decode(decoder, test_lat)))
    return decoder, train_lat, hist, spheres


def _fit_quality(spheres, samples, fitted: list[str], cfg: FitPrimitivesConfig, status: dict) -> dict[str, dict[str, float]]:
    """{object_id: {error name: value}} of the fitted shapes; diverged shapes are added to ``status``."""
    errs = M.shape_errors([spheres[i] for i in fitted], [samples[i] for i in fitted], cfg)
    quality = {oid: {k: float(errs[k][n]) for k in errs} for n, oid in enumerate(fitted)}
    for oid in fitted:
        e = quality[oid]["near_l1"]
        if not np.isfinite(e) or e > cfg.max_error or not np.isfinite(spheres[oid]).all():
            status[oid] = ("diverged", f"{oid}: near-surface SDF error {e:.4g} exceeds max_error {cfg.max_error:g}")
            log.warning("%s", status[oid][1])
    return quality


def _label_all(ok, samples, meshes, spheres, split, base: BaseConfig, cfg: FitPrimitivesConfig, category: str) -> dict[str, Any]:
    """Closest-primitive labels of every usable shape, as column lists for the two tables.

    Per shape: ``label_points`` surface points (N, 3) (metric canonical frame) and their labels,
    the Mean Shift surface centre of each label (n_spheres, 3) and the spheres scaled to metres.
    Returns {"labels", "prims", "vecs": column lists; "surface_centres", "surfaces" (N, 3)
    float64, "n_present": {object_id: ...}}.
    """
    label_rows: dict[str, list] = {k: [] for k in ("object_id", "split", "x", "y", "z", "label")}
    prim_rows: dict[str, list] = {k: [] for k in ("object_id", "split", "primitive", "radius", "radius_norm", "n_points")}
    prim_vec: dict[str, list] = {"centre": [], "centre_norm": [], "surface_centre": []}
    surface_centres, surfaces, n_present = {}, {}, {}
    for oid in ok:
        s = samples[oid].scale
        pts, lab = _label_shape(meshes[oid], spheres[oid], s, base, category, oid, cfg)
        counts = np.bincount(lab, minlength=cfg.n_spheres)
        n_present[oid] = int((counts > 0).sum())
        sc, _ = centres_from_labels(pts, lab, cfg.n_spheres, cfg.bandwidth)
        surface_centres[oid], surfaces[oid] = sc, pts.astype(np.float64)
        _append_labels(label_rows, oid, split[oid], pts, lab)
        _append_primitives(prim_rows, prim_vec, oid, split[oid], spheres[oid], s, counts, sc, cfg.n_spheres)
    return {"labels": label_rows, "prims": prim_rows, "vecs": prim_vec, "surface_centres": surface_centres,
            "surfaces": surfaces, "n_present": n_present}


def _append_labels(label_rows: dict[str, list], oid: str, split: str, pts: np.ndarray, lab: np.ndarray) -> None:
    """Append one shape's (N, 3) float32 labelled points and (N,) labels to the labels columns."""
    n = len(pts)
    label_rows["object_id"] += [oid] * n
    label_rows["split"] += [split] * n
    for c, k in enumerate("xyz"):
        label_rows[k].append(pts[:, c])
    label_rows["label"].append(lab.astype(np.int16))


def _append_primitives(prim_rows: dict[str, list], prim_vec: dict[str, list], oid: str, split: str, sph: np.ndarray,
                       s: float, counts: np.ndarray, sc: np.ndarray, n_spheres: int) -> None:
    """Append one shape's spheres to the primitives columns.

    sph : (n_spheres, 4) normalised spheres; s : the shape's bbox diagonal (m); counts : (n_spheres,)
    labelled points per sphere; sc : (n_spheres, 3) surface centres (metric canonical frame).
    """
    prim_rows["object_id"] += [oid] * n_spheres
    prim_rows["split"] += [split] * n_spheres
    prim_rows["primitive"].append(np.arange(n_spheres, dtype=np.int16))
    prim_rows["radius"].append(sph[:, 3] * s)
    prim_rows["radius_norm"].append(sph[:, 3])
    prim_rows["n_points"].append(counts.astype(np.int32))
    prim_vec["centre"].append(sph[:, :3] * s)
    prim_vec["centre_norm"].append(sph[:, :3])
    prim_vec["surface_centre"].append(sc)


def _cat(v, dtype=None):
    """The concatenation of a column's per-shape arrays, cast to ``dtype`` when given."""
    return np.concatenate(v).astype(dtype) if dtype else np.concatenate(v)


def _labels_table(label_rows: dict[str, list]) -> pa.Table:
    """The ``labels.parquet`` table (one row per labelled point, float32 xyz, int16 label)."""
    return pa.table(
        {
            "object_id": pa.array(label_rows["object_id"], pa.string()),
            "split": pa.array(label_rows["split"], pa.string()),
            **{k: pa.array(_cat(label_rows[k], np.float32)) for k in "xyz"},
            "label": pa.array(_cat(label_rows["label"], np.int16)),
        }
    )


def _primitives_table(prim_rows: dict[str, list], prim_vec: dict[str, list]) -> pa.Table:
    """The ``primitives.parquet`` table (one row per sphere of each usable shape)."""
    return pa.table(
        {
            "object_id": pa.array(prim_rows["object_id"], pa.string()),
            "split": pa.array(prim_rows["split"], pa.string()),
            "primitive": pa.array(_cat(prim_rows["primitive"], np.int16)),
            "centre": vectors_to_arrow(_cat(prim_vec["centre"])),
            "radius": pa.array(_cat(prim_rows["radius"], np.float64)),
            "centre_norm": vectors_to_arrow(_cat(prim_vec["centre_norm"])),
            "radius_norm": pa.array(_cat(prim_rows["radius_norm"], np.float64)),
            "n_points": pa.array(_cat(prim_rows["n_points"], np.int32)),
            "surface_centre": vectors_to_arrow(_cat(prim_vec["surface_centre"])),
        }
    )


def _shapes_table(rows, split, status, fitted, samples, quality, n_present) -> dict[str, list]:
    """The ``shapes.parquet`` columns: every row of the category with its status and fit quality."""
    all_ids = [r["object_id"] for r in rows]
    return {
        "object_id": all_ids,
        "split": [split[i] for i in all_ids],
        "status": [status[i][0] if i in status else ("ok" if i in fitted else "unused") for i in all_ids],
        "reason": [status[i][1] if i in status else None for i in all_ids],
        "scale": [samples[i].scale if i in samples else None for i in all_ids],
        "near_l1_m": [quality[i]["near_l1"] * samples[i].scale if i in quality else None for i in all_ids],
        "sign_acc": [quality[i]["sign_acc"] if i in quality else None for i in all_ids],
        "iou": [quality[i]["iou"] if i in quality else None for i in all_ids],
        "n_present": [n_present.get(i) for i in all_ids],
    }


def _fit_metrics(ok_train, ok_test, ok, status, samples, quality, n_present, hist) -> dict[str, Any]:
    """Counts and mean fit errors over the usable training / test shapes (``metrics.json`` order)."""

    def mean_over(ids, key, scale=False):
        v = [quality[i][key] * (samples[i].scale if scale else 1.0) for i in ids if i in quality]
        return float(np.mean(v)) if v else float("nan")

    return {
        "n_train": len(ok_train),
        "n_test": len(ok_test),
        "n_skipped": sum(1 for v in status.values() if v[0] == "skipped"),
        "n_diverged": sum(1 for v in status.values() if v[0] == "diverged"),
        "train_near_l1_m": mean_over(ok_train, "near_l1", True),
        "test_near_l1_m": mean_over(ok_test, "near_l1", True),
        "train_near_l1_norm": mean_over(ok_train, "near_l1"),
        "test_near_l1_norm": mean_over(ok_test, "near_l1"),
        "train_sign_acc": mean_over(ok_train, "sign_acc"),
        "test_sign_acc": mean_over(ok_test, "sign_acc"),
        "train_iou": mean_over(ok_train, "iou"),
        "test_iou": mean_over(ok_test, "iou"),
        "present_primitives_mean": float(np.mean([n_present[i] for i in ok])),
        "final_loss": float(np.mean(hist[-50:])),
    }


def fit_category(
    base: BaseConfig,
    cfg: FitPrimitivesConfig,
    category: str,
    objects: pa.Table,
    load_mesh: Callable[[Mapping[str, Any]], Any],
    out_dir: str | Path,
    keypoints: Mapping[str, dict] | None = None,
) -> dict:
    """Fit the category's sphere auto-decoder and write everything into ``out_dir`` (atomically).

    Parameters
    ----------
    objects : the ``objects/v1`` table; rows of ``category`` with a mesh are used by split.
    load_mesh : row -> canonical trimesh (``fgcore.dataset.objects.load_mesh``).
    keypoints : object_id -> {name: (3,)} canonical keypoints for the correspondence score (None: skipped).

    Returns
    -------
    The metrics dict also written to ``out_dir/metrics.json``.
    """
    _set_threads(base)
    t0 = time.perf_counter()
    rows = category_rows(objects, category)
    samples, meshes, status = _sample_all(rows, load_mesh, base, cfg, category)
    split, train_ids, test_ids = _usable_ids(rows, samples, cfg, category)
    seed = stage_seed(base, "fit_primitives", category)
    decoder, train_lat, hist, spheres = _fit_spheres(samples, train_ids, test_ids, cfg, seed, category)
    fitted = train_ids + test_ids
    quality = _fit_quality(spheres, samples, fitted, cfg, status)
    ok = [oid for oid in fitted if oid not in status]
    lab = _label_all(ok, samples, meshes, spheres, split, base, cfg, category)
    if not ok:
        raise FuncGraspError(f"fit_primitives: every shape of category {category!r} was skipped or diverged")
    labels_table = _labels_table(lab["labels"])
    prim_table = _primitives_table(lab["prims"], lab["vecs"])
    shapes_table = _shapes_table(rows, split, status, fitted, samples, quality, lab["n_present"])
    ok_train = [i for i in ok if split[i] == "train"]
    ok_test = [i for i in ok if split[i] == "test"]
    metrics = _fit_metrics(ok_train, ok_test, ok, status, samples, quality, lab["n_present"], hist)
    surfaces = lab["surfaces"]
    if keypoints is not None and len(ok_test) >= 2:
        kp = {i: keypoints[i] for i in ok_test if i in keypoints}
        sc = {i: lab["surface_centres"][i] for i in ok_test}
        metrics["correspondence_test"] = correspondence_score(sc, kp, {i: surfaces[i] for i in ok_test}, {i: samples[i].scale for i in ok_test})
    tables = (labels_table, prim_table, shapes_table)
    shown = (ok_train[: max(1, cfg.plot_instances // 2)] + ok_test)[: cfg.plot_instances]
    _write_fit(out_dir, decoder, cfg, train_ids, train_lat, tables, metrics, shown, split, surfaces, category)
    log.info("%s: fit_primitives done in %.1f s", category, time.perf_counter() - t0)
    return metrics


def _write_fit(out_dir, decoder, cfg: FitPrimitivesConfig, train_ids, train_lat, tables, metrics, shown, split, surfaces,
               category: str) -> None:
    """Write decoder.pt, the three tables, metrics.json and primitives.png (of ``shown``) atomically."""
    labels_table, prim_table, shapes_table = tables
    with atomic_dir(out_dir, SIDECARS) as tmp:
        M.save_decoder(tmp / "decoder.pt", decoder, cfg, train_ids, train_lat)
        write_table(labels_table, LABELS_SCHEMA, tmp / "labels.parquet")
        write_table(prim_table, PRIMITIVES_SCHEMA, tmp / "primitives.parquet")
        write_table(shapes_table, SHAPES_SCHEMA, tmp / "shapes.parquet")
        write_json(metrics, tmp / "metrics.json")
        panels = [(f"{i} ({split[i]})", surfaces[i], _labels_of(labels_table, i)) for i in shown]
        plot_primitives(panels, tmp / "primitives.png", cfg.n_spheres, f"{category}: auto-decoder primitives (same colour = same sphere)")


def _labels_of(table: pa.Table, oid: str) -> np.ndarray:
    sub = table.filter(pc.equal(table.column("object_id"), oid))
    return sub.column("label").to_numpy().astype(np.int64)


def read_labelled_clouds(fit_dir: str | Path) -> dict[str, Any]:
    """The fit_primitives labels as {object_id: LabelledCloud} plus splits and sphere parameters."""
    fit_dir = Path(fit_dir)
    labels = read_table(fit_dir / "labels.parquet", LABELS_SCHEMA)
    prims = read_table(fit_dir / "primitives.parquet", PRIMITIVES_SCHEMA)
    ids = labels.column("object_id").to_numpy(zero_copy_only=False)
    split = labels.column("split").to_numpy(zero_copy_only=False)
    xyz = np.stack([labels.column(k).to_numpy() for k in "xyz"], axis=1)
    lab = labels.column("label").to_numpy().astype(np.int64)
    clouds, splits = {}, {}
    order, starts = np.unique(ids, return_index=True)
    for oid in sorted(order, key=lambda o: starts[list(order).index(o)]):
        m = ids == oid
        clouds[oid] = LabelledCloud(oid, xyz[m].astype(np.float32), lab[m])
        splits[oid] = str(split[m][0])
    pid = prims.column("object_id").to_numpy(zero_copy_only=False)
    centres = fixed_list_to_numpy(prims.column("centre"), 3)
    sphere_centres = {oid: centres[pid == oid] for oid in clouds}
    return {"clouds": clouds, "splits": splits, "sphere_centres": sphere_centres}


def train_category(
    base: BaseConfig,
    cfg: TrainSegmentationConfig,
    category: str,
    fit_dir: str | Path,
    out_dir: str | Path,
    keypoints: Mapping[str, dict] | None = None,
) -> dict:
    """Train the segmentation net on ``fit_dir``'s labels, evaluate on its test shapes, write ``out_dir``.

    Metrics: ``test_accuracy`` (per-point labels vs the auto-decoder's own fit of the test shapes),
    ``centre_error_m`` (``primitive_centres`` vs Mean Shift on the auto-decoder labels of the same
    points, mean over labels present in both), ``centre_to_sphere_m`` (vs the fitted sphere
    centres), ``missing_share`` / ``spurious_share``, and ``correspondence`` (see
    ``fgcore.primitives.metrics``) with the predicted centres.
    """
    _set_threads(base)
    t0 = time.perf_counter()
    data = read_labelled_clouds(fit_dir)
    clouds, splits = data["clouds"], data["splits"]
    train = [c for oid, c in clouds.items() if splits[oid] == "train"]
    test = [c for oid, c in clouds.items() if splits[oid] == "test"]
    n_labels = int(len(next(iter(data["sphere_centres"].values()))))
    spec = SegNetSpec(n_labels=n_labels, width=cfg.width, k=cfg.k, n_points=cfg.n_points, bandwidth=cfg.bandwidth)
    seed = stage_seed(base, "train_segmentation", category)
    with atomic_dir(out_dir, SIDECARS) as tmp:
        live = dvclive.Live(str(tmp / "dvclive"), save_dvc_exp=False, dvcyaml=None, report=None)

        def callback(step: int, loss: float, model) -> None:
            if (step + 1) % cfg.log_every == 0 or step + 1 == cfg.iterations:  # the last step too: always a curve
                live.step = step + 1  # dvclive's x axis = optimiser steps
                live.log_metric("train/loss", loss)
                if (step + 1) % cfg.eval_every == 0 or step + 1 == cfg.iterations:
                    live.log_metric("test/accuracy", accuracy(model, test, cfg.n_points, seed + 7))

        model, hist = train_segnet(train, spec, cfg.iterations, cfg.batch_size, cfg.lr, cfg.noise, seed, callback)
        live.end()
        metrics: dict[str, Any] = {
            "train_accuracy": accuracy(model, train[: max(1, len(test))], cfg.n_points, seed + 5),
            "test_accuracy": accuracy(model, test, cfg.n_points, seed + 6),
            "final_loss": float(np.mean(hist[-50:])),
            "n_train": len(train),
            "n_test": len(test),
        }
        ce, cs, pred_centres, surfaces, scales, panels = [], [], {}, {}, {}, []
        sub_rng = np.random.default_rng(seed + 9)
        for c in test:
            pick = np.sort(sub_rng.choice(len(c.points), min(cfg.n_points, len(c.points)), replace=False))
            pts = c.points[pick].astype(np.float64)
            with torch.no_grad():
                centres, lab = primitive_centres(model, pts, seed=0)
            ref, _ = centres_from_labels(pts, c.labels[pick], n_labels, cfg.bandwidth)
            ce.append(centre_error(centres, ref))
            cs.append(centre_error(centres, data["sphere_centres"][c.object_id]))
            pred_centres[c.object_id], surfaces[c.object_id] = centres, pts
            scales[c.object_id] = float(np.linalg.norm(pts.max(0) - pts.min(0)))
            panels.append((c.object_id, pts, lab))
        if ce:
            metrics["centre_error_m"] = float(np.nanmean([e["error_m"] for e in ce]))
            metrics["centre_to_sphere_m"] = float(np.nanmean([e["error_m"] for e in cs]))
            metrics["missing_share"] = float(np.nanmean([e["missing"] for e in ce]))
            metrics["spurious_share"] = float(np.nanmean([e["spurious"] for e in ce]))
            metrics["present_labels_mean"] = float(np.mean([e["n_pred"] for e in ce]))
        if keypoints is not None and len(test) >= 2:
            kp = {oid: keypoints[oid] for oid in pred_centres if oid in keypoints}
            metrics["correspondence"] = correspondence_score(pred_centres, kp, surfaces, scales)
        save_segnet(tmp / "model.pt", model, {"train_segmentation": asdict(cfg), "category": category})
        write_json(metrics, tmp / "metrics.json")
        plot_primitives(panels[:6], tmp / "segmentation.png", n_labels, f"{category}: predicted primitive labels on test shapes")
    log.info("%s: train_segmentation done in %.1f s", category, time.perf_counter() - t0)
    return metrics


def _objects_and_keypoints(objects_path: str | Path, category: str) -> tuple[pa.Table, dict[str, dict]]:
    table = read_objects(require(objects_path, "augment"))
    kp = {r["object_id"]: object_keypoints(r) for r in table.to_pylist() if r["category"] == category}
    return table, kp


def run_fit_primitives(base: BaseConfig, cfg: FitPrimitivesConfig, category: str, objects_path: str | Path, out_dir: str | Path,
                       root: str | Path = ".") -> dict:
    """The ``fit_primitives`` stage: read objects.parquet and its meshes, ``fit_category``, write ``out_dir``."""
    base.category(category)  # an unknown name is a one-line error naming the registry
    table, kp = _objects_and_keypoints(objects_path, category)
    return fit_category(base, cfg, category, table, lambda row: load_object_mesh(row, root), out_dir, kp)


def run_train_segmentation(
    base: BaseConfig, cfg: TrainSegmentationConfig, category: str, objects_path: str | Path, fit_dir: str | Path, out_dir: str | Path
) -> dict:
    """The ``train_segmentation`` stage: the fit_primitives labels of ``category`` -> ``train_category``."""
    base.category(category)
    _, kp = _objects_and_keypoints(objects_path, category)
    require(Path(fit_dir) / "labels.parquet", f"fit_primitives@{category}")
    return train_category(base, cfg, category, fit_dir, out_dir, kp)
