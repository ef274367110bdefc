"""transfer_target end to end on analytic cylinders: a fitted source NSGF moves to a thinner
target, survives the real simulator and gives ranked grasps on the target surface."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import trimesh

from fgcore import gripper
from fgcore.nsgf.fields import CylinderField
from fgcore.nsgf.fit import FitConfig, fit_nsgf
from fgcore.nsgf.infer import InferConfig, infer_grasps
from fgcore.nsgf.model import NSGFConfig, build_model
from fgcore.nsgf.targets import TargetConfig, build_targets
from fgcore.grasps import poses_and_widths
from fgcore.sim import SerialRunner, SimConfig
from fgcore.transfer.pipeline import Source, TransferConfig, transfer_target

SMALL = NSGFConfig(trunk_layers=4, trunk_hidden=64, trunk_out=64, head_layers=3, head_hidden=32)


def side_labels(radius, height, n=300, seed=0):
    """Side grasps across an upright cylinder: successful in its lower half."""
    rng = np.random.default_rng(seed)
    th = rng.uniform(0, np.pi, n)
    z = rng.uniform(-height / 2 + 0.012, height / 2 - 0.012, n)
    b = np.stack([np.cos(th), np.sin(th), 0 * th], 1)
    a = np.stack([-np.sin(th), np.cos(th), 0 * th], 1)
    T = gripper.grasp_pose(np.stack([0 * th, 0 * th, z], 1) - radius * b, a, b, np.full(n, 2 * radius))
    return T, np.full(n, gripper.MAX_WIDTH), z < 0.0


def ring(radius, z_levels=(-0.045, -0.02, 0.0, 0.02, 0.045), k=8):
    ang = np.linspace(0, 2 * np.pi, k, endpoint=False)
    return np.array([[radius * np.cos(a), radius * np.sin(a), z] for z in z_levels for a in ang])


@pytest.fixture(scope="module")
def source():
    torch.set_num_threads(1)
    r, h = 0.03, 0.12
    mesh = trimesh.creation.cylinder(radius=r, height=h, sections=64)
    field = CylinderField(r, h)
    field.scale = float(np.linalg.norm(mesh.extents))
    T, w, s = side_labels(r, h)
    tg, _ = build_targets(mesh, T, w, s, TargetConfig(n_surface=3000), np.random.default_rng(0))
    model, _ = fit_nsgf(build_model(SMALL, 0), tg.with_features(field.features), FitConfig(iterations=150, lr=1e-3, points_per_iteration=512),
                        np.random.default_rng(1), progress=False)
    table, _ = infer_grasps(model, mesh, field.features, field.occupancy, field.confidence, InferConfig(n_points=1500),
                            np.random.default_rng(2), scale=field.scale)
    Ts, ws = poses_and_widths(table)
    assert len(Ts) > 20, "the source NSGF should give grasps on its own cylinder"
    return Source(mesh, field, model, ring(r), Ts, ws, T[s], np.full(int(s.sum()), 2 * r))


def test_transfer_to_a_thinner_cylinder(source):
    r, h = 0.025, 0.12
    mesh = trimesh.creation.cylinder(radius=r, height=h, sections=64)
    field = CylinderField(r, h)
    field.scale = float(np.linalg.norm(mesh.extents))
    cfg = TransferConfig(max_per_primitive=3, fit=FitConfig(iterations=20, lr=1e-4, points_per_iteration=512), targets=TargetConfig(n_surface=2000),
                         infer=InferConfig(n_points=1500))
    res = transfer_target(source, mesh, field, None, cfg, SimConfig(), SerialRunner(), np.random.default_rng(3), object_id="thin", centres_tgt=ring(r))
    st = res.stats
    assert 0 < st["n_selected"] <= 3 * len(ring(r))
    assert 0 < st["n_transferred"] <= st["n_selected"]
    assert st["n_survived"] > 0, st  # the simulator keeps side grasps on a 5 cm cylinder
    T, w = poses_and_widths(res.funcgrasp)
    assert len(T) > 0
    c = gripper.contacts(T, w)
    radial = np.linalg.norm(c[..., :2], axis=-1)
    assert np.median(np.abs(radial - r)) < 0.004  # fingers on the thinner surface
    assert sorted(res.funcgrasp.column("rank").to_pylist()) == list(range(len(T)))
    # the fixed-set baseline moves every successful label
    assert res.fixed_transfer is not None and 0 < res.fixed_transfer.num_rows <= len(source.labels_T)
    assert res.centres is not None and res.centres.shape == ring(r).shape



def test_verify_top_puts_grasps_that_hold_first():
    """Hand-made ranking on a box: grasps 1 and 3 (of the top 4) miss the box; verify_top(4) moves
    0 and 2 to the front, keeps each group in confidence order and leaves rank >= 4 alone."""
    from fgcore.grasps import make_grasps_table
    from fgcore.transfer.pipeline import verify_top

    box = trimesh.creation.box([0.04, 0.06, 0.10])
    x = np.array([0.0, 0.09, 0.0, 0.09, 0.0])  # 9 cm beside the box: no contact
    p = np.stack([x - 0.02, 0 * x, np.full(5, 0.05 - 0.025)], 1)
    T = gripper.grasp_pose(p, np.tile([0, 0, -1.0], (5, 1)), np.tile([1.0, 0, 0], (5, 1)), np.full(5, 0.04))
    table = make_grasps_table(T, np.full(5, 0.04), origin="funcgrasp", confidence=np.array([5.0, 4, 3, 2, 1]), rank=np.arange(5))
    out, held, robust = verify_top(table, box, TransferConfig(verify_top=4, verify_perturbations=0), SimConfig(), SerialRunner())
    with pytest.raises(ValueError, match="needs an rng"):
        verify_top(table, box, TransferConfig(verify_top=4), SimConfig(), SerialRunner())
    assert held == 2 and robust == 2
    assert out.column("confidence").to_pylist() == [5.0, 3.0, 4.0, 2.0, 1.0]
    assert out.column("rank").to_pylist() == list(range(5)) and out.column("grasp_id").to_pylist() == list(range(5))


def test_pose_errors_turn_and_shift_by_exactly_the_given_amounts():
    from scipy.spatial.transform import Rotation

    from fgcore.transfer.pipeline import pose_errors

    D = pose_errors(16, 0.005, 5.0, np.random.default_rng(0))
    assert D.shape == (16, 4, 4) and np.allclose(D[:, 3], [0, 0, 0, 1])
    np.testing.assert_allclose(np.degrees(Rotation.from_matrix(D[:, :3, :3]).magnitude()), 5.0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(D[:, :3, 3], axis=1), 0.005, atol=1e-12)
    assert np.array_equal(D, pose_errors(16, 0.005, 5.0, np.random.default_rng(0)))  # seeded


def test_verify_top_with_pose_errors_puts_the_robust_grasp_first(monkeypatch):
    """Two top grasps on a box that both hold at the estimated pose: one 1 cm from the box's edge,
    one across its middle. Under the pose errors "1.5 cm towards the edge" and "1.5 cm away" the
    edge grasp's fingers slide off the box in the first; the middle one holds in both, so it goes
    first (without errors and with ``verify_order: confidence``: confidence order)."""
    import fgcore.transfer.pipeline as pipeline
    from fgcore.grasps import make_grasps_table

    box = trimesh.creation.box([0.04, 0.12, 0.04])
    p = np.array([[-0.02, 0.05, 0.0], [-0.02, 0.0, 0.0]])
    T = gripper.grasp_pose(p, np.tile([0, 0, -1.0], (2, 1)), np.tile([1.0, 0, 0], (2, 1)), np.full(2, 0.04))
    table = make_grasps_table(T, np.full(2, 0.04), origin="funcgrasp", confidence=np.array([5.0, 4.0]), rank=np.arange(2))
    cfg0 = TransferConfig(verify_top=2, verify_perturbations=0, verify_order="confidence")
    plain, held, robust = pipeline.verify_top(table, box, cfg0, SimConfig(), SerialRunner(), rng=np.random.default_rng(0))
    assert held == 2 and robust == 2 and plain.column("confidence").to_pylist() == [5.0, 4.0]
    shifts = np.tile(np.eye(4), (2, 1, 1))
    shifts[:, 1, 3] = [0.015, -0.015]
    monkeypatch.setattr(pipeline, "pose_errors", lambda n, translation, rotation_deg, rng: shifts[:n])
    cfg = TransferConfig(verify_top=2, verify_perturbations=2)
    out, held, robust = pipeline.verify_top(table, box, cfg, SimConfig(), SerialRunner(), rng=np.random.default_rng(0))
    assert held == 2 and robust == 1
    assert out.column("confidence").to_pylist() == [4.0, 5.0]


def test_reseat_rolls_a_side_grasp_of_a_long_wall_to_a_free_top_grasp():
    """A grasp across a 5 mm wall, approaching along the wall: the hand starts inside it. Rolled by
    90 deg about the closing axis it comes from above or below, starts free, and its contacts stay."""
    from fgcore.sim import start_free
    from fgcore.transfer.pipeline import _reseat
    from fgcore.transfer.primitive_transfer import TransferResult

    wall = trimesh.creation.box([0.005, 0.30, 0.04])
    T = gripper.grasp_pose(np.array([[-0.0025, 0.0, 0.0]]), np.array([[0, 1.0, 0]]), np.array([[1.0, 0, 0]]), np.array([0.005]))
    moved = TransferResult(T, np.array([0.005]), np.zeros(1, int), np.zeros(1, int), np.zeros(1), {})
    sim = SimConfig(decomposition_threshold=0.2, max_convex_hulls=2)
    assert not start_free(wall, T, None, sim)[0]
    same, n = _reseat(wall, moved, TransferConfig(), sim)  # reseat_rolls_deg () = off
    assert n == 0 and same is moved
    out, n = _reseat(wall, moved, TransferConfig(reseat_rolls_deg=(30, 90)), sim)
    assert n == 1 and start_free(wall, out.T, None, sim)[0]
    assert abs(abs(out.T[0, 2, 2]) - 1.0) < 1e-9  # approach along z now
    np.testing.assert_allclose(gripper.contacts(out.T, out.width), gripper.contacts(T, moved.width), atol=1e-12)
    blocked, n = _reseat(wall, moved, TransferConfig(reseat_rolls_deg=(10,)), sim)  # 10 deg still hits the wall
    assert n == 0 and np.array_equal(blocked.T, T)


def _targets_outputs(outcomes) -> list:
    """What the transfer stage writes of each outcome: the two grasp tables and the target NSGF."""
    return [(o.error, o.result.funcgrasp, o.result.fixed_transfer, {k: v.clone() for k, v in o.result.model_state.items()}) for o in outcomes]


def test_map_targets_on_a_two_node_ray_cluster_equals_local(source, ray_cluster, monkeypatch):
    """The per-target transfer fanned out as Ray tasks gives the local loop's tables and NSGFs exactly."""
    from fgcore.config import BaseConfig
    from fgcore.primitives.segnet import SegNetSpec, build_segnet
    from fgcore.transfer.fanout import map_targets
    from fgcore.transfer.run import TargetJob, TransferShared, compute_target

    cfg = TransferConfig(max_per_primitive=3, primitive_points=256, fit=FitConfig(iterations=10, lr=1e-4, points_per_iteration=512),
                         targets=TargetConfig(n_surface=1000), infer=InferConfig(n_points=800))
    seg = build_segnet(SegNetSpec(n_labels=32, width=16, k=8, n_points=256), seed=0)
    shared = TransferShared(BaseConfig(), cfg, SimConfig(), "mug", source, seg)
    jobs = []
    for k, r in enumerate((0.025, 0.028, 0.032)):
        mesh = trimesh.creation.cylinder(radius=r, height=0.12, sections=64)
        field = CylinderField(r, 0.12)
        field.scale = float(np.linalg.norm(mesh.extents))
        jobs.append(TargetJob({"view_id": f"v{k}", "object_id": f"cyl{k}", "T_cam_obj_est": None}, None, mesh, field))
    jobs.append(TargetJob({"view_id": "v3", "object_id": "failed", "T_cam_obj_est": None}, None, error="geometry failed: test"))
    monkeypatch.delenv("FUNCGRASP_RUNNER", raising=False)
    local = _targets_outputs(map_targets(compute_target, shared, iter(jobs[:3]), SerialRunner(), threads=1))
    monkeypatch.setenv("FUNCGRASP_RUNNER", "ray")
    outcomes = list(map_targets(compute_target, shared, iter(jobs), SerialRunner(), threads=1))
    assert outcomes[3].error == "geometry failed: test" and outcomes[3].result is None
    remote = _targets_outputs(outcomes[:3])
    assert [o[1].num_rows for o in local] == [o[1].num_rows for o in remote] and sum(o[1].num_rows for o in local) > 0
    for a, b in zip(local, remote):
        assert a[0] is None and b[0] is None
        assert a[1].equals(b[1]) and a[2].equals(b[2])
        assert a[3].keys() == b[3].keys() and all(torch.equal(a[3][k], b[3][k]) for k in a[3])


def test_gravity_torque_arm_known_answers():
    from fgcore.transfer.pipeline import gravity_torque_arm

    # top-down grasps closing along x with their contacts' middle at (0, y, 0): weight along -z at the origin
    p = np.array([[-0.02, 0.0, 0.0], [-0.02, 0.03, 0.0], [-0.02, -0.05, 0.01]])
    T = gripper.grasp_pose(p, np.tile([0, 0, -1.0], (3, 1)), np.tile([1.0, 0, 0], (3, 1)), np.full(3, 0.04))
    np.testing.assert_allclose(gravity_torque_arm(T, np.full(3, 0.04), np.zeros(3), np.array([0, 0, -1.0])), [0.0, 0.03, 0.05], atol=1e-12)
    # gravity along the closing axis turns nothing about it
    np.testing.assert_allclose(gravity_torque_arm(T, np.full(3, 0.04), np.zeros(3), np.array([1.0, 0, 0])), 0.0, atol=1e-12)


def test_verify_order_torque_arm_puts_the_grasp_nearer_the_weight_first():
    """Two top-down grasps on a box that both hold: 4 cm off its centre (higher confidence) and
    across its middle. ``verify_order: torque_arm`` puts the middle one first, ``confidence`` the other."""
    from fgcore.errors import ConfigError
    from fgcore.grasps import make_grasps_table
    from fgcore.transfer.pipeline import verify_top

    box = trimesh.creation.box([0.04, 0.12, 0.04])
    p = np.array([[-0.02, 0.04, 0.0], [-0.02, 0.0, 0.0]])
    T = gripper.grasp_pose(p, np.tile([0, 0, -1.0], (2, 1)), np.tile([1.0, 0, 0], (2, 1)), np.full(2, 0.04))
    table = make_grasps_table(T, np.full(2, 0.04), origin="funcgrasp", confidence=np.array([5.0, 4.0]), rank=np.arange(2))
    by = {}
    for order in ("confidence", "torque_arm"):
        out, held, _ = verify_top(table, box, TransferConfig(verify_top=2, verify_perturbations=0, verify_order=order), SimConfig(),
                                  SerialRunner(), down=np.array([0.0, 0.0, -1.0]))
        assert held == 2
        by[order] = out.column("confidence").to_pylist()
    assert by == {"confidence": [5.0, 4.0], "torque_arm": [4.0, 5.0]}
    with pytest.raises(ConfigError, match="transfer.verify_order"):
        from fgcore.config import from_dict

        from_dict(TransferConfig, {"verify_order": "height"}, "transfer")
