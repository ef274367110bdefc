"""Antipodal sampler and labeller on tiny procedural meshes."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from fgcore import gripper
from fgcore.errors import FuncGraspError
from fgcore.labelling import AntipodalConfig, label_mesh, sample_antipodal
from fgcore.labelling.width import contact_widths
from fgcore.sim import SerialRunner
from fgcore.transforms import is_rigid


@pytest.fixture(scope="module")
def box():
    return trimesh.creation.box([0.03, 0.05, 0.12])


def test_candidates_are_antipodal_and_consistent_with_gripper_model(box):
    cfg = AntipodalConfig()
    T, w = sample_antipodal(box, 200, np.random.default_rng(0), cfg)
    assert T.shape == (200, 4, 4) and is_rigid(T).all()
    assert (w <= cfg.max_width + 1e-9).all()
    # entry and exit normals within 0.3 rad of the axis must be opposite faces: widths are the
    # box's 0.03 or 0.05 (up to the 1/cos(0.3) slant), never across the 0.12 length (> max_width)
    slant = 1 / np.cos(0.3) + 1e-6
    assert np.all(((w >= 0.03 - 1e-6) & (w <= 0.03 * slant)) | ((w >= 0.05 - 1e-6) & (w <= 0.05 * slant)))
    assert (w < 0.04).any() and (w > 0.04).any()
    # contacts of the gripper model lie on the box surface, after undoing the depth jitter
    c = gripper.contacts(T, w)
    axis = c[:, 1] - c[:, 0]
    np.testing.assert_allclose(np.linalg.norm(axis, axis=1), w, atol=1e-9)
    np.testing.assert_allclose(np.abs(np.einsum("ni,ni->n", axis / w[:, None], T[:, :3, 2])), 0, atol=1e-9)
    # contact points lie on the box surface up to the approach jitter (depth_min..standoff)
    d = np.abs(c.reshape(-1, 3)) - np.array([0.015, 0.025, 0.06])
    assert (d.max(axis=1) < 0.0121).all()
    # the baseline is along a box axis within the friction cone
    assert (np.abs(T[:, :3, 0]).max(axis=1) > np.cos(0.3) - 1e-9).all()


def test_same_seed_same_candidates(box):
    a = sample_antipodal(box, 50, np.random.default_rng(3))
    b = sample_antipodal(box, 50, np.random.default_rng(3))
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


def test_label_mesh_box_mostly_succeeds_and_is_collision_free(box):
    T, w, res, stats = label_mesh(box, 24, np.random.default_rng(0), runner=SerialRunner(), progress=False)
    assert len(res) == 24 and stats["n_candidates"] >= 24
    assert not any(r.reason == "initial_collision" for r in res)
    assert np.mean([r.success for r in res]) > 0.6


def test_label_mesh_verdicts_are_those_of_the_chosen_start(box):
    """Labels are the simulator's verdicts under the protocol asked for: fully open by default
    (as evaluate), or pre-shaped at the contact distance + margin."""
    from fgcore.sim import run_trials

    for open_start in (True, False):
        T, w, res, _ = label_mesh(box, 12, np.random.default_rng(1), runner=SerialRunner(), progress=False, open_start=open_start)
        again = run_trials(box, T, None if open_start else w, runner=SerialRunner(), progress=False)
        assert [r.reason for r in res] == [r.reason for r in again]
    # the two protocols disagree on some of these grasps, so a labeller ignoring the flag fails above
    other = run_trials(box, T, None, runner=SerialRunner(), progress=False)
    assert [r.reason for r in res] != [r.reason for r in other]


def test_contact_widths_known_answer(box):
    T = gripper.grasp_pose(np.array([[-0.015, 0, 0.0], [-0.015, 0.0, 0.2]]), np.array([[0, 1.0, 0]] * 2),
                           np.array([[1.0, 0, 0]] * 2), np.array([0.03, 0.03]))
    np.testing.assert_allclose(contact_widths(box, T), [0.03, 0.0], atol=1e-6)


def test_bad_inputs():
    big = trimesh.creation.icosphere(subdivisions=2, radius=0.2)
    with pytest.raises(FuncGraspError, match="antipodal"):
        sample_antipodal(big, 10, np.random.default_rng(0))
    with pytest.raises(FuncGraspError, match="n_grasps"):
        sample_antipodal(trimesh.creation.box([0.03] * 3), 0, np.random.default_rng(0))
