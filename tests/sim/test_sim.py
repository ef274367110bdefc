"""Grasp simulator: known verdicts on tiny procedural meshes, invariances, determinism, bad input."""

from __future__ import annotations

import os

import numpy as np
import pytest
import trimesh

from fgcore.errors import FuncGraspError
from fgcore.gripper import ROLL_180, grasp_pose
from fgcore.sim import LocalRunner, SerialRunner, SimConfig, run_trials, start_free, summarize
from fgcore.sim.decompose import convex_parts

CFG = SimConfig(protocol="shake")  # the ACRONYM-like protocol; lift is tested separately


def top_grasp(half_height: float, x: float = 0.0, width: float = 0.04, depth: float = 0.025) -> np.ndarray:
    """(1, 4, 4) top-down grasp, fingers along x, contact centre ``depth`` below the top face."""
    p = np.array([[x - width / 2, 0.0, half_height - depth]])
    return grasp_pose(p, np.array([[0, 0, -1.0]]), np.array([[1.0, 0, 0]]), np.array([width]))


def run(mesh, T, widths=None, config=CFG):
    return run_trials(mesh, T, widths, config, SerialRunner(), progress=False)


def test_centred_grasp_on_box_and_cylinder_succeeds(box, cylinder):
    assert run(box, top_grasp(0.05))[0].reason == "success"
    side = grasp_pose(np.array([[-0.025, 0, 0.0]]), np.array([[0, 1.0, 0]]), np.array([[1.0, 0, 0]]), np.array([0.05]))
    res = run(cylinder, np.concatenate([top_grasp(0.05, width=0.05), side]))
    assert [r.reason for r in res] == ["success", "success"]
    assert 0.035 < res[0].width < 0.055 + 2 * CFG.collision_margin  # fingers stopped on the 5 cm cylinder (grown by the margin)


def test_lift_protocol_holds_centred_grasp(box):
    res = run(box, top_grasp(0.05), config=SimConfig(protocol="lift"))
    assert res[0].reason == "success"


def test_grasp_5cm_away_has_no_contact(box):
    res = run(box, top_grasp(0.05, x=0.05 + 0.04))
    assert res[0].reason == "no_contact" and not res[0].success


def test_intersecting_gripper_is_initial_collision(box):
    res = run(box, top_grasp(0.05, depth=0.09))  # hand body sunk into the box
    assert res[0].reason == "initial_collision"


def test_start_free_agrees_with_the_trials_start_test(box):
    T = np.concatenate([top_grasp(0.05), top_grasp(0.05, depth=0.09), top_grasp(0.05, x=0.09),
                        np.full((1, 4, 4), np.nan)])
    free = start_free(box, T, None, CFG)
    assert free.tolist() == [True, False, True, False]  # the NaN pose is not free
    reasons = [r.reason for r in run(box, T)]
    assert [r != "initial_collision" for r in reasons[:3]] == free[:3].tolist()
    # a start at the closing width + margin is narrower than fully open: a 4 cm box between
    # fingers that start 1 cm wider than a 1 cm "width" collides, fully open it does not
    assert start_free(box, top_grasp(0.05), np.array([0.01]), CFG).tolist() == [False]
    with pytest.raises(FuncGraspError, match="widths"):
        start_free(box, T, np.zeros(2), CFG)


def test_concave_object_verdicts_do_not_depend_on_trial_order():
    """Bullet keeps contact caches of a compound (decomposed) object across restoreState; the world
    is rebuilt after every trial, so a verdict is a function of the trial alone (the old
    save/restore world changed 11 of 200 mug label verdicts when run in reverse order)."""
    from fgcore.dataset.procedural import mug
    from fgcore.labelling.antipodal import sample_antipodal

    mesh = mug(np.random.default_rng(3)).mesh
    T, _ = sample_antipodal(mesh, 80, np.random.default_rng(0))
    fwd = [(r.reason, r.width) for r in run(mesh, T)]
    rev = [(r.reason, r.width) for r in run(mesh, T[::-1].copy())][::-1]
    assert fwd == rev
    assert len({r for r, _ in fwd}) > 1  # a mix of verdicts, not one trivial answer


def test_first_trial_of_a_simulator_equals_a_later_one():
    """A new simulator's first trial runs in the same world as every later one (its bodies are
    rebuilt once when it is made): on this compound mug, trial 33 closed 0.07 mm wider as the
    first trial than after others before (22 Dec 2026), so a verdict depended on being the first
    trial of its worker."""
    from fgcore.dataset.procedural import mug
    from fgcore.labelling.antipodal import sample_antipodal
    from fgcore.sim.runner import object_spec
    from fgcore.sim.world import GraspSimulator

    mesh = mug(np.random.default_rng(3)).mesh
    T, _ = sample_antipodal(mesh, 80, np.random.default_rng(0))
    T = T[:40]
    spec = object_spec(mesh, CFG)
    sim = GraspSimulator(spec, CFG)
    in_turn = [(r.reason, r.width) for r in (sim.trial(t) for t in T)]
    sim.close()
    for i in range(26, 40):
        sim = GraspSimulator(spec, CFG)
        r = sim.trial(T[i])
        sim.close()
        assert (r.reason, r.width) == in_turn[i], i


def test_roll_180_same_verdict(box, cylinder):
    T = np.concatenate([top_grasp(0.05), top_grasp(0.05, x=0.09), top_grasp(0.05, depth=0.0)])
    for mesh in (box, cylinder):
        a = [r.success for r in run(mesh, T)]
        b = [r.success for r in run(mesh, T @ ROLL_180)]
        assert a == b


def test_same_trial_twice_same_verdict_any_batching(box):
    rng = np.random.default_rng(0)
    T = np.concatenate([top_grasp(0.05, x=x, depth=d) for x, d in zip(rng.uniform(-0.03, 0.03, 6), rng.uniform(0, 0.04, 6))])
    T = np.concatenate([T, T])
    serial = run_trials(box, T, None, CFG, SerialRunner(), batch_size=5, progress=False)
    pooled = run_trials(box, T, None, CFG, LocalRunner(processes=2), batch_size=3, progress=False)
    key = lambda rs: [(r.success, r.reason) for r in rs]  # noqa: E731
    assert key(serial) == key(pooled) and key(serial[:6]) == key(serial[6:])
    np.testing.assert_array_equal([r.width for r in serial], [r.width for r in pooled])
    assert len({r.reason for r in serial}) >= 2  # the poses exercise more than one outcome


def test_local_runner_keeps_its_worker_pool_between_calls(box):
    """Later calls reuse the process's pool (no new fork per call) with the same verdicts; the
    pool is keyed by process id, so a forked child would start its own; close_pools stops it."""
    from fgcore.sim import runner as R

    T = np.concatenate([top_grasp(0.05, x=x) for x in (-0.02, 0.0, 0.02, 0.2)])
    first = run_trials(box, T, None, CFG, LocalRunner(processes=2), batch_size=1, progress=False)
    pool = R._POOLS[(os.getpid(), 2)]
    second = run_trials(box, T[::-1].copy(), None, CFG, LocalRunner(processes=2), batch_size=2, progress=False)[::-1]
    assert R._POOLS[(os.getpid(), 2)] is pool and R.worker_pool(2) is pool
    assert [(r.success, r.reason) for r in first] == [(r.success, r.reason) for r in second]
    assert [r.reason for r in first] == [r.reason for r in run(box, T)]  # as in this process
    R.close_pools()
    assert (os.getpid(), 2) not in R._POOLS and R.worker_pool(2) is not pool


def test_nan_and_non_orthonormal_poses_rejected_and_counted(box):
    T = np.concatenate([top_grasp(0.05)] * 3)
    T[1, 0, 0] = np.nan
    T[2, :3, :3] *= 1.1
    res = run(box, T)
    assert [r.reason for r in res] == ["success", "invalid_pose", "invalid_pose"]
    assert summarize(res)["n_invalid_pose"] == 2


def test_exploding_object_is_unstable_not_a_crash(box):
    # an absurd finger force on a featherweight object makes the solver blow up
    cfg = SimConfig(finger_force=1e6, finger_speed=50.0, min_mass=1e-4, density=1e-3, max_object_speed=0.5)
    res = run(box, top_grasp(0.05), config=cfg)
    assert res[0].reason == "unstable" and not res[0].success


def test_bad_inputs(box):
    with pytest.raises(FuncGraspError, match="T_obj_gripper"):
        run(box, np.eye(4))
    with pytest.raises(FuncGraspError, match="widths"):
        run(box, top_grasp(0.05), widths=np.array([0.04, 0.04]))
    with pytest.raises(FuncGraspError, match="object mesh"):
        run(trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=int)), top_grasp(0.05))
    with pytest.raises(FuncGraspError, match="LocalRunner"):
        LocalRunner(processes=0)


def test_concave_object_gets_several_parts_and_open_mesh_decomposes():
    outer = trimesh.creation.box([0.08, 0.08, 0.08])
    inner = trimesh.creation.box([0.06, 0.06, 0.08])
    inner.apply_translation([0, 0, 0.02])
    cup = outer.difference(inner)
    fast = dict(mcts_iterations=10, mcts_nodes=5, resolution=300, preprocess_resolution=20, mcts_max_depth=2)
    parts = convex_parts(cup, threshold=0.1, max_hulls=8, **fast)
    assert len(parts) >= 3  # walls and bottom, never one hull filling the cavity
    hull_volume = sum(trimesh.Trimesh(v, f).convex_hull.volume for v, f in parts)
    assert cup.volume * 0.95 < hull_volume < 0.8 * cup.convex_hull.volume  # the cavity stays empty
    open_box = trimesh.creation.box([0.04, 0.04, 0.04])
    open_box.update_faces(np.arange(len(open_box.faces)) >= 2)  # drop one face (two triangles)
    assert not open_box.is_watertight
    parts = convex_parts(open_box, **fast)
    assert len(parts) == 1 and np.allclose(trimesh.Trimesh(*parts[0]).bounds, open_box.bounds)


@pytest.mark.parametrize("protocol", ["shake", "lift"])
def test_both_protocols_known_verdicts_and_roll_invariance(box, protocol):
    cfg = SimConfig(protocol=protocol)
    T = np.concatenate([top_grasp(0.05), top_grasp(0.05, x=0.09), top_grasp(0.05, depth=0.09)])
    res = run(box, T, config=cfg)
    assert [r.reason for r in res] == ["success", "no_contact", "initial_collision"]
    assert [r.success for r in run(box, T @ ROLL_180, config=cfg)] == [r.success for r in res]


def test_lift_rejects_zero_gravity_direction(box):
    with pytest.raises(FuncGraspError, match="gravity_dir"):
        run_trials(box, top_grasp(0.05), None, SimConfig(protocol="lift"), SerialRunner(), gravity_dir=(0, 0, 0), progress=False)


def test_thin_wall_pinch_holds():
    """A 1.2 mm wall pinched between the pads is held (ShapeNet bowls and mugs have 1-2 mm rims;
    the fully-closed test at 2 mm called such pinches "slipped_closing", 46 of 100 FleX-successful
    grasps of one ACRONYM bowl)."""
    plate = trimesh.creation.box([0.0012, 0.06, 0.06])
    res = run(plate, top_grasp(0.03, width=0.0012, depth=0.02))
    assert res[0].reason == "success" and res[0].width < 0.005 + 2 * CFG.collision_margin
    assert res[0].closing_motion < 0.01 and res[0].shaking_motion < 0.01  # held still, not chased


@pytest.mark.acronym
def test_acronym_verdicts_independent_of_order_batching_and_workers(acronym_dir):
    from fgcore.acronym import load_acronym_mesh, read_acronym

    h5 = next(acronym_dir.glob("grasps/Bowl_8bb057d1*.h5"), None)
    if h5 is None:
        pytest.skip("ACRONYM bowl 8bb057d1 absent")
    g = read_acronym(h5)
    mesh = load_acronym_mesh(h5)
    T = g.transforms[::33][:60]  # spread over the file: a mix of FleX outcomes
    key = lambda rs: [(r.reason, r.width) for r in rs]  # noqa: E731
    serial = key(run_trials(mesh, T, None, CFG, SerialRunner(), batch_size=60, progress=False))
    pooled = key(run_trials(mesh, T, None, CFG, LocalRunner(processes=2), batch_size=7, progress=False))
    reverse = key(run_trials(mesh, T[::-1].copy(), None, CFG, LocalRunner(processes=2), batch_size=11, progress=False))[::-1]
    assert serial == pooled == reverse
    assert len({r for r, _ in serial}) > 1


def test_simplified_hull_is_inside_and_within_tolerance():
    from scipy.spatial import ConvexHull

    from fgcore.sim.decompose import simplify_hull

    sphere = trimesh.creation.icosphere(subdivisions=4, radius=0.03)  # 2,562 vertices
    sub = simplify_hull(sphere.vertices, 0.0005)
    assert 20 < len(sub) < 400
    assert (np.abs(sphere.vertices[:, None] - sub[None]).sum(2).min(0) < 1e-12).all()  # a subset: never grows
    eq = ConvexHull(sub).equations
    assert (sphere.vertices @ eq[:, :3].T + eq[:, 3]).max(1).max() <= 0.0005 + 1e-12
    assert ConvexHull(sub).volume > 0.97 * ConvexHull(sphere.vertices).volume
    box = trimesh.creation.box([0.02, 0.03, 0.04])
    assert len(simplify_hull(box.vertices, 0.0005)) == 8  # a box is already minimal


def test_corrupt_cached_decomposition_is_rebuilt(tmp_path, monkeypatch):
    from fgcore.sim.decompose import decomposition, simplified, valid_parts_file

    monkeypatch.setenv("FUNCGRASP_CACHE", str(tmp_path))
    box = trimesh.creation.box([0.02, 0.03, 0.04])
    path = decomposition(box)
    assert valid_parts_file(path)
    good = path.read_bytes()
    for garbage in (b"\x00\xff garbage", b"o part_0\nv 1 2\nf 1 2 3\n", b""):
        path.write_bytes(garbage)
        assert not valid_parts_file(path)
        assert decomposition(box) == path and path.read_bytes() == good  # rebuilt, same content
    edited = good.replace(b"0.0", b"0.5", 3)  # still a well-formed decomposition, but not the one cached
    path.write_bytes(edited)
    assert not valid_parts_file(path)  # the content hash beside it catches what parsing cannot
    assert decomposition(box) == path and path.read_bytes() == good
    small = simplified(path, 0.0005)
    small.write_bytes(b"v nan nan nan\n")
    assert valid_parts_file(simplified(path, 0.0005))


def test_decimation_keeps_the_surface_and_is_deterministic():
    from fgcore.sim.decompose import decimated, is_clean

    sphere = trimesh.creation.icosphere(subdivisions=5, radius=0.03)  # 20,480 faces
    small = decimated(sphere, 2000)
    assert len(small.faces) <= 2000 and small.is_watertight and abs(small.volume - sphere.volume) < 0.01 * sphere.volume
    assert np.abs(np.linalg.norm(small.vertices, axis=1) - 0.03).max() < 0.001  # within 1 mm of the sphere
    assert np.array_equal(decimated(sphere, 2000).vertices, small.vertices)  # same input, same mesh
    assert decimated(sphere, 0) is sphere and decimated(small, 5000) is small  # off / already small enough
    crossed = trimesh.util.concatenate([trimesh.creation.box([0.04, 0.01, 0.01]), trimesh.creation.box([0.01, 0.04, 0.01])])
    crossed = trimesh.Trimesh(*trimesh.remesh.subdivide_to_size(crossed.vertices, crossed.faces, 0.001))
    assert decimated(crossed, 200) is crossed  # two boxes through each other: never clean, kept as it is
    assert is_clean(sphere) and is_clean(small) and not is_clean(crossed)  # the test decimated applies


def test_decimated_fast_decomposition_has_its_own_cache_entry_and_keeps_the_cavity(tmp_path, monkeypatch):
    from fgcore.sim.decompose import decimated, decomposition, load_parts

    monkeypatch.setenv("FUNCGRASP_CACHE", str(tmp_path))
    cup = trimesh.creation.annulus(r_min=0.03, r_max=0.035, height=0.08, sections=256)  # a tube: 2,048 faces, concave
    assert decimated(cup, 400) is not cup  # decimates clean: CoACD runs on 400 faces without its pre-processing
    fast = decomposition(cup, 0.2, 8, faces=400, effort="fast")
    assert fast != decomposition(cup, 0.2, 8, faces=400, effort="standard") != decomposition(cup, 0.2, 8)
    parts = load_parts(fast)
    assert 3 <= len(parts) <= 8
    points = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.02]])  # on the tube's axis, inside its hole
    inside = [trimesh.Trimesh(v, f).convex_hull.contains(points).any() for v, f in parts]
    assert not any(inside)  # the parts never fill the tube's hole
    with pytest.raises(FuncGraspError, match="effort"):
        decomposition(cup, 0.2, 8, effort="quick")
    from fgcore.config import from_dict

    with pytest.raises(FuncGraspError, match="decomposition_effort"):
        from_dict(SimConfig, {"decomposition_effort": "quick"}, "sim")


def test_vhacd_effort_keeps_the_cavity_is_deterministic_and_has_its_own_cache_entry(tmp_path, monkeypatch, capfd):
    from fgcore.sim.decompose import decomposition, load_parts

    monkeypatch.setenv("FUNCGRASP_CACHE", str(tmp_path))
    tube = trimesh.creation.annulus(r_min=0.03, r_max=0.035, height=0.08, sections=256)
    path = decomposition(tube, 0.2, 8, faces=400, effort="vhacd")
    assert "V-HACD" not in capfd.readouterr().out  # its console output is silenced
    assert path not in (decomposition(tube, 0.2, 8, faces=400, effort="fast"), decomposition(tube, 0.2, 8))
    parts = load_parts(path)
    assert len(parts) >= 3
    vertices = np.concatenate([v for v, _ in parts])
    radius = np.linalg.norm(vertices[:, :2], axis=1)
    assert radius.min() > 0.03 - 0.003 and radius.max() < 0.035 + 0.003  # the wall, within ~1.5 voxels
    points = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.02], [0.02, 0.0, -0.03]])  # inside the tube's hole
    assert not any(trimesh.Trimesh(v, f).convex_hull.contains(points).any() for v, f in parts)
    again = tmp_path / "again"
    monkeypatch.setenv("FUNCGRASP_CACHE", str(again))
    assert decomposition(tube, 0.2, 8, faces=400, effort="vhacd").read_bytes() == path.read_bytes()  # deterministic
    from fgcore.config import from_dict
    from fgcore.transfer.pipeline import TransferConfig

    assert from_dict(SimConfig, {"decomposition_effort": "vhacd"}, "sim").decomposition_effort == "vhacd"
    with pytest.raises(FuncGraspError, match="filter_decomposition_effort"):
        from_dict(TransferConfig, {"filter_decomposition_effort": "vhacd2"}, "transfer")


def test_a_carried_decomposition_seeds_another_machines_cache(tmp_path, monkeypatch):
    import fgcore.sim.decompose as dec
    from fgcore.sim.runner import decomposition_for

    cfg = SimConfig(decomposition_threshold=0.2, max_convex_hulls=8, decomposition_faces=400, decomposition_effort="fast")
    tube = trimesh.creation.annulus(r_min=0.03, r_max=0.035, height=0.08, sections=128)
    monkeypatch.setenv("FUNCGRASP_CACHE", str(tmp_path / "here"))
    made = decomposition_for(tube, cfg)
    carried = dec.carry(made, tmp_path / "artifact" / "decomp")
    assert carried.name == made.name and carried.read_bytes() == made.read_bytes()
    monkeypatch.setenv("FUNCGRASP_CACHE", str(tmp_path / "there"))  # another machine: an empty cache
    assert dec.seed_cache(tmp_path / "missing") == 0
    assert dec.seed_cache(tmp_path / "artifact" / "decomp") == 1
    monkeypatch.setattr(dec, "convex_parts", lambda *a, **k: pytest.fail("CoACD ran although the decomposition was carried"))
    found = decomposition_for(tube, cfg)
    assert found.parent.parent == tmp_path / "there" and found.read_bytes() == made.read_bytes()
    assert dec.seed_cache(tmp_path / "artifact" / "decomp") == 0  # already there
    # a carried file that no longer matches its content hash is never copied
    monkeypatch.setenv("FUNCGRASP_CACHE", str(tmp_path / "third"))
    carried.write_bytes(carried.read_bytes().replace(b"0.0", b"0.5", 2))
    assert dec.seed_cache(tmp_path / "artifact" / "decomp") == 0 and not list((tmp_path / "third").rglob("*.obj"))
    with pytest.raises(FuncGraspError, match="nothing to carry"):
        dec.carry(carried, tmp_path / "elsewhere")


def test_prefetched_decompositions_equal_the_ones_made_in_process(tmp_path, monkeypatch):
    """Two spawned single-threaded workers write the same cache files, byte for byte, as this
    process does one after another; cached meshes (and repeats) are not computed again."""
    from fgcore.sim.decompose import decimated
    from fgcore.sim.runner import decomposition_for, prefetch_decompositions

    cfg = SimConfig(decomposition_threshold=0.2, max_convex_hulls=8, decomposition_faces=400, decomposition_effort="fast")
    tubes = [trimesh.creation.annulus(r_min=r, r_max=r + 0.005, height=0.08, sections=128) for r in (0.03, 0.025, 0.02)]
    assert all(decimated(t, 400) is not t for t in tubes)
    monkeypatch.setenv("FUNCGRASP_CACHE", str(tmp_path / "serial"))
    serial = [decomposition_for(t, cfg).read_bytes() for t in tubes]
    monkeypatch.setenv("FUNCGRASP_CACHE", str(tmp_path / "prefetched"))
    assert prefetch_decompositions(tubes + tubes[:1], cfg, processes=2) == 3
    paths = [decomposition_for(t, cfg) for t in tubes]
    assert all(p.parent.parent == tmp_path / "prefetched" for p in paths)
    assert [p.read_bytes() for p in paths] == serial
    assert prefetch_decompositions(tubes, cfg, processes=2) == 0  # all cached now
