"""PNG helpers write real, non-empty images."""

from __future__ import annotations

import numpy as np
import trimesh
from matplotlib.image import imread

from fgcore.transforms import make_transform, rotation_about_z
from fgcore.viz import plots


def _png(path):
    img = imread(path)
    assert img.ndim == 3 and img.shape[0] > 50 and img.shape[1] > 50
    return img


def test_mesh_grasps_png(tmp_path):
    mesh = trimesh.creation.cylinder(radius=0.04, height=0.1)
    T = make_transform(rotation_about_z(np.linspace(0, 3, 6)), np.tile([0, 0, 0.1], (6, 1)))
    p = plots.save_mesh_grasps(tmp_path / "m.png", mesh, T, 0.05, [True, False, None, True, False, True], title="cyl")
    img = _png(p)
    rgb = img[..., :3]
    # both a green (success) and a red (failure) wire are drawn
    assert ((rgb[..., 1] > 0.6) & (rgb[..., 0] < 0.3)).any()
    assert ((rgb[..., 0] > 0.7) & (rgb[..., 1] < 0.3)).any()


def test_contact_sheet_and_points(tmp_path):
    d = np.full((48, 64), 0.8, dtype=np.float32)
    d[:5] = 0
    m = np.zeros_like(d, dtype=bool)
    m[20:30, 20:40] = True
    _png(plots.save_contact_sheet(tmp_path / "c.png", [d, d * 1.1, d], [m, None, m], ["a", "b", "c"], ncols=2))
    _png(plots.save_points(tmp_path / "p.png", [(np.random.default_rng(0).normal(size=(100, 3)), (0, 0, 1, 1), "pts")]))
    a = (tmp_path / "c.png").read_bytes()
    plots.save_contact_sheet(tmp_path / "c2.png", [d, d * 1.1, d], [m, None, m], ["a", "b", "c"], ncols=2)
    assert a == (tmp_path / "c2.png").read_bytes()
