"""Fitting on a synthetic cylinder label set, then dense inference on it."""

import dataclasses

import numpy as np
import pytest
import torch

from fgcore import gripper
from fgcore.errors import FuncGraspError
from fgcore.grasps import poses_and_widths
from fgcore.nsgf.fields import CylinderField
from fgcore.nsgf.fit import FitConfig, evaluate_nsgf, fit_nsgf
from fgcore.nsgf.infer import InferConfig, gripper_collisions, infer_grasps, observed_sample, reaim_along_normal
from fgcore.nsgf.model import NSGFConfig, build_model
from fgcore.nsgf.surface import closest_fn, contact_angles
from fgcore.nsgf.targets import TargetConfig, build_targets
from fgcore.nsgf.width import refine_width

from .conftest import H_CYL, R_CYL

SMALL = NSGFConfig(trunk_layers=4, trunk_hidden=64, trunk_out=64, head_layers=3, head_hidden=32)
FIELD = CylinderField(R_CYL, H_CYL)


def test_poses_from_normals_put_both_fingers_on_the_cylinder():
    rng = np.random.default_rng(0)
    th, z = rng.uniform(0, 2 * np.pi, 50), rng.uniform(-0.04, 0.04, 50)
    n = np.stack([np.cos(th), np.sin(th), 0 * th], 1)
    p = R_CYL * n + np.stack([0 * th, 0 * th, z], 1)
    a = np.stack([-np.sin(th), np.cos(th), 0 * th], 1)
    w, found = refine_width(FIELD.occupancy, torch.as_tensor(p, dtype=torch.float32), torch.as_tensor(-n, dtype=torch.float32), torch.full((50,), 0.03))
    assert found.all()
    T = gripper.grasp_pose(p, a, -n, w.numpy())
    c = gripper.contacts(T, w.numpy())
    assert np.allclose(np.linalg.norm(c[..., :2], axis=-1), R_CYL, atol=3e-4)
    assert np.allclose(c[:, 0], p, atol=1e-6)


def test_gripper_collision_check_sees_object_and_table():
    # grasp straight down on the top cap's centre with the fingers around a 6 cm cylinder: free
    T = gripper.grasp_pose(np.array([[-R_CYL, 0, 0.05]]), np.array([[0, 0, -1.0]]), np.array([[1.0, 0, 0]]), np.array([2 * R_CYL]))
    cfg = InferConfig()
    obj, tab = gripper_collisions(T, np.array([2 * R_CYL]), FIELD.occupancy, -H_CYL / 2, cfg)
    assert not obj[0] and not tab[0]
    # the same grasp with the hand pushed 3 cm lower: the hand body enters the cylinder
    T2 = T.copy()
    T2[0, 2, 3] -= 0.03
    obj, tab = gripper_collisions(T2, np.array([2 * R_CYL]), FIELD.occupancy, -H_CYL / 2, cfg)
    assert obj[0]
    # a side grasp near the bottom: the hand reaches below the table
    T3 = gripper.grasp_pose(np.array([[-R_CYL, 0, -0.05]]), np.array([[0, 1.0, 0]]), np.array([[1.0, 0, 0]]), np.array([2 * R_CYL]))
    obj, tab = gripper_collisions(T3, np.array([2 * R_CYL]), FIELD.occupancy, -H_CYL / 2, cfg)
    assert tab[0]
    # the bounds pre-filter gives the same answers
    many = np.concatenate([T, T2, T3, T2])
    ww = np.full(4, 2 * R_CYL)
    a = gripper_collisions(many, ww, FIELD.occupancy, -H_CYL / 2, cfg)
    b = gripper_collisions(many, ww, FIELD.occupancy, -H_CYL / 2, cfg, chunk=3, bounds=np.array([[-0.04, -0.04, -0.07], [0.04, 0.04, 0.07]]))
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]) and a[0].tolist() == [False, True, False, True]
    # the table as a plane [n, d]: z = -H/2 gives the same answers; a plane through the origin
    # tilted 69 deg about y rises above the left finger of the top-down grasp (x < 0, z ~ 0.05)
    c = gripper_collisions(many, ww, FIELD.occupancy, np.array([0, 0, 2.0, -H_CYL]), cfg)
    assert np.array_equal(a[1], c[1])
    tilt = np.array([np.sin(1.2), 0.0, np.cos(1.2), 0.0])
    assert gripper_collisions(T, np.array([2 * R_CYL]), FIELD.occupancy, tilt, cfg)[1][0]


@pytest.fixture(scope="module")
def fitted(cylinder):
    torch.set_num_threads(1)  # under CPU contention one thread is several times faster
    mesh, T, w, s = cylinder
    tg, _ = build_targets(mesh, T, w, s, TargetConfig(n_surface=3000), np.random.default_rng(0))
    tg = tg.with_features(FIELD.features)
    model = build_model(SMALL, 0)
    cfg = FitConfig(iterations=150, lr=1e-3, points_per_iteration=512)
    before = evaluate_nsgf(model, tg)
    model, hist = fit_nsgf(model, tg, cfg, np.random.default_rng(1), progress=False)
    return mesh, tg, model, hist, before


def test_fit_reduces_loss_and_learns_validity(fitted):
    mesh, tg, model, hist, before = fitted
    first = np.mean([h["total"] for h in hist[:10]])
    last = np.mean([h["total"] for h in hist[-10:]])
    assert last < 0.5 * first
    after = evaluate_nsgf(model, tg, FIELD.occupancy)
    chance = max(tg.valid.mean(), 1 - tg.valid.mean())
    assert after["validity_accuracy"] > chance + 0.15, (after, chance)
    assert after["validity_auc"] > 0.9
    assert after["approach_error_deg_median"] < 20 and after["tangential_error_deg_median"] < 20
    assert after["refined_width_error_mm_mean"] < after["coarse_width_error_mm_mean"] or after["refined_width_error_mm_mean"] < 1.0
    assert after["approach_error_deg_median"] < before["approach_error_deg_median"]


def test_inference_gives_ranked_collision_free_grasps_on_the_surface(fitted):
    mesh, tg, model, _, _ = fitted
    cfg = InferConfig(n_points=2000)
    table, stats = infer_grasps(model, mesh, FIELD.features, FIELD.occupancy, FIELD.confidence, cfg, np.random.default_rng(0), object_id="cyl")
    assert stats["n_grasps"] == table.num_rows > 50
    T, w = poses_and_widths(table)
    c = gripper.contacts(T, w)
    # both fingers on the side surface (|radius - r| small), inside the gripper's opening
    assert np.allclose(np.linalg.norm(c[..., :2], axis=-1), R_CYL, atol=1e-3)
    assert (w <= gripper.MAX_WIDTH).all()
    # valid predictions are in the labelled-successful half (z < 0)
    assert np.mean(c[:, 0, 2] < 0.005) > 0.9
    conf = table.column("confidence").to_numpy()
    assert (np.diff(conf) <= 1e-12).all() and table.column("rank").to_pylist() == list(range(table.num_rows))
    obj, tab = gripper_collisions(T, w, FIELD.occupancy, -H_CYL / 2, cfg)
    assert not obj.any() and not tab.any()
    # a narrower friction cone keeps exactly the grasps of the wider one that lie inside it
    narrow, nstats = infer_grasps(model, mesh, FIELD.features, FIELD.occupancy, FIELD.confidence,
                                  dataclasses.replace(cfg, contact_cone_deg=10.0), np.random.default_rng(0), object_id="cyl")
    angles = contact_angles(closest_fn(mesh), c)
    assert narrow.num_rows == int((angles <= 10.0).sum()) < table.num_rows
    assert nstats["n_off_cone"] == stats["n_off_cone"] + int((angles > 10.0).sum())
    off, ostats = infer_grasps(model, mesh, FIELD.features, FIELD.occupancy, FIELD.confidence,
                               dataclasses.replace(cfg, contact_cone_deg=90.0), np.random.default_rng(0), object_id="cyl")
    assert ostats["n_off_cone"] == 0 and off.num_rows == table.num_rows + stats["n_off_cone"]
    # deterministic
    table2, _ = infer_grasps(model, mesh, FIELD.features, FIELD.occupancy, FIELD.confidence, cfg, np.random.default_rng(0), object_id="cyl")
    assert table2.equals(table)
    # the roll search keeps every grasp the plain check keeps and adds freed ones, all collision-free
    # (no table, whose hits near the bottom no roll frees: the object collisions are the ones to free)
    kw = dict(object_id="cyl", table=-1.0)
    plain, pstats = infer_grasps(model, mesh, FIELD.features, FIELD.occupancy, FIELD.confidence, cfg, np.random.default_rng(0), **kw)
    rolled, rstats = infer_grasps(model, mesh, FIELD.features, FIELD.occupancy, FIELD.confidence,
                                  dataclasses.replace(cfg, collision_rolls_deg=(45.0, -45.0, 90.0, -90.0)), np.random.default_rng(0), **kw)
    assert rstats["n_rolled"] > 0 and pstats["n_rolled"] == 0
    assert rolled.num_rows == plain.num_rows + rstats["n_rolled"] - (rstats["n_off_cone"] - pstats["n_off_cone"])
    assert rstats["n_collision_object"] == pstats["n_collision_object"] - rstats["n_rolled"]
    Tr, wr = poses_and_widths(rolled)
    obj, tab = gripper_collisions(Tr, wr, FIELD.occupancy, -1.0, cfg)
    assert not obj.any() and not tab.any()


def _cyl_collide(cfg):
    def collide(T, w):
        o, t = gripper_collisions(T, w, FIELD.occupancy, -1.0, cfg)
        return T, o | t
    return collide


def _cyl_angles(mesh):
    closest = closest_fn(mesh)
    return lambda T, w: contact_angles(closest, gripper.contacts(T, w))


def test_reaim_along_normal_turns_skewed_grasps_across_the_diameter(cylinder):
    mesh = cylinder[0]
    th = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    n = np.stack([np.cos(th), np.sin(th), 0 * th], 1)
    p = R_CYL * n
    a = np.stack([-np.sin(th), np.cos(th), 0 * th], 1)
    skew = np.radians(60.0)  # the predicted baseline 60 deg off the inward normal, in the horizontal plane
    b_bad = -np.cos(skew) * n + np.sin(skew) * a
    w0 = np.full(12, 0.03)
    cfg = InferConfig()
    angles = _cyl_angles(mesh)
    assert (angles(gripper.grasp_pose(p, a, b_bad, w0), w0) > 45).all()
    a_mixed = a.copy()
    a_mixed[0] = n[0]  # an approach along the normal leaves no approach once the axis is the normal
    T, w, kept = reaim_along_normal(p, a_mixed, n, w0, FIELD.occupancy, cfg, _cyl_collide(cfg), angles)
    assert kept.tolist() == [False] + [True] * 11
    assert np.allclose(w[1:], 2 * R_CYL, atol=5e-4)  # the exit on the far side of the diameter
    c = gripper.contacts(T[1:], w[1:])
    assert np.allclose(c[:, 0], p[1:], atol=1e-6)  # the queried point stays the left contact
    assert np.allclose(np.linalg.norm(c[..., :2], axis=-1), R_CYL, atol=5e-4)
    assert (angles(T[1:], w[1:]) < 3.0).all()  # the 64-sided mesh: facets up to 2.8 deg off the true normal
    assert np.allclose(T[1:, :3, 0], -n[1:]) and np.allclose(T[1:, :3, 2], a[1:])
    # ablation A1 (no width from the completion): the given width is kept
    T1, w1, kept1 = reaim_along_normal(p, a, n, w0, FIELD.occupancy, dataclasses.replace(cfg, width_from_completion=False),
                                       _cyl_collide(cfg), angles)
    assert np.array_equal(w1, w0) and np.allclose(T1[:, :3, 0], -n)
    # deterministic, grasp by grasp: the same answers for a subset in another order
    T2, w2, kept2 = reaim_along_normal(p[[5, 3]], a[[5, 3]], n[[5, 3]], w0[[5, 3]], FIELD.occupancy, cfg, _cyl_collide(cfg), angles)
    assert kept2.all() and np.array_equal(T2, T[[5, 3]]) and np.array_equal(w2, w[[5, 3]])


@pytest.mark.parametrize("reaim, table", [(("off_cone",), -1.0), (("off_cone", "object"), -1.0),
                                          (("off_cone", "object", "table"), None), (("table",), None)])
def test_reaim_adds_only_collision_free_grasps_inside_the_cone(fitted, reaim, table):
    mesh, _, model, _, _ = fitted
    cfg = InferConfig(n_points=2000, contact_cone_deg=10.0)
    table = float(mesh.bounds[0, 2]) if table is None else table  # None: the cylinder stands on the table
    kw = dict(object_id="cyl", table=table)
    plain, pstats = infer_grasps(model, mesh, FIELD.features, FIELD.occupancy, FIELD.confidence, cfg, np.random.default_rng(0), **kw)
    fixed, fstats = infer_grasps(model, mesh, FIELD.features, FIELD.occupancy, FIELD.confidence,
                                 dataclasses.replace(cfg, reaim=reaim), np.random.default_rng(0), **kw)
    assert pstats["n_reaimed"] == 0 and fstats["n_reaimed"] > 0
    # each re-aimed grasp leaves exactly one rejection count
    def rejected(st):
        return st["n_off_cone"] + st["n_collision_object"] + st["n_collision_table"]

    assert rejected(fstats) + fstats["n_reaimed"] == rejected(pstats)
    for name, key in (("off_cone", "n_off_cone"), ("object", "n_collision_object"), ("table", "n_collision_table")):
        if name not in reaim:  # a rejection not named is never retried
            assert fstats[key] == pstats[key], name
    if "table" in reaim:
        assert pstats["n_collision_table"] > fstats["n_collision_table"]  # table hits on a standing cylinder were freed
    assert fixed.num_rows == plain.num_rows + fstats["n_reaimed"]
    # every grasp of the plain run is kept unchanged and ranked first, in its order: the
    # re-aimed ones follow (tier 1)
    head = fixed.slice(0, plain.num_rows)
    for col in ("T_obj_gripper", "width", "confidence", "validity", "rank"):
        assert head.column(col).to_pylist() == plain.column(col).to_pylist(), col
    Tf, wf = poses_and_widths(fixed)
    assert (contact_angles(closest_fn(mesh), gripper.contacts(Tf, wf)) <= 10.0 + 1e-9).all()
    obj, tab = gripper_collisions(Tf, wf, FIELD.occupancy, table, cfg)
    assert not obj.any() and not tab.any()
    again, _ = infer_grasps(model, mesh, FIELD.features, FIELD.occupancy, FIELD.confidence,
                            dataclasses.replace(cfg, reaim=reaim), np.random.default_rng(0), **kw)
    assert again.equals(fixed)


def test_reaim_names_are_checked():
    from fgcore.errors import ConfigError

    for bad in [("cone",), ("object", "object"), ("table", "table")]:
        with pytest.raises(ConfigError, match="reaim"):
            InferConfig(reaim=bad).validate()
    InferConfig(reaim=("object", "off_cone")).validate()


def test_nan_during_fit_stops_with_a_message(fitted):
    mesh, tg, _, _, _ = fitted
    model = build_model(SMALL, 0)
    with torch.no_grad():
        model.validity_head[-1].linear.bias.fill_(float("nan"))
    with pytest.raises(FuncGraspError, match="non-finite"):
        fit_nsgf(model, tg, FitConfig(iterations=3), np.random.default_rng(0), progress=False)


def test_roll_about_the_closing_axis_keeps_the_contacts_and_frees_a_grasp():
    from fgcore.nsgf.infer import roll_about_baseline, roll_free

    # a grasp from below (approach +z) at mid-height reaches below the table; rolled 90 deg about its
    # closing axis (x) it approaches horizontally from the side, still around the cylinder
    T3 = gripper.grasp_pose(np.array([[-R_CYL, 0, 0.0]]), np.array([[0, 0, 1.0]]), np.array([[1.0, 0, 0]]), np.array([2 * R_CYL]))
    w = np.array([2 * R_CYL])
    cfg = InferConfig()
    assert gripper_collisions(T3, w, FIELD.occupancy, -H_CYL / 2, cfg)[1][0]  # from below: under the table
    R = roll_about_baseline(T3, np.radians(90.0))
    assert np.allclose(gripper.contacts(R, w), gripper.contacts(T3, w))
    assert np.allclose(R[0, :3, :3].T @ R[0, :3, :3], np.eye(3)) and np.isclose(np.linalg.det(R[0, :3, :3]), 1.0)
    assert np.allclose(R[0, :3, 0], T3[0, :3, 0]) and abs(R[0, 2, 2]) < 1e-9  # same closing axis, now horizontal

    def collide(T, ww):
        o, t = gripper_collisions(T, ww, FIELD.occupancy, -H_CYL / 2, cfg)
        return o | t

    free_pose = gripper.grasp_pose(np.array([[-R_CYL, 0, 0.05]]), np.array([[0, 0, -1.0]]), np.array([[1.0, 0, 0]]), w)
    both = np.concatenate([T3, free_pose])
    hit = collide(both, np.repeat(w, 2))
    out, still, used = roll_free(both, np.repeat(w, 2), hit, (30.0, 90.0), collide)
    assert hit.tolist() == [True, False] and not still.any()
    assert used[1] == 0 and np.array_equal(out[1], free_pose[0])  # a free grasp is left alone
    assert used[0] == 90.0 and not collide(out[:1], w)[0]  # 30 deg still reaches under the table
    assert np.allclose(gripper.contacts(out[:1], w), gripper.contacts(T3, w))


def test_a_half_turn_reverses_the_approach_and_keeps_the_contacts():
    from fgcore.nsgf.infer import roll_about_baseline

    # from below (approach +z) under the table; half a turn about the closing axis: from above, clear of it
    T3 = gripper.grasp_pose(np.array([[-R_CYL, 0, 0.0]]), np.array([[0, 0, 1.0]]), np.array([[1.0, 0, 0]]), np.array([2 * R_CYL]))
    w = np.array([2 * R_CYL])
    R = roll_about_baseline(T3, np.radians(180.0))
    assert np.allclose(gripper.contacts(R, w), gripper.contacts(T3, w))
    assert np.allclose(R[0, :3, 2], -T3[0, :3, 2]) and np.allclose(R[0, :3, 0], T3[0, :3, 0])
    cfg = InferConfig()
    assert gripper_collisions(T3, w, FIELD.occupancy, -H_CYL / 2, cfg)[1][0]
    assert not gripper_collisions(R, w, FIELD.occupancy, -H_CYL / 2, cfg)[1][0]


@pytest.mark.parametrize("rolls", [(0.0,), (-180.0,), (181.0,), (90.0, 90.0)])
def test_bad_roll_angles_are_a_config_error(rolls):
    from fgcore.errors import ConfigError

    with pytest.raises(ConfigError, match="collision_rolls_deg"):
        InferConfig(collision_rolls_deg=rolls).validate()
    InferConfig(collision_rolls_deg=(45.0, -45.0, 180.0)).validate()


def test_observed_points_in_the_open_hand_drop_exactly_those_grasps(fitted):
    """Observed depth points are the true surface: a grasp whose open hand holds one (deeper than
    the penetration tolerance) is dropped, every other grasp is kept in the same order."""
    mesh, _, model, _, _ = fitted
    cfg = InferConfig(n_points=2000)
    args = (model, mesh, FIELD.features, FIELD.occupancy, FIELD.confidence)
    plain, pstats = infer_grasps(*args, cfg, np.random.default_rng(0), object_id="cyl")
    # a pole the completed shape does not know, 1.5 cm beside the cylinder's +x side
    z = np.linspace(-H_CYL / 2, H_CYL / 2, 60)
    pole = np.stack([np.full_like(z, R_CYL + 0.015), np.zeros_like(z), z], 1)
    seen, sstats = infer_grasps(*args, cfg, np.random.default_rng(0), object_id="cyl", observed=pole)
    T, w = (a.copy() for a in poses_and_widths(plain))
    w_open = np.minimum(w + cfg.pregrasp_margin, gripper.MAX_WIDTH)
    around = gripper.points_in_hand(T, w_open, pole, cfg.penetration_tolerance)
    assert 0 < around.sum() < len(T)
    Ts, ws = poses_and_widths(seen)
    assert np.array_equal(Ts, T[~around]) and np.array_equal(ws, w[~around])
    assert seen.column("confidence").to_pylist() == np.asarray(plain.column("confidence"))[~around].tolist()
    assert seen.column("rank").to_pylist() == list(range(seen.num_rows))
    assert sstats["n_collision_object"] == pstats["n_collision_object"] + int(around.sum())
    # off (0 points) or no observation: the plain result; a subsample is seeded
    off, _ = infer_grasps(*args, dataclasses.replace(cfg, observed_points=0), np.random.default_rng(0), object_id="cyl", observed=pole)
    assert off.equals(plain)
    a, _ = infer_grasps(*args, dataclasses.replace(cfg, observed_points=20), np.random.default_rng(3), object_id="cyl", observed=pole)
    b, _ = infer_grasps(*args, dataclasses.replace(cfg, observed_points=20), np.random.default_rng(3), object_id="cyl", observed=pole)
    assert a.equals(b)


def test_observed_sample_is_seeded_and_never_draws_when_it_keeps_all():
    pts = np.random.default_rng(0).normal(size=(100, 3))
    pts[5] = np.nan
    rng = np.random.default_rng(1)
    assert np.array_equal(observed_sample(pts, 200, rng), pts[np.isfinite(pts).all(1)].astype(np.float32))
    assert rng.integers(1 << 30) == np.random.default_rng(1).integers(1 << 30)  # nothing drawn
    s1, s2 = observed_sample(pts, 10, np.random.default_rng(2)), observed_sample(pts, 10, np.random.default_rng(2))
    assert s1.shape == (10, 3) and np.array_equal(s1, s2)
    assert observed_sample(None, 10, rng).shape == (0, 3) and observed_sample(pts, 0, rng).shape == (0, 3)


def _random_poses(n, seed, spread=0.08):
    """(n, 4, 4) grasps around the cylinder in random directions, (n,) openings."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, :3] = Rotation.from_quat(rng.normal(size=(n, 4))).as_matrix()
    T[:, :3, 3] = rng.uniform(-spread, spread, (n, 3))
    return T, rng.uniform(0.0, gripper.MAX_WIDTH, n)


def test_table_margin_is_the_lowest_box_point():
    from fgcore.nsgf.infer import table_margin

    T, w = _random_poses(300, 0)
    rng = np.random.default_rng(1)
    n = rng.normal(size=3)
    plane = np.array([*(n / np.linalg.norm(n)), -0.02])
    pts = gripper.box_points_at(T, w, spacing=0.008)  # (N, M, 3), the grid the collision check uses
    want = (pts @ plane[:3]).min(axis=1) - plane[3]
    assert np.allclose(table_margin(T, 0.5 * w, plane), want, atol=1e-12)


def test_collision_verdicts_depend_on_each_grasp_alone():
    # the same grasps in another order, a subset, or other chunk sizes get the same verdicts, and the
    # table verdicts are those of testing every gripper point, also for grasps whose lowest point is
    # within float rounding of the table (where the corner shortcut hands over to the point test)
    from fgcore.nsgf.infer import hand_points, table_margin

    T, w = _random_poses(600, 2)
    cfg = InferConfig()
    w_open = np.minimum(w + cfg.pregrasp_margin, gripper.MAX_WIDTH)
    m = table_margin(T, 0.5 * w_open, np.array([0.0, 0.0, 1.0, -H_CYL / 2]))
    T[:100, 2, 3] -= m[:100] + np.random.default_rng(3).uniform(-2e-6, 2e-6, 100)  # lowest point at the table +-2 um
    args = (FIELD.occupancy, -H_CYL / 2, cfg)
    bounds = np.array([[-0.04, -0.04, -0.07], [0.04, 0.04, 0.07]])
    obj, tab = gripper_collisions(T, w, *args, bounds=bounds)
    assert 50 < obj.sum() < 550 and 50 < tab.sum() < 550
    perm = np.random.default_rng(4).permutation(600)[:400]
    for chunk in (1, 7, 256):
        o2, t2 = gripper_collisions(T[perm], w[perm], *args, chunk=chunk, bounds=bounds)
        assert np.array_equal(o2, obj[perm]) and np.array_equal(t2, tab[perm])
    P0, S = (torch.as_tensor(a, dtype=torch.float32) for a in gripper.box_points_with_sides(cfg.collision_spacing))
    Tt = torch.as_tensor(T, dtype=torch.float32)
    _, _, z = hand_points(Tt[:, :3, :3], Tt[:, :3, 3], torch.as_tensor(0.5 * w_open, dtype=torch.float32), P0, S)
    every_point = (z < -H_CYL / 2).any(dim=1).numpy()
    assert np.array_equal(tab, every_point) and 0 < every_point[:100].sum() < 100
