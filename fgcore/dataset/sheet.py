"""Contact sheet of generated objects: shaded ray-cast images in a matplotlib grid.

Each mesh is ray cast with open3d's ``RaycastingScene`` from a camera above and to the side
(azimuth ``AZIMUTH`` from +x, elevation ``ELEVATION``), shaded with a headlight plus a key light,
and placed in a grid with one row per category. A 10 cm scale bar is drawn in every tile (the
camera distance is the same for all tiles of a sheet, so sizes are comparable).
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Sequence

import numpy as np
import trimesh

from fgcore.artifacts import atomic_path
from fgcore.lazy import lazy
from fgcore.transforms import look_at

log = logging.getLogger(__name__)

o3d = lazy("open3d")
plt = lazy("matplotlib.pyplot")

AZIMUTH = np.deg2rad(-35.0)
"""Camera azimuth from +x towards +y (rad): a mug handle (+x) shows on the right side."""
ELEVATION = np.deg2rad(28.0)
"""Camera elevation above the horizontal (rad)."""


def shade(mesh: trimesh.Trimesh, size: int = 192, half_extent: float = 0.2) -> np.ndarray:
    """Render a shaded grey image of ``mesh`` (canonical frame) with an orthographic camera.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        Mesh in metres, centred near the origin.
    size : int
        Image width and height in pixels.
    half_extent : float
        Half the side of the square viewed (m), the same for every tile of a sheet.

    Returns
    -------
    (size, size, 3) float32 RGB in [0, 1]; background white.
    """
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(np.asarray(mesh.vertices, dtype=np.float32)),
        o3d.core.Tensor(np.asarray(mesh.faces, dtype=np.uint32)),
    )
    d = np.array([np.cos(ELEVATION) * np.cos(AZIMUTH), np.cos(ELEVATION) * np.sin(AZIMUTH), np.sin(ELEVATION)])
    T = look_at(d * 2.0, np.zeros(3))  # OpenCV camera: x right, y down, z forward
    u = (np.arange(size) + 0.5) / size * 2 - 1
    xs, ys = np.meshgrid(u * half_extent, u * half_extent)
    origins = T[:3, 3] + xs[..., None] * T[:3, 0] + ys[..., None] * T[:3, 1]
    dirs = np.broadcast_to(T[:3, 2], origins.shape)
    rays = np.concatenate([origins, dirs], axis=-1).reshape(-1, 6).astype(np.float32)
    hit = scene.cast_rays(o3d.core.Tensor(rays))
    t = hit["t_hit"].numpy().reshape(size, size)
    n = hit["primitive_normals"].numpy().reshape(size, size, 3)
    valid = np.isfinite(t)
    view = -T[:3, 2]
    n = np.where((n @ view)[..., None] < 0, -n, n)  # two-sided
    key = np.array([0.4, -0.6, 0.7])
    key /= np.linalg.norm(key)
    lum = 0.25 + 0.45 * np.clip(n @ view, 0, 1) + 0.35 * np.clip(n @ key, 0, 1)
    base = np.array([0.55, 0.68, 0.85], dtype=np.float32)
    img = np.ones((size, size, 3), dtype=np.float32)
    img[valid] = np.clip(lum[valid, None] * base, 0, 1)
    return img


def short_caption(text: str, limit: int = 20) -> str:
    """``text`` cut to ``limit`` characters with an ellipsis (real meshes are named by 32-digit ids)."""
    return text if len(text) <= limit else text[: limit - 1] + "\u2026"


def contact_sheet(
    rows: Sequence[tuple[str, Sequence[tuple[str, trimesh.Trimesh]]]],
    path: str | Path,
    tile: int = 192,
    half_extent: float | None = None,
) -> None:
    """Write a PNG grid: one row per (label, [(caption, mesh), ...]) entry.

    ``half_extent`` (m) defaults, per row, to 0.62 times the largest object extent in that
    row, so the tiles of one row share a scale (see the 10 cm bar).
    """
    ncols = max(len(items) for _, items in rows)
    fig, axes = plt.subplots(len(rows), ncols, figsize=(1.6 * ncols, 1.75 * len(rows)), squeeze=False)
    for r, (label, items) in enumerate(rows):
        half = half_extent or 0.62 * max(float(np.max(m.extents)) for _, m in items)
        for c in range(ncols):
            ax = axes[r][c]
            ax.set_axis_off()
            if c >= len(items):
                continue
            caption, mesh = items[c]
            ax.imshow(shade(mesh, tile, half), interpolation="bilinear")
            bar = 0.1 / (2 * half) * tile
            ax.plot([4, 4 + bar], [tile - 6, tile - 6], color="k", lw=1.5)
            ax.set_title(short_caption(caption), fontsize=6)
        axes[r][0].text(-0.05, 0.5, label, transform=axes[r][0].transAxes, rotation=90, va="center", ha="right", fontsize=9)
    fig.suptitle("generated objects (bar = 10 cm)", fontsize=9)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110, metadata={"Software": None})
    plt.close(fig)
    log.info("wrote %s", path)
