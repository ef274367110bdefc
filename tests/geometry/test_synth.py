"""Extra training views: the render stage's camera sampler and ray caster, the object alone."""

from __future__ import annotations

import numpy as np
import trimesh

from fgcore.geometry import synth
from fgcore.render.raycast import ObjectRaycaster
from fgcore.transforms import is_rigid


def test_synthetic_view_lies_on_the_mesh_within_the_camera_ranges():
    box = trimesh.creation.box((0.06, 0.04, 0.1))
    rng = np.random.default_rng(3)
    rc = ObjectRaycaster(box)
    for k in range(4):
        v = synth.render_table_view(box, rng, width=160, height=120, distance=(0.5, 0.6), elevation_deg=(30.0, 40.0))
        assert is_rigid(v.T_world_cam) and is_rigid(v.T_world_obj)
        assert v.T_world_obj[2, 3] == 0.05 and abs(v.T_world_obj[2, 2] - 1) < 1e-12  # upright on z = 0
        assert v.mask.sum() > 100 and (v.depth[~v.mask] == 0).all()  # no table: the object alone
        pts = v.partial_cloud("object")
        assert rc.distance(pts).max() < 1e-4  # every pixel back-projects onto the box
        centre = v.T_world_obj[:3, 3]
        eye = v.T_world_cam[:3, 3] - centre
        d = np.linalg.norm(eye)
        assert 0.5 - 0.04 < d < 0.6 + 0.04  # distance range, widened by the look-at jitter (+-2 cm per axis)
        assert 25.0 < np.degrees(np.arcsin(eye[2] / d)) < 45.0


def test_synthetic_views_are_seeded_and_noise_stays_on_the_mask():
    box = trimesh.creation.box((0.06, 0.04, 0.1))
    a = synth.render_table_view(box, np.random.default_rng(5), depth_noise=0.002)
    b = synth.render_table_view(box, np.random.default_rng(5), depth_noise=0.002)
    assert np.array_equal(a.depth, b.depth) and np.array_equal(a.T_world_cam, b.T_world_cam)
    clean = synth.render_table_view(box, np.random.default_rng(5))
    assert np.array_equal(a.mask, clean.mask) and (a.depth[~a.mask] == 0).all()
    assert 0.001 < np.std(a.depth[a.mask] - clean.depth[a.mask]) < 0.003
