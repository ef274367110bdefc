import numpy as np
import pytest
import trimesh

from fgcore.errors import FuncGraspError
from fgcore.nsgf.targets import TargetConfig, build_targets, contact_records, label_points

from .conftest import R_CYL


def test_contacts_lie_on_the_cylinder_and_are_antipodal(cylinder):
    mesh, T, w, s = cylinder
    rec = contact_records(mesh, T, w, s)
    assert len(rec) == 2 * len(T)  # every grasp touches with both fingers
    radial = np.linalg.norm(rec.p[:, :2], axis=1)
    assert np.allclose(radial, R_CYL, atol=5e-4)  # 64-gon chord error < 0.05 mm * ...
    b = np.cross(rec.tangential, rec.approach)
    assert np.allclose(rec.p + rec.width[:, None] * b, rec.p_prime, atol=1e-9)
    assert np.allclose(rec.width, 2 * R_CYL, atol=1e-3)
    # the rolled record swaps the contacts and flips t (b points from p to p' in both)
    n = len(T)
    assert np.allclose(rec.p[:n], rec.p_prime[n:]) and np.allclose(rec.tangential[:n], -rec.tangential[n:])
    # normals point out of the surface, baselines into it
    assert (np.einsum("ij,ij->i", rec.normal, b) < 0).all()


def test_labels_at_contacts_match_success_and_are_empty_elsewhere(cylinder):
    mesh, T, w, s = cylinder
    tg, rec = build_targets(mesh, T, w, s, TargetConfig(n_surface=4000), np.random.default_rng(0))
    k = len(rec)
    contacts = slice(len(tg) - k, len(tg))
    assert tg.valid[contacts][rec.success].all()
    # a failed contact is valid only if a successful contact lies within the radius
    from scipy.spatial import cKDTree

    d, _ = cKDTree(rec.p[rec.success]).query(rec.p[~rec.success])
    assert np.array_equal(tg.valid[contacts][~rec.success], d <= TargetConfig().radius)
    assert (~tg.valid[contacts]).any()
    # sampled points on the top cap (no grasps there) are never valid; the lower side mostly is
    pts = tg.points[: len(tg) - k]
    top = pts[:, 2] > 0.0599
    assert top.any() and not tg.valid[: len(tg) - k][top].any()
    v = tg.valid
    assert np.allclose(tg.antipodal[v], tg.points[v] + tg.width[v, None] * np.cross(tg.tangential[v], tg.approach[v]), atol=1e-5)
    assert tg.scale == pytest.approx(np.linalg.norm(mesh.extents))


def test_label_points_radius():
    mesh = trimesh.creation.box([0.05, 0.05, 0.05])
    from fgcore import gripper

    T = gripper.grasp_pose(np.array([[-0.025, 0, 0]]), np.array([[0, 0, -1.0]]), np.array([[1.0, 0, 0]]), np.array([0.05]))
    rec = contact_records(mesh, T, np.array([0.08]), np.array([True]))
    pts = np.array([[-0.025, 0.004, 0.0], [-0.025, 0.006, 0.0], [0.025, 0.0, 0.001]])
    tg = label_points(pts, np.tile([[-1.0, 0, 0]], (3, 1)), rec, radius=0.005, scale=1.0)
    assert tg.valid.tolist() == [True, False, True]
    assert np.allclose(tg.width[[0, 2]], 0.05)


def test_bad_label_sets(cylinder):
    mesh, T, w, s = cylinder
    cfg, rng = TargetConfig(n_surface=10), np.random.default_rng(0)
    with pytest.raises(FuncGraspError, match="no successful grasp"):
        build_targets(mesh, T, w, np.zeros(len(T), bool), cfg, rng)
    Tn = T.copy()
    Tn[3, 0, 3] = np.nan
    with pytest.raises(FuncGraspError, match="NaN"):
        build_targets(mesh, Tn, w, s, cfg, rng)
    Ts = T.copy()
    Ts[:, :3, :3] *= 2.0
    with pytest.raises(FuncGraspError, match="not rigid"):
        build_targets(mesh, Ts, w, s, cfg, rng)
    with pytest.raises(FuncGraspError, match="no surface"):
        build_targets(trimesh.Trimesh(), T, w, s, cfg, rng)
    far = T.copy()
    far[:, :3, 3] += 1.0  # labels in another frame: no contacts
    with pytest.raises(FuncGraspError, match="finger contacts"):
        build_targets(mesh, far, w, s, cfg, rng)
