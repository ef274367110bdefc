"""Matplotlib (Agg) PNG helpers: shaded meshes, grippers, point clouds, contact sheets.

Axes-level helpers draw into a given 3D axes (``draw_mesh``, ``draw_grippers``, ``draw_points``);
figure-level helpers write a PNG atomically (``save_mesh_grasps``, ``save_points``,
``save_contact_sheet``, ``save_image_grid``). PNGs carry no software/version metadata, so the
same inputs give the same bytes with the same matplotlib.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection  # noqa: E402

from fgcore.artifacts import atomic_path  # noqa: E402
from fgcore.viz.wire import gripper_segments, success_colors  # noqa: E402

log = logging.getLogger(__name__)

LIGHT = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
"""Direction towards the light used for Lambert shading (world frame)."""


def save_figure(fig, path: str | Path, dpi: int = 100) -> Path:
    """Save ``fig`` as PNG atomically (no metadata) and close it."""
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=dpi, metadata={"Software": None})
    plt.close(fig)
    return path


def shade(normals: np.ndarray, color: Sequence[float], ambient: float = 0.35) -> np.ndarray:
    """(F, 3) face normals and an RGB(A) colour -> (F, 4) Lambert-shaded RGBA (two-sided)."""
    c = np.asarray(color, dtype=np.float64)
    rgb, a = c[:3], (c[3] if len(c) > 3 else 1.0)
    lam = np.abs(np.asarray(normals, dtype=np.float64) @ LIGHT)
    k = ambient + (1 - ambient) * lam
    return np.concatenate([np.clip(k[:, None] * rgb, 0, 1), np.full((len(k), 1), a)], axis=1)


def draw_mesh(ax, mesh, color=(0.75, 0.75, 0.78, 1.0), max_faces: int = 6000, T: np.ndarray | None = None) -> None:
    """Draw a trimesh as a shaded triangle collection on a 3D axes (faces subsampled to ``max_faces``)."""
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces)
    if T is not None:
        v = v @ np.asarray(T)[:3, :3].T + np.asarray(T)[:3, 3]
    if len(f) > max_faces:
        idx = np.linspace(0, len(f) - 1, max_faces).astype(int)
        f = f[idx]
    tris = v[f]
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    coll = Poly3DCollection(tris, facecolors=shade(n, color), edgecolors="none", linewidths=0)
    ax.add_collection3d(coll)


def draw_grippers(ax, T_frame_gripper: np.ndarray, widths=None, colors=None, success=None, linewidth: float = 0.8) -> None:
    """Draw grippers as wire models; colours (N, 4), or green/red/grey from ``success`` (N,)."""
    seg = gripper_segments(T_frame_gripper, widths)
    n = len(seg)
    if colors is None:
        colors = success_colors(success, n)
    c = np.repeat(np.asarray(colors, dtype=np.float64).reshape(n, -1), 4, axis=0)
    ax.add_collection3d(Line3DCollection(seg.reshape(-1, 2, 3), colors=c, linewidths=linewidth))


def draw_points(ax, points: np.ndarray, color=(0.2, 0.45, 1.0, 1.0), size: float = 1.0, max_points: int = 20000) -> None:
    """Scatter (N, 3) points (evenly subsampled to ``max_points``)."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(p) > max_points:
        p = p[np.linspace(0, len(p) - 1, max_points).astype(int)]
    c = np.asarray(color, dtype=np.float64)
    ax.scatter(p[:, 0], p[:, 1], p[:, 2], s=size, c=c.reshape(1, -1) if c.ndim == 1 else c, depthshade=False, linewidths=0)


def set_equal(ax, points: np.ndarray, margin: float = 0.05) -> None:
    """Equal aspect 3D limits around (N, 3) points."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    p = p[np.isfinite(p).all(axis=1)]
    if len(p) == 0:
        return
    lo, hi = p.min(axis=0), p.max(axis=0)
    c, r = 0.5 * (lo + hi), 0.5 * float((hi - lo).max()) * (1 + margin) + 1e-6
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_zlim(c[2] - r, c[2] + r)
    ax.set_box_aspect((1, 1, 1))


def save_mesh_grasps(
    path: str | Path,
    mesh,
    T_obj_gripper: np.ndarray | None = None,
    widths=None,
    success=None,
    *,
    title: str | None = None,
    views: Sequence[tuple[float, float]] = ((25, -60), (60, 30)),
    max_grasps: int = 300,
    size: float = 4.0,
) -> Path:
    """PNG of a mesh with grippers coloured by success (green/red, grey unknown) from some views.

    Parameters
    ----------
    mesh : trimesh.Trimesh in the same frame as the grasps.
    T_obj_gripper : (N, 4, 4) poses or None; evenly subsampled to ``max_grasps``.
    widths, success : (N,) openings and verdicts (bool or None).
    views : (elevation, azimuth) in degrees, one panel each.
    """
    T = None if T_obj_gripper is None else np.asarray(T_obj_gripper).reshape(-1, 4, 4)
    w = None
    if T is not None and widths is not None:
        w = np.broadcast_to(np.asarray(widths, dtype=np.float64), (len(T),))
    s = None if success is None else np.asarray(success, dtype=object).reshape(-1)
    if T is not None and len(T) > max_grasps:
        idx = np.linspace(0, len(T) - 1, max_grasps).astype(int)
        T, w, s = T[idx], (None if w is None else w[idx]), (None if s is None else s[idx])
    fig = plt.figure(figsize=(size * len(views), size))
    pts = [np.asarray(mesh.vertices)]
    if T is not None and len(T):
        pts.append(gripper_segments(T, w).reshape(-1, 3))
    allp = np.concatenate(pts)
    for i, (elev, azim) in enumerate(views):
        ax = fig.add_subplot(1, len(views), i + 1, projection="3d")
        draw_mesh(ax, mesh)
        if T is not None and len(T):
            draw_grippers(ax, T, w, success=s)
        set_equal(ax, allp)
        ax.view_init(elev=elev, azim=azim)
        ax.set_axis_off()
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path)


def save_points(
    path: str | Path,
    clouds: Sequence[tuple[np.ndarray, Sequence[float], str]],
    *,
    title: str | None = None,
    views: Sequence[tuple[float, float]] = ((25, -60), (80, -90)),
    size: float = 4.0,
) -> Path:
    """PNG of several point clouds, each ((N, 3) points, RGBA colour, label), from some views."""
    fig = plt.figure(figsize=(size * len(views), size))
    allp = np.concatenate([np.asarray(p, dtype=np.float64).reshape(-1, 3) for p, _, _ in clouds] or [np.zeros((1, 3))])
    for i, (elev, azim) in enumerate(views):
        ax = fig.add_subplot(1, len(views), i + 1, projection="3d")
        for p, c, label in clouds:
            draw_points(ax, p, color=c)
            ax.plot([], [], "o", color=np.asarray(c)[:3], label=label)
        set_equal(ax, allp)
        ax.view_init(elev=elev, azim=azim)
        ax.set_axis_off()
        if i == 0 and any(lbl for _, _, lbl in clouds):
            ax.legend(loc="upper left", fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path)


def mask_crop(mask: np.ndarray, margin: float = 0.3, min_size: int = 24) -> tuple[slice, slice]:
    """(rows, cols) slices of the mask's bounding box grown by ``margin`` (whole image if empty)."""
    v, u = np.nonzero(mask)
    h, w = mask.shape
    if len(v) == 0:
        return slice(0, h), slice(0, w)
    cv, cu = 0.5 * (v.min() + v.max()), 0.5 * (u.min() + u.max())
    half = 0.5 * max(v.max() - v.min(), u.max() - u.min(), min_size) * (1 + 2 * margin)
    r0, r1 = int(max(0, np.floor(cv - half))), int(min(h, np.ceil(cv + half) + 1))
    c0, c1 = int(max(0, np.floor(cu - half))), int(min(w, np.ceil(cu + half) + 1))
    return slice(r0, r1), slice(c0, c1)


def save_contact_sheet(
    path: str | Path,
    depths: Sequence[np.ndarray],
    masks: Sequence[np.ndarray | None] | None = None,
    titles: Sequence[str] | None = None,
    *,
    ncols: int = 4,
    vmax: float | None = None,
    tile: float = 3.0,
    crops: bool = False,
) -> Path:
    """PNG grid of depth images (turbo colour map, no-return pixels black), mask outlined in white.

    Parameters
    ----------
    depths : (H, W) float32 metres each.
    masks : (H, W) bool each, or None; drawn as a white contour.
    titles : one per image.
    vmax : colour scale top (m) of full frames; default the 99th percentile of valid depth.
    crops : add, after each full frame, a tile cropped around its mask with its own colour scale
        (``ncols`` then counts tiles, so use an even number).
    """
    n = len(depths)
    if n == 0:
        raise ValueError("save_contact_sheet: no images")
    tiles: list[tuple[np.ndarray, np.ndarray | None, str | None, float | None, float | None]] = []
    valid = [d[np.isfinite(d) & (d > 0)] for d in depths]
    allv = np.concatenate(valid) if any(len(v) for v in valid) else np.ones(1)
    lo = float(np.percentile(allv, 1))
    hi = float(np.percentile(allv, 99)) if vmax is None else float(vmax)
    for i in range(n):
        m = None if masks is None else masks[i]
        t = None if titles is None else titles[i]
        tiles.append((depths[i], m, t, lo, hi))
        if crops and m is not None:
            rs, cs = mask_crop(m)
            dc, mc = depths[i][rs, cs], m[rs, cs]
            vals = dc[mc & np.isfinite(dc) & (dc > 0)]
            clo, chi = (float(vals.min()) - 0.01, float(vals.max()) + 0.01) if len(vals) else (lo, hi)
            tiles.append((dc, mc, f"crop {clo:.2f}-{chi:.2f} m", clo, chi))
    nt = len(tiles)
    ncols = max(1, min(ncols, nt))
    nrows = int(np.ceil(nt / ncols))
    h, w = depths[0].shape
    fig, axes = plt.subplots(nrows, ncols, figsize=(tile * ncols, tile * nrows * h / w + 0.3 * nrows), squeeze=False)
    cmap = plt.get_cmap("turbo").with_extremes(bad="black")
    for i, ax in enumerate(axes.reshape(-1)):
        ax.set_axis_off()
        if i >= nt:
            continue
        d, m, t, vlo, vhi = tiles[i]
        img = np.where(np.isfinite(d) & (d > 0), d, np.nan)
        ax.imshow(img, cmap=cmap, vmin=vlo, vmax=vhi, interpolation="nearest")
        if m is not None and m.any() and not m.all():
            ax.contour(m.astype(float), levels=[0.5], colors="white", linewidths=0.6)
        if t:
            ax.set_title(t, fontsize=7)
    # fixed margins: tight_layout costs seconds with many image axes
    fig_h = tile * nrows * h / w + 0.3 * nrows
    fig.subplots_adjust(left=0.005, right=0.995, bottom=0.005, top=1 - 0.25 / fig_h, wspace=0.04, hspace=0.3 / (tile * h / w))
    return save_figure(fig, path)


def save_image_grid(path: str | Path, images: Sequence[np.ndarray], titles: Sequence[str] | None = None, *, ncols: int = 4, tile: float = 3.0) -> Path:
    """PNG grid of RGB(A) images (H, W, 3|4) in [0, 1] or uint8, e.g. renders of objects."""
    n = len(images)
    if n == 0:
        raise ValueError("save_image_grid: no images")
    ncols = max(1, min(ncols, n))
    nrows = int(np.ceil(n / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(tile * ncols, tile * nrows), squeeze=False)
    for i, ax in enumerate(axes.reshape(-1)):
        ax.set_axis_off()
        if i < n:
            ax.imshow(images[i])
            if titles is not None:
                ax.set_title(titles[i], fontsize=7)
    fig.tight_layout()
    return save_figure(fig, path)
