"""Shared NSGF test fixtures: a synthetic cylinder label set (side grasps across the diameter)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from fgcore import gripper

R_CYL, H_CYL = 0.03, 0.12


def cylinder_labels(n: int = 300, seed: int = 0):
    """Side grasps across a cylinder's diameter: baseline horizontal, approach tangential.

    Approach angles theta in [0, pi) so each surface point has one orientation family; grasps in
    the lower half (z < 0) are labelled successful, the upper half failed (a learnable pattern).
    Returns mesh, T (n, 4, 4), width (n,), success (n,).
    """
    rng = np.random.default_rng(seed)
    mesh = trimesh.creation.cylinder(radius=R_CYL, height=H_CYL, sections=64)
    th = rng.uniform(0, np.pi, n)
    z = rng.uniform(-H_CYL / 2 + 0.012, H_CYL / 2 - 0.012, n)
    b = np.stack([np.cos(th), np.sin(th), 0 * th], 1)
    a = np.stack([-np.sin(th), np.cos(th), 0 * th], 1)
    left = np.stack([0 * th, 0 * th, z], 1) - R_CYL * b
    T = gripper.grasp_pose(left, a, b, np.full(n, 2 * R_CYL))
    return mesh, T, np.full(n, gripper.MAX_WIDTH), z < 0.0


@pytest.fixture(scope="session")
def cylinder():
    return cylinder_labels()
