"""Antipodal grasp candidates on a mesh, labelled by the simulator.

A candidate: a surface point p (area-uniform), a direction d inside the friction cone about the
inward normal -n(p), the opposite contact q = the first exit of the ray p + s d (embree / trimesh
ray casting) whose outward normal is also inside the cone about d; widths |q - p| above
``max_width`` are rejected. The baseline is b = d, the approach a is perpendicular to b at a
uniform random roll about the grasp axis, and the contact depth along a is jittered by an
approach stand-off. ``fgcore.gripper.grasp_pose`` builds ``T_obj_gripper``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fgcore import gripper
from fgcore.config import check
from fgcore.errors import FuncGraspError


@dataclass(frozen=True)
class AntipodalConfig:
    """Antipodal sampler settings."""

    cone_angle: float = 0.3
    """Half angle (rad) of the friction cone the grasp axis must lie in at both contacts
    (atan(0.3) ~ friction 0.31, conservative against the simulator's 1.0)."""
    max_width: float = 0.075
    """Largest accepted contact distance (m), below the 0.08 m opening to leave clearance."""
    min_width: float = 0.002
    """Smallest accepted contact distance (m)."""
    depth_min: float = -0.012
    """Contact depth offset range along the approach, relative to the finger contact centre
    (m, negative = deeper in the hand)."""
    standoff: float = 0.004
    """Largest stand-off (m): the contact may lie up to this far towards the fingertips."""
    oversample: int = 4
    """Surface samples drawn per wanted candidate in each round."""

    def validate(self) -> None:
        check(0 < self.cone_angle < np.pi / 2, "cone_angle", "must be in (0, pi/2)")
        check(0 < self.min_width < self.max_width <= gripper.MAX_WIDTH, "max_width", "need 0 < min_width < max_width <= 0.08")
        check(self.depth_min <= 0 <= self.standoff, "standoff", "need depth_min <= 0 <= standoff")
        check(self.oversample >= 1, "oversample", "must be >= 1")


def _perpendicular_basis(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) unit vectors -> two (N, 3) unit vectors u, w with (u, w, v) orthonormal."""
    helper = np.where(np.abs(v[:, [0]]) < 0.9, np.array([[1.0, 0, 0]]), np.array([[0, 1.0, 0]]))
    u = np.cross(v, helper)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    return u, np.cross(v, u)


def cone_directions(axis: np.ndarray, half_angle: float, rng: np.random.Generator) -> np.ndarray:
    """(N, 3) unit directions uniform (by solid angle) in the cone of ``half_angle`` about (N, 3) unit ``axis``."""
    n = len(axis)
    cos_t = 1.0 - rng.random(n) * (1.0 - np.cos(half_angle))
    sin_t = np.sqrt(np.maximum(0.0, 1.0 - cos_t**2))
    phi = rng.random(n) * 2 * np.pi
    u, w = _perpendicular_basis(axis)
    return cos_t[:, None] * axis + sin_t[:, None] * (np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * w)


def _antipodal_pairs(mesh, n: int, cfg: AntipodalConfig, rng: np.random.Generator):
    """One round: (p (K, 3), q (K, 3)) antipodal contact pairs, K <= n * oversample."""
    m = n * cfg.oversample
    pts, face = mesh.sample(m, return_index=True, seed=rng)
    normals = mesh.face_normals[face]
    d = cone_directions(-normals, cfg.cone_angle, rng)
    origins = pts + 1e-5 * d
    loc, ray_idx, tri = mesh.ray.intersects_location(origins, d, multiple_hits=False)
    if len(ray_idx) == 0:
        return np.zeros((0, 3)), np.zeros((0, 3))
    order = np.argsort(ray_idx, kind="stable")
    loc, ray_idx, tri = loc[order], ray_idx[order], tri[order]
    p, dd = pts[ray_idx], d[ray_idx]
    width = np.linalg.norm(loc - p, axis=1)
    cos_exit = np.sum(mesh.face_normals[tri] * dd, axis=1)
    ok = (width >= cfg.min_width) & (width <= cfg.max_width) & (cos_exit >= np.cos(cfg.cone_angle))
    return p[ok], loc[ok]


def sample_antipodal(mesh, n: int, rng: np.random.Generator, config: AntipodalConfig | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``n`` antipodal grasp candidates on ``mesh`` (object frame, metres).

    Returns
    -------
    T_obj_gripper : (n, 4, 4) float64 poses (ACRONYM panda convention).
    widths : (n,) float64 contact distances |q - p| (m).

    Raises a one-line ``FuncGraspError`` when the mesh yields no antipodal pairs.
    """
    cfg = config or AntipodalConfig()
    if n < 1:
        raise FuncGraspError(f"n_grasps: must be >= 1, got {n}")
    if len(mesh.faces) == 0:
        raise FuncGraspError("object mesh: has no faces")
    ps, qs = [], []
    have = 0
    for _ in range(50):
        p, q = _antipodal_pairs(mesh, max(n - have, 16), cfg, rng)
        ps.append(p)
        qs.append(q)
        have += len(p)
        if have >= n:
            break
    p, q = np.concatenate(ps)[:n], np.concatenate(qs)[:n]
    if len(p) < n:
        raise FuncGraspError(f"object mesh: found only {len(p)} of {n} antipodal grasps (too large for the gripper?)")
    b = q - p
    w = np.linalg.norm(b, axis=1)
    b /= w[:, None]
    u, v = _perpendicular_basis(b)
    roll = rng.random(n) * 2 * np.pi
    a = np.cos(roll)[:, None] * u + np.sin(roll)[:, None] * v
    T = gripper.grasp_pose(p, a, b, w)
    shift = cfg.depth_min + rng.random(n) * (cfg.standoff - cfg.depth_min)
    T[:, :3, 3] -= shift[:, None] * T[:, :3, 2]
    return T, w


def label_mesh(mesh, n: int, rng: np.random.Generator, sim_config=None, runner=None,
               config: AntipodalConfig | None = None, progress: bool = True):
    """Sample ``n`` antipodal candidates and judge them in the simulator.

    Returns (T_obj_gripper (n, 4, 4), widths (n,), results: list[TrialResult]).
    """
    from fgcore.sim import run_trials

    T, w = sample_antipodal(mesh, n, rng, config)
    results = run_trials(mesh, T, w, sim_config, runner, progress=progress)
    return T, w, results
