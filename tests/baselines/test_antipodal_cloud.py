"""The model-free antipodal sampler on the visible half of a cylinder."""

from __future__ import annotations

import numpy as np

from fgcore import gripper
from fgcore.baselines.antipodal_cloud import AntipodalCloudConfig, sample_antipodal_cloud


def visible_cylinder(radius=0.03, height=0.12, n=3000, seed=0):
    """Points on the camera-facing half (+x side, camera at +x) of an upright cylinder on z=0."""
    rng = np.random.default_rng(seed)
    ang = rng.uniform(-np.pi / 2, np.pi / 2, n)
    z = rng.uniform(0.0, height, n)
    return np.stack([radius * np.cos(ang), radius * np.sin(ang), z], axis=1)


def test_grasps_close_across_the_cylinder_above_the_table():
    pts = visible_cylinder()
    cam = np.array([0.6, 0.0, 0.4])
    T, w, s = sample_antipodal_cloud(pts, cam, np.zeros(3), np.array([0, 0, 1.0]), AntipodalCloudConfig(n_candidates=600), np.random.default_rng(0))
    assert len(T) > 10
    assert (w <= gripper.MAX_WIDTH).all() and (np.diff(s) <= 1e-12).all()
    hand = np.einsum("nij,kj->nki", T[:, :3, :3], gripper.box_surface_points(0.08)) + T[:, None, :3, 3]
    assert hand[..., 2].min() > 0.0
    # the best grasps close roughly horizontally and their contact centre is near the axis
    best = T[:10]
    centre = best[:, :3, 3] + gripper.CONTACT_DEPTH * best[:, :3, 2]
    assert np.linalg.norm(centre[:, :2], axis=1).max() < 0.035


def test_too_few_points_gives_nothing():
    T, w, s = sample_antipodal_cloud(np.zeros((5, 3)), np.ones(3), np.zeros(3), np.array([0, 0, 1.0]), AntipodalCloudConfig(), np.random.default_rng(0))
    assert len(T) == len(w) == len(s) == 0


def visible_mug(seed=3):
    """The camera-facing half (+x, camera at +x) of a procedural mug's surface, ~6,000 points."""
    from fgcore.dataset.procedural import mug

    m = mug(np.random.default_rng(seed)).mesh
    pts = m.sample(12000, seed=seed)
    pts = pts - [0.0, 0.0, m.bounds[0, 2]]  # standing on z = 0
    return pts[pts[:, 0] > 0.0]


def test_screen_changes_nothing_but_the_work(monkeypatch):
    """The vectorised screen only drops candidates the exact per-candidate test drops too: the
    output equals testing every candidate in turn, bit for bit, and the screen marks most."""
    import fgcore.baselines.antipodal_cloud as A

    cam = np.array([0.6, 0.0, 0.4])
    cfg = AntipodalCloudConfig(n_candidates=800)
    for pts in (visible_cylinder(), visible_mug()):
        args = (pts, cam, np.zeros(3), np.array([0, 0, 1.0]), cfg)
        fast = sample_antipodal_cloud(*args, np.random.default_rng(1))
        with monkeypatch.context() as m:
            m.setattr(A, "_surely_rejected", lambda p, T0, c: np.zeros(len(T0), bool))  # every candidate tested in turn
            slow = sample_antipodal_cloud(*args, np.random.default_rng(1))
        assert len(slow[0]) > 0
        for a, b in zip(fast, slow):
            np.testing.assert_array_equal(a, b)
        rng = np.random.default_rng(2)
        T0 = gripper.grasp_pose(pts[rng.integers(0, len(pts), 300)], rng.normal(size=(300, 3)), rng.normal(size=(300, 3)),
                                np.full(300, gripper.MAX_WIDTH))
        marked = A._surely_rejected(pts, T0, cfg)
        assert marked.mean() > 0.3  # random hands: most collide with the cloud
        tree = A.cKDTree(pts)
        for i in np.flatnonzero(marked):  # every marked candidate is one the exact test drops
            assert A._candidate(i, T0, pts, np.zeros_like(pts), tree, np.zeros(3), np.array([0, 0, 1.0]),
                                gripper.box_surface_points(gripper.MAX_WIDTH), cfg) is None
