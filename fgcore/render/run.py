"""The ``render`` stage: table-top views of every accepted object, written as a camera recording.

Reads ``artifacts/augment/objects.parquet`` and the canonical meshes, renders
``views_per_object`` (train) / ``test_views_per_object`` (test) views of each accepted object of
the configured categories, and writes into ``artifacts/render/`` (atomically, as one folder):

- ``views.mcap``: the recording (fgcore.views format), view k at k * 100 ms;
- ``views.parquet``: the ``views/v1`` index, one row per view in recording order;
- ``contact_sheet.png``: depth images of some views, object mask outlined;
- ``metrics.json``: counts and mask statistics per category and split.

Each object's views come from its own generator ``rng(base, "render", object_id)``, so an
object's views do not depend on the other objects or on the number of worker processes.
"""

from __future__ import annotations

import logging
import multiprocessing
from pathlib import Path
from typing import Any, Iterator

import numpy as np
from tqdm import tqdm

from fgcore.artifacts import atomic_dir, require, write_json, write_table
from fgcore.config import BaseConfig, rng
from fgcore.dataset.objects import accepted, load_mesh, read_objects
from fgcore.errors import FuncGraspError
from fgcore.lazy import lazy
from fgcore.render.config import RenderConfig
from fgcore.render.render import render_object_views
from fgcore.views import VIEW_PERIOD_NS, VIEWS_SCHEMA, View, index_row, views_table, write_views

log = logging.getLogger(__name__)

plots = lazy("fgcore.viz.plots")

OBJECTS_PATH = "artifacts/augment/objects.parquet"
"""Where the augment stage writes the objects table (relative to the repository root)."""


def select_objects(table, base: BaseConfig, cfg: RenderConfig) -> list[dict[str, Any]]:
    """Accepted rows of the base categories, sorted by (category order, object_id), at most
    ``cfg.max_objects`` per category when it is non-zero."""
    rows = []
    for cat in base.categories:
        rs = sorted(accepted(table, category=cat), key=lambda r: r["object_id"])
        rows += rs[: cfg.max_objects] if cfg.max_objects else rs
    return rows


def n_views(row: dict[str, Any], cfg: RenderConfig) -> int:
    """Views to render for an object row: the test count for test objects."""
    return cfg.test_views_per_object if row.get("split") == "test" else cfg.views_per_object


def cloud_stats(err: np.ndarray) -> dict[str, float]:
    """Partial-cloud accuracy of one view from its (N,) point-to-surface distances (m)."""
    if len(err) == 0:
        return {"median_mm": float("nan"), "p95_mm": float("nan"), "outliers_1cm": float("nan")}
    return {
        "median_mm": float(np.median(err) * 1000),
        "p95_mm": float(np.percentile(err, 95) * 1000),
        "outliers_1cm": float(np.mean(err > 0.01)),
    }


def _render_row(job: tuple[dict[str, Any], BaseConfig, RenderConfig, str]) -> tuple[list[View], list[dict[str, float]]]:
    row, base, cfg, root = job
    mesh = load_mesh(row, root=root)
    errors: list[np.ndarray] = []
    views = render_object_views(
        mesh, n_views(row, cfg), cfg, rng(base, "render", row["object_id"]),
        object_id=row["object_id"], category=row["category"], split=row.get("split"), nthreads=1, errors=errors,
    )
    return views, [cloud_stats(e) for e in errors]


def render_rows(rows: list[dict[str, Any]], base: BaseConfig, cfg: RenderConfig, root: str | Path = ".",
                workers: int = 1) -> Iterator[tuple[View, dict[str, float]]]:
    """(view, partial-cloud accuracy) of all ``rows`` in row order, by ``workers`` forked processes."""
    jobs = [(row, base, cfg, str(root)) for row in rows]
    bar = tqdm(total=len(jobs), desc="render", unit="obj", disable=None)
    if workers <= 1 or len(jobs) <= 1:
        for job in jobs:
            yield from zip(*_render_row(job))
            bar.update()
    else:
        ctx = multiprocessing.get_context("fork")
        with ctx.Pool(workers) as pool:
            for views, stats in pool.imap(_render_row, jobs, chunksize=1):
                yield from zip(views, stats)
                bar.update()
    bar.close()


def sheet_objects(rows: list[dict[str, Any]], n: int) -> list[str]:
    """Object ids for the contact sheet: about n / n_categories per category, evenly spaced."""
    by_cat: dict[str, list[str]] = {}
    for r in rows:
        by_cat.setdefault(r["category"], []).append(r["object_id"])
    per = max(1, -(-n // max(1, len(by_cat))))
    out: list[str] = []
    for ids in by_cat.values():
        idx = np.unique(np.linspace(0, len(ids) - 1, min(per, len(ids))).round().astype(int))
        out += [ids[i] for i in idx]
    return out[:n]


def summary(index: list[dict[str, Any]], accuracy: list[dict[str, float]] | None = None) -> dict[str, Any]:
    """Deterministic counts: views per split and category, mask pixels, valid-depth fraction and,
    with ``accuracy`` (one ``cloud_stats`` per view), the partial clouds' distance to the true
    surface: median over views of the per-view median and 95th percentile (mm), and the mean
    fraction of points more than 1 cm off."""
    out: dict[str, Any] = {"n_views": len(index), "n_objects": len({r["object_id"] for r in index})}
    groups: dict[str, list[dict[str, Any]]] = {}
    accs: dict[str, list[dict[str, float]]] = {}
    for i, r in enumerate(index):
        groups.setdefault(f"{r['category']}/{r['split']}", []).append(r)
        if accuracy is not None:
            accs.setdefault(f"{r['category']}/{r['split']}", []).append(accuracy[i])
    for key, rs in sorted(groups.items()):
        m = np.array([r["n_mask_pixels"] for r in rs], dtype=np.float64)
        v = np.array([r["n_valid_mask_pixels"] for r in rs], dtype=np.float64)
        out[key] = {
            "n_views": len(rs),
            "mask_pixels_mean": float(m.mean()),
            "mask_pixels_min": int(m.min()),
            "valid_depth_in_mask": float(v.sum() / max(m.sum(), 1)),
        }
        if key in accs:
            a = accs[key]
            out[key]["cloud_error_median_mm"] = float(np.nanmedian([x["median_mm"] for x in a]))
            out[key]["cloud_error_p95_mm"] = float(np.nanmedian([x["p95_mm"] for x in a]))
            out[key]["cloud_outliers_1cm"] = float(np.nanmean([x["outliers_1cm"] for x in a]))
    return out


def run_render(base: BaseConfig, cfg: RenderConfig, out_dir: str | Path = "artifacts/render", objects_path: str | Path = OBJECTS_PATH,
               root: str | Path = ".") -> dict[str, Any]:
    """Render every selected object and write the stage outputs atomically; returns the summary."""
    table = read_objects(require(objects_path, "augment"))
    rows = select_objects(table, base, cfg)
    if not rows:
        raise FuncGraspError(f"{objects_path}: no accepted objects of categories {', '.join(base.categories)}")
    log.info("rendering %d objects (%d views)", len(rows), sum(n_views(r, cfg) for r in rows))
    index: list[dict[str, Any]] = []
    accuracy: list[dict[str, float]] = []
    wanted = set(sheet_objects(rows, cfg.contact_sheet_views))
    sheet: list[View] = []

    def stream() -> Iterator[View]:
        for k, (view, acc) in enumerate(render_rows(rows, base, cfg, root, workers=base.threads)):
            view.log_time_ns = k * VIEW_PERIOD_NS
            index.append(index_row(view, k))
            accuracy.append(acc)
            if view.object_id in wanted and view.view_id.endswith("/0"):
                sheet.append(view)
            yield view

    with atomic_dir(out_dir) as tmp:
        write_views(tmp / "views.mcap", stream(), depth_encoding=cfg.depth_encoding, depth_margin_px=cfg.depth_margin_px)
        write_table(views_table(index), VIEWS_SCHEMA, tmp / "views.parquet")
        plots.save_contact_sheet(
            tmp / "contact_sheet.png",
            [v.depth for v in sheet],
            [v.mask for v in sheet],
            [f"{v.view_id} ({v.split})" for v in sheet],
            ncols=6,
            crops=True,
        )
        stats = summary(index, accuracy)
        write_json(stats, tmp / "metrics.json")
    return stats
