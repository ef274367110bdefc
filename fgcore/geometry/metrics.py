"""Completion metrics (Occupancy Networks' definitions) in the camera frame.

For a completed mesh P and the true mesh G, both mapped into the camera (P with the *estimated*
pose, G with the true one, so pose errors count), ``n`` points with normals are sampled uniformly
on each surface. Distances are Euclidean, divided by the true bbox diagonal ``s`` (so they are
fractions of the object's size):

- accuracy = mean over p in P of min_g |p - g| / s
- completeness = mean over g in G of min_p |g - p| / s
- Chamfer-L1 = (accuracy + completeness) / 2
- normal consistency = mean over both directions of |n_p . n_nn(p)| (nearest neighbour's normal)
- IoU: ``n_iou`` uniform points in the true object's padded cube [-0.55, 0.55]^3 * s (true frame);
  a point is in G by ray-parity occupancy of the true mesh and in P when the completed field's
  occupancy at it (mapped through the estimated pose) is >= 0.5; IoU = |P & G| / |P | G|.
"""

from __future__ import annotations

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from fgcore import transforms as tf
from fgcore.geometry.sampling import sample_surface
from fgcore.lazy import lazy

o3d = lazy("open3d")
torch = lazy("torch")


def surface_metrics(pred: trimesh.Trimesh, true: trimesh.Trimesh, scale: float, n: int = 10000,
                    seed: int = 0) -> dict:
    """Accuracy, completeness, Chamfer-L1 (fractions of ``scale``) and normal consistency.

    Both meshes must already be in the same frame. An empty ``pred`` gives NaNs.
    """
    if len(pred.faces) == 0:
        return {"accuracy": np.nan, "completeness": np.nan, "chamfer_l1": np.nan, "normal_consistency": np.nan}
    pp, pn = sample_surface(pred, n, seed)
    gp, gn = sample_surface(true, n, seed + 1)
    d_pg, i_pg = cKDTree(gp).query(pp)
    d_gp, i_gp = cKDTree(pp).query(gp)
    acc, comp = d_pg.mean() / scale, d_gp.mean() / scale
    nc = 0.5 * (np.abs((pn * gn[i_pg]).sum(1)).mean() + np.abs((gn * pn[i_gp]).sum(1)).mean())
    return {"accuracy": float(acc), "completeness": float(comp), "chamfer_l1": float(0.5 * (acc + comp)),
            "normal_consistency": float(nc)}


def occupancy_of_mesh(mesh: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    """(N, 3) points -> (N,) bool inside ``mesh`` (open3d ray parity, robust to small holes)."""
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(np.asarray(mesh.vertices, np.float32)),
                        o3d.core.Tensor(np.asarray(mesh.faces, np.uint32)))
    return scene.compute_occupancy(o3d.core.Tensor(np.asarray(points, np.float32)), nsamples=3).numpy() > 0.5


def iou(field, true_mesh: trimesh.Trimesh, T_cam_obj_true: np.ndarray, scale_true: float,
        n: int = 50000, seed: int = 0) -> float:
    """Volumetric IoU of a ``ShapeField`` (placed by its ``T_cam_obj``) and the true mesh (see module doc)."""
    rng = np.random.default_rng(seed)
    pts_true = rng.uniform(-0.55, 0.55, (n, 3)) * scale_true
    inside_true = occupancy_of_mesh(true_mesh, pts_true)
    pts_pred = tf.apply(tf.invert(field.T_cam_obj) @ T_cam_obj_true, pts_true)
    with torch.no_grad():
        inside_pred = field.occupancy(pts_pred).numpy() >= 0.5
    union = (inside_true | inside_pred).sum()
    return float((inside_true & inside_pred).sum() / union) if union else float("nan")


def to_camera(mesh: trimesh.Trimesh, T_cam_obj: np.ndarray) -> trimesh.Trimesh:
    """A copy of ``mesh`` mapped by ``T_cam_obj``."""
    out = mesh.copy()
    out.apply_transform(T_cam_obj)
    return out
