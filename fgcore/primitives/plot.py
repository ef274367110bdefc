"""Colour-coded primitives on several instances (the paper's qualitative figure): same colour = same label."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from fgcore.artifacts import atomic_path
from fgcore.lazy import lazy

mcolors = lazy("matplotlib.colors")
plt = lazy("matplotlib.pyplot")


def label_colours(n_labels: int) -> np.ndarray:
    """(n_labels, 3) RGB in [0, 1]: a fixed, shuffled hue wheel so neighbouring labels differ."""
    order = np.random.default_rng(12345).permutation(n_labels)
    hue = (order / n_labels) % 1.0
    sat = 0.55 + 0.45 * ((order * 7) % 3) / 2
    val = 0.65 + 0.35 * ((order * 5) % 2)
    return mcolors.hsv_to_rgb(np.stack([hue, sat, val], axis=1))


def view_projection(points: np.ndarray, elev: float = 20.0, azim: float = -60.0) -> tuple[np.ndarray, np.ndarray]:
    """Orthographic view of (N, 3) z-up points from (elev, azim) degrees.

    Returns
    -------
    uv : (N, 2) image-plane coordinates (u right, v up).
    depth : (N,) distance along the viewing direction (larger = farther).
    """
    e, a = np.radians(elev), np.radians(azim)
    towards_viewer = np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
    right = np.array([-np.sin(a), np.cos(a), 0.0])
    up = np.cross(towards_viewer, right)
    return np.stack([points @ right, points @ up], axis=1), -(points @ towards_viewer)


def visible(uv: np.ndarray, depth: np.ndarray, cells: int = 45, tolerance: float = 0.03) -> np.ndarray:
    """(N,) bool: points within ``tolerance`` (x extent) of the nearest depth in their image cell.

    A coarse z-buffer so a sparse point cloud shows its front surface only.
    """
    lo, hi = uv.min(0), uv.max(0)
    extent = float((hi - lo).max()) or 1.0
    ij = np.minimum(((uv - lo) / extent * cells).astype(int), cells - 1)
    cell = ij[:, 0] * cells + ij[:, 1]
    front = np.full(cells * cells, np.inf)
    np.minimum.at(front, cell, depth)
    return depth <= front[cell] + tolerance * extent


def plot_primitives(
    panels: Sequence[tuple[str, np.ndarray, np.ndarray]],
    path: str | Path,
    n_labels: int = 256,
    title: str = "",
    max_points: int = 4096,
) -> None:
    """Write a PNG with one 3D scatter per instance, points coloured by primitive label.

    Parameters
    ----------
    panels : (title, points (N, 3) canonical metric, labels (N,)) per instance.
    path : output PNG (written atomically).
    """
    colours = label_colours(n_labels)
    n = len(panels)
    cols = min(n, 4)
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3.0 * cols, 3.3 * rows), dpi=100, squeeze=False)
    for ax in axes.ravel():
        ax.set_axis_off()
    for i, (name, pts, lab) in enumerate(panels):
        ax = axes.ravel()[i]
        uv, depth = view_projection(np.asarray(pts, dtype=np.float64))
        lab = np.asarray(lab)
        vis = np.nonzero(visible(uv, depth))[0]
        order = vis[np.argsort(-depth[vis], kind="stable")][-max_points:]  # far to near
        ax.scatter(uv[order, 0], uv[order, 1], c=colours[lab[order]], s=10, linewidths=0)
        ax.set_aspect("equal")
        ax.set_title(name, fontsize=8)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", metadata={"Software": None})
    plt.close(fig)
