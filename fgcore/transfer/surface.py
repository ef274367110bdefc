"""Closest-point and normal queries on a triangle mesh (open3d RaycastingScene, fast on CPU)."""

from __future__ import annotations

import numpy as np
import trimesh


def closest_fn(mesh: trimesh.Trimesh):
    """A callable (K, 3) points -> ((K, 3) closest surface points, (K, 3) outward face normals)."""
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(np.asarray(mesh.vertices, dtype=np.float32)),
        o3d.core.Tensor(np.asarray(mesh.faces, dtype=np.uint32)),
    )

    def query(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pts = np.asarray(points, dtype=np.float32).reshape(-1, 3)
        if len(pts) == 0:
            return np.zeros((0, 3)), np.zeros((0, 3))
        ans = scene.compute_closest_points(o3d.core.Tensor(pts))
        q = ans["points"].numpy().astype(np.float64)
        n = ans["primitive_normals"].numpy().astype(np.float64)
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
        return q, n

    return query
