"""Antipodal grasp candidates on a mesh, labelled by the simulator.

A candidate: a surface point p (area-uniform), a direction d inside the friction cone about the
inward normal -n(p), the opposite contact q = the first exit of the ray p + s d (embree / trimesh
ray casting) whose outward normal is also inside the cone about d; widths |q - p| above
``max_width`` are rejected. The baseline is b = d, the approach a is perpendicular to b at a
uniform random roll about the grasp axis, and the contact depth along a is jittered by an
approach stand-off. ``fgcore.gripper.grasp_pose`` builds ``T_obj_gripper``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from fgcore import gripper
from fgcore.config import check
from fgcore.errors import FuncGraspError
from fgcore.lazy import lazy

log = logging.getLogger(__name__)

fg_sim = lazy("fgcore.sim")


@dataclass(frozen=True)
class AntipodalConfig:
    """Antipodal sampler settings."""

    cone_angle: float = 0.3
    """Half angle (rad) of the friction cone the grasp axis must lie in at both contacts
    (atan(0.3) ~ friction 0.31, conservative against the simulator's 1.0)."""
    max_width: float = 0.075
    """Largest accepted contact distance (m), below the gripper's stroke to leave clearance."""
    min_width: float = 0.002
    """Smallest accepted contact distance (m)."""
    depth_min: float = -0.012
    """Contact depth offset range along the approach, relative to the finger contact centre
    (m, negative = deeper in the hand)."""
    standoff: float = 0.004
    """Largest stand-off (m): the contact may lie up to this far towards the fingertips."""
    oversample: int = 4
    """Surface samples drawn per wanted candidate in each round."""
    rolls: int = 8
    """Random rolls tried per contact pair; the first whose coarse hand probes (palm and finger
    points) lie outside the mesh is kept, so few candidates start in collision."""

    def validate(self) -> None:
        check(0 < self.cone_angle < np.pi / 2, "cone_angle", "must be in (0, pi/2)")
        check(0 < self.min_width < self.max_width <= gripper.MAX_WIDTH, "max_width",
              f"need 0 < min_width < max_width <= {gripper.MAX_WIDTH} (the gripper's stroke)")
        check(self.depth_min <= 0 <= self.standoff, "standoff", "need depth_min <= 0 <= standoff")
        check(self.oversample >= 1, "oversample", "must be >= 1")
        check(self.rolls >= 1, "rolls", "must be >= 1")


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
    """One round: (p (K, 3), q (K, 3)) antipodal contact pairs, K <= n * oversample.

    Every exit of the ray through the object within ``max_width`` whose outward normal lies in
    the cone is a candidate (a thin wall gives the wall pinch, the far side of a mug's body the
    grasp around it); one candidate per ray is drawn uniformly.
    """
    m = n * cfg.oversample
    pts, face = mesh.sample(m, return_index=True, seed=rng)
    normals = mesh.face_normals[face]
    d = cone_directions(-normals, cfg.cone_angle, rng)
    origins = pts + 1e-5 * d
    loc, ray_idx, tri = mesh.ray.intersects_location(origins, d, multiple_hits=True)
    if len(ray_idx) == 0:
        return np.zeros((0, 3)), np.zeros((0, 3))
    width = np.linalg.norm(loc - pts[ray_idx], axis=1)
    cos_exit = np.sum(mesh.face_normals[tri] * d[ray_idx], axis=1)
    ok = (width >= cfg.min_width) & (width <= cfg.max_width) & (cos_exit >= np.cos(cfg.cone_angle))
    loc, ray_idx, width = loc[ok], ray_idx[ok], width[ok]
    # one exit per ray, uniformly among its valid exits (deterministic given rng)
    order = np.lexsort((width, ray_idx))
    loc, ray_idx = loc[order], ray_idx[order]
    key = rng.random(len(ray_idx))
    pick = np.lexsort((key, ray_idx))
    first = np.ones(len(pick), dtype=bool)
    first[1:] = ray_idx[pick][1:] != ray_idx[pick][:-1]
    sel = pick[first]
    return pts[ray_idx[sel]], loc[sel]


def sample_antipodal(mesh, n: int, rng: np.random.Generator, config: AntipodalConfig | None = None,
                     is_free=None, return_free: bool = False):
    """``n`` antipodal grasp candidates on ``mesh`` (object frame, metres).

    Per contact pair, the first of ``config.rolls`` random rolls whose hand is collision-free is
    kept: three rays towards the palm must pass (``_rays_free``), and then ``is_free(T (K, 4, 4), widths (K,)) -> (K,) bool``
    if given (``label_mesh`` passes the simulator's exact start check).

    Returns
    -------
    T_obj_gripper : (n, 4, 4) float64 poses (ACRONYM panda convention).
    widths : (n,) float64 contact distances |q - p| (m).
    free : (n,) bool, only with ``return_free``: a collision-free roll was found.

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
    shift = cfg.depth_min + rng.random(n) * (cfg.standoff - cfg.depth_min)
    rolls = rng.random((cfg.rolls, n)) * 2 * np.pi
    T = None
    free = np.zeros(n, dtype=bool)
    for roll in rolls:
        a = np.cos(roll)[:, None] * u + np.sin(roll)[:, None] * v
        Tk = gripper.grasp_pose(p, a, b, w)
        Tk[:, :3, 3] -= shift[:, None] * Tk[:, :3, 2]
        if T is None:
            T = Tk
        todo = np.flatnonzero(~free)
        todo = todo[_rays_free(mesh, Tk[todo], w[todo])]  # cheap pre-filter
        ok = np.zeros(n, dtype=bool)
        if is_free is not None and len(todo):
            ok[todo] = is_free(Tk[todo], w[todo])
        else:
            ok[todo] = True
        T[ok] = Tk[ok]
        free |= ok
        if free.all():
            break
    return (T, w, free) if return_free else (T, w)


def _rays_free(mesh, T: np.ndarray, w: np.ndarray) -> np.ndarray:
    """(N,) bool: a cheap collision test of the (N, 4, 4) poses by three rays towards the palm.

    From the grasp centre along -approach, the object may continue for at most 3 cm (to 3.7 cm
    the palm starts) and must not reappear before 15 cm; from each fingertip's outer half along
    -approach, nothing may be hit over the finger's 5.4 cm length.
    """
    n = len(T)
    a = T[:, :3, 2]
    centre = T[:, :3, 3] + gripper.CONTACT_DEPTH * a
    origins, dirs, limits, lo = [centre], [-a], [0.15], [0.03]
    for side in (-1.0, 1.0):
        tip = T[:, :3, 3] + gripper.FINGERTIP_Z * a + side * (0.5 * w + 0.015)[:, None] * T[:, :3, 0]
        origins.append(tip)
        dirs.append(-a)
        limits.append(0.054)
        lo.append(0.0)
    o, d = np.concatenate(origins), np.concatenate(dirs)
    lim = np.repeat(limits, n)
    low = np.repeat(lo, n)
    loc, ray, _ = mesh.ray.intersects_location(o, d, multiple_hits=True)
    dist = np.linalg.norm(loc - o[ray], axis=1)
    bad = np.zeros(len(o), dtype=bool)
    hit = (dist > low[ray]) & (dist <= lim[ray])
    bad[ray[hit]] = True
    return ~bad.reshape(3, n).any(axis=0)


def label_mesh(mesh, n: int, rng: np.random.Generator, sim_config=None, runner=None,
               config: AntipodalConfig | None = None, progress: bool = True, max_rounds: int = 8,
               open_start: bool = True):
    """``n`` collision-free antipodal grasps of ``mesh`` judged in the simulator.

    ``open_start``: the collision check and the trials start with the hand fully open, as
    ACRONYM's FleX labels, the simulator's calibration and ``evaluate.open_start`` do (False: at
    each grasp's contact distance + ``sim.pre_open_margin``; measured on the default mug source:
    0.93 success pre-shaped vs 0.69 of the same grasps fully open).

    Contact pairs for which no tried roll gives a collision-free hand (the simulator's exact
    start check) are dropped and replaced by new samples, up to ``max_rounds`` rounds, as ACRONYM
    keeps only collision-free grasps; if the rounds run out, fewer than ``n`` are returned.

    Returns (T_obj_gripper (n, 4, 4), widths (n,), results: list[TrialResult], stats dict with
    n_candidates and n_collision_rejected).
    """
    sim_config = sim_config or fg_sim.SimConfig()
    checker = fg_sim.GraspSimulator(fg_sim.object_spec(mesh, sim_config), sim_config)

    def is_free(T: np.ndarray, w: np.ndarray) -> np.ndarray:
        return fg_sim.start_free(mesh, T, None if open_start else w, sim_config, simulator=checker)

    Ts, ws, rs = [], [], []
    have, tried, rejected = 0, 0, 0
    for round_ in range(max_rounds):
        want = n - have
        k = want if round_ == 0 else int(min(20 * n, want * max(1.5, 1.2 * tried / max(have, 1))))
        T, w, free = sample_antipodal(mesh, k, rng, config, is_free=is_free, return_free=True)
        tried += k
        rejected += int((~free).sum())
        idx = np.flatnonzero(free)[:want]
        if len(idx):
            res = fg_sim.run_trials(mesh, T[idx], None if open_start else w[idx], sim_config, runner, progress=progress)
            Ts.append(T[idx])
            ws.append(w[idx])
            rs.extend(res)
            have += len(idx)
        if have >= n:
            break
    checker.close()
    if have < n:
        log.warning("only %d of %d collision-free antipodal grasps found in %d rounds", have, n, max_rounds)
    stats = {"n_candidates": tried, "n_collision_rejected": rejected}
    if not Ts:
        raise FuncGraspError(f"object mesh: no collision-free antipodal grasp among {tried} candidates")
    return np.concatenate(Ts), np.concatenate(ws), rs, stats
