"""Dense grasps from a fitted NSGF (paper Sec. III-C, "Inference").

5k points sampled uniformly on the surface -> one batched forward pass -> keep q > 0 ->
geometry-aware width -> poses from the gripper model -> drop poses whose gripper (box model
surface points at the pre-grasp opening) enters the object's occupancy or goes below the table
plane -> rank by the shape-aware confidence (mean over the two contacts) -> a ``grasps/v1`` table.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np
import pyarrow as pa
import torch
import trimesh

from fgcore import gripper
from fgcore.config import check
from fgcore.grasps import make_grasps_table
from fgcore.nsgf.model import NSGF, run_field
from fgcore.nsgf.targets import check_mesh, object_scale
from fgcore.nsgf.width import refine_width

PointFn = Callable[[torch.Tensor], torch.Tensor]


@dataclass(frozen=True)
class InferConfig:
    """NSGF inference settings."""

    n_points: int = 5000
    """Surface points queried (paper: 5k)."""
    width_step: float = 0.001
    """Scan step of the width search (m)."""
    width_bisect: int = 8
    """Bisection steps of the width search."""
    pregrasp_margin: float = 0.01
    """The collision check uses the opening width + 2 * margin (the approach pose), clamped to the maximum."""
    collision_spacing: float = 0.008
    """Spacing of the gripper box surface points (m)."""
    collision_level: float = 0.5
    """A gripper point collides where occupancy exceeds this."""
    table_clearance: float = 0.0
    """Gripper points must stay this far above the table plane (m)."""

    def validate(self) -> None:
        check(self.n_points >= 1, "n_points", "must be >= 1")
        check(0 < self.width_step <= gripper.MAX_WIDTH / 2, "width_step", "must be in (0, 0.04]")
        check(self.width_bisect >= 0, "width_bisect", "must be >= 0")
        check(self.pregrasp_margin >= 0, "pregrasp_margin", "must be >= 0")
        check(self.collision_spacing > 0, "collision_spacing", "must be > 0")
        check(0 < self.collision_level < 1, "collision_level", "must be in (0, 1)")


def sample_surface(mesh: trimesh.Trimesh, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(n, 3) uniform surface points and their (n, 3) outward face normals (seeded)."""
    check_mesh(mesh)
    pts, face = trimesh.sample.sample_surface(mesh, n, seed=rng)
    return np.asarray(pts, np.float32), np.asarray(mesh.face_normals[face], np.float32)


def gripper_collisions(T_obj_gripper: np.ndarray, width: np.ndarray, occupancy_fn: PointFn, table_z: float | None, cfg: InferConfig) -> tuple[np.ndarray, np.ndarray]:
    """Fast collision test of the gripper box model against occupancy and the table plane.

    Parameters
    ----------
    T_obj_gripper : (N, 4, 4) poses; width : (N,) closing widths (m); the check uses the
    pre-grasp opening min(width + 2 margin, MAX_WIDTH), quantised to 1 mm.
    table_z : table plane height in the object frame (None: no table).

    Returns
    -------
    hit_object, hit_table : (N,) bool.
    """
    T = np.asarray(T_obj_gripper, np.float64).reshape(-1, 4, 4)
    w_open = np.minimum(np.asarray(width, np.float64) + 2 * cfg.pregrasp_margin, gripper.MAX_WIDTH)
    bins = np.round(w_open * 1000).astype(int)
    hit_obj = np.zeros(len(T), bool)
    hit_tab = np.zeros(len(T), bool)
    with torch.no_grad():
        for wb in np.unique(bins):
            idx = np.nonzero(bins == wb)[0]
            pts = gripper.box_surface_points(wb / 1000.0, cfg.collision_spacing)  # (M, 3)
            world = np.einsum("nij,mj->nmi", T[idx, :3, :3], pts) + T[idx, None, :3, 3]  # (n, M, 3)
            occ = occupancy_fn(torch.as_tensor(world.reshape(-1, 3), dtype=torch.float32)).reshape(len(idx), -1)
            hit_obj[idx] = (occ > cfg.collision_level).any(dim=1).numpy()
            if table_z is not None:
                hit_tab[idx] = (world[..., 2] < table_z + cfg.table_clearance).any(axis=1)
    return hit_obj, hit_tab


def infer_grasps(
    model: NSGF,
    mesh: trimesh.Trimesh,
    feature_fn: PointFn,
    occupancy_fn: PointFn,
    confidence_fn: PointFn,
    cfg: InferConfig,
    rng: np.random.Generator,
    *,
    scale: float | None = None,
    table_z: float | None = None,
    object_id: str | None = None,
    origin: str = "nsgf",
) -> tuple[pa.Table, dict]:
    """Dense, ranked, collision-free grasps of the NSGF on ``mesh`` (canonical frame, metres).

    ``scale``: bbox diagonal used to normalise points (default: the mesh's);
    ``table_z``: table plane (default: the mesh's lowest point). Returns the ``grasps/v1`` table
    (rank 0 = best; ``validity`` = q logit, ``confidence`` = shape-aware confidence) and counts /
    timings (ms) of each step.
    """
    t0 = time.perf_counter()
    scale = object_scale(mesh) if scale is None else float(scale)
    table_z = float(mesh.bounds[0, 2]) if table_z is None else table_z
    pts, nrm = sample_surface(mesh, cfg.n_points, rng)
    p, n = torch.as_tensor(pts), torch.as_tensor(nrm)
    with torch.no_grad():
        out = run_field(model, p, feature_fn(p), scale, normals=n)
    t1 = time.perf_counter()
    keep = out.logit > 0
    w, found = refine_width(occupancy_fn, p[keep], out.baseline[keep], out.width[keep], step=cfg.width_step, n_bisect=cfg.width_bisect)
    t2 = time.perf_counter()
    kp, ka, kb = p[keep].numpy(), out.approach[keep].numpy(), out.baseline[keep].numpy()
    f = found.numpy()
    T = gripper.grasp_pose(kp[f], ka[f], kb[f], w.numpy()[f])
    hit_obj, hit_tab = gripper_collisions(T, w.numpy()[f], occupancy_fn, table_z, cfg)
    ok = ~(hit_obj | hit_tab)
    t3 = time.perf_counter()
    T, width = T[ok], w.numpy()[f][ok].astype(np.float64)
    logit = out.logit[keep].numpy()[f][ok].astype(np.float64)
    c = gripper.contacts(T, width)
    conf = 0.5 * (confidence_fn(torch.as_tensor(c[:, 0], dtype=torch.float32)) + confidence_fn(torch.as_tensor(c[:, 1], dtype=torch.float32)))
    conf = conf.detach().numpy().astype(np.float64)
    order = np.lexsort((np.arange(len(conf)), -conf))  # stable: ties keep sampling order
    rank = np.empty(len(conf), np.int64)
    rank[order] = np.arange(len(conf))
    T, width, logit, conf, rank = T[order], width[order], logit[order], conf[order], rank[order]
    table = make_grasps_table(T, width, object_id=object_id, origin=origin, validity=logit, confidence=conf, rank=rank)
    t4 = time.perf_counter()
    stats = {
        "n_points": int(cfg.n_points),
        "n_valid": int(keep.sum()),
        "n_width_not_found": int((~found).sum()),
        "n_collision_object": int(hit_obj.sum()),
        "n_collision_table": int((hit_tab & ~hit_obj).sum()),
        "n_grasps": int(len(T)),
        "ms_forward": 1e3 * (t1 - t0),
        "ms_width": 1e3 * (t2 - t1),
        "ms_collision": 1e3 * (t3 - t2),
        "ms_rank": 1e3 * (t4 - t3),
    }
    return table, stats
