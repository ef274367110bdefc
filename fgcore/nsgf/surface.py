"""Closest-point and normal queries on a triangle mesh (open3d RaycastingScene, fast on CPU):
NSGF inference's contact-normal test and the transfer's anchoring of grasps on the target."""

from __future__ import annotations

import numpy as np
import trimesh

from fgcore.lazy import lazy

o3d = lazy("open3d")


def _scene(mesh: trimesh.Trimesh):
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(np.asarray(mesh.vertices, dtype=np.float32)),
        o3d.core.Tensor(np.asarray(mesh.faces, dtype=np.uint32)),
    )
    return scene


def exit_fn(mesh: trimesh.Trimesh):
    """A callable ((K, 3) origins, (K, 3) unit directions[, (K,) near]) -> (K,) distance along
    each ray to where it leaves the solid (inf when it does not): from a point just inside a
    closed mesh, the first surface hit; with ``near`` (m), the exit (a hit whose outward face
    normal points along the ray) nearest ``near`` among all of the ray's exits, so a ray from
    one side of a hollow body can end at its far side instead of at the near wall's inner face."""
    scene = _scene(mesh)
    normals = np.asarray(mesh.face_normals, dtype=np.float64)

    def query(origins: np.ndarray, dirs: np.ndarray, near: np.ndarray | None = None) -> np.ndarray:
        rays = np.concatenate([np.asarray(origins, np.float32).reshape(-1, 3), np.asarray(dirs, np.float32).reshape(-1, 3)], axis=1)
        if len(rays) == 0:
            return np.zeros(0)
        if near is None:
            return scene.cast_rays(o3d.core.Tensor(rays))["t_hit"].numpy().astype(np.float64)
        hits = scene.list_intersections(o3d.core.Tensor(rays))
        ray = hits["ray_ids"].numpy().astype(np.int64)
        t = hits["t_hit"].numpy().astype(np.float64)
        leaves = np.sum(normals[hits["primitive_ids"].numpy().astype(np.int64)] * rays[ray, 3:], axis=1) > 0
        ray, t = ray[leaves], t[leaves]
        out = np.full(len(rays), np.inf)
        if len(ray):
            gap = np.abs(t - np.asarray(near, np.float64).reshape(-1)[ray])
            order = np.lexsort((t, gap, ray))  # per ray: nearest to ``near`` first (ties: the shorter)
            first = np.ones(len(order), dtype=bool)
            first[1:] = ray[order][1:] != ray[order][:-1]
            out[ray[order][first]] = t[order][first]
        return out

    return query


def closest_fn(mesh: trimesh.Trimesh):
    """A callable (K, 3) points -> ((K, 3) closest surface points, (K, 3) outward face normals)."""
    scene = _scene(mesh)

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


def contact_angles(closest, contacts: np.ndarray) -> np.ndarray:
    """The larger angle (deg) at each grasp between its closing axis and the surface normal at
    its two contacts -> (N,).

    ``closest``: a ``closest_fn(mesh)`` callable; ``contacts``: (N, 2, 3) left and right contact
    points (object frame, m). The normal is that of the face nearest each contact, unsigned (the
    two faces of a thin wall count alike), so 0 deg is an antipodal pair and 90 deg a contact
    the fingers only graze. A grasp is force-closed by two point contacts with friction mu only
    if both angles are below atan(mu) (Nguyen 1988).
    """
    c = np.asarray(contacts, dtype=np.float64).reshape(-1, 2, 3)
    if len(c) == 0:
        return np.zeros(0)
    axis = c[:, 1] - c[:, 0]
    axis /= np.maximum(np.linalg.norm(axis, axis=1, keepdims=True), 1e-12)
    _, n = closest(c.reshape(-1, 3))
    cos = np.abs(np.einsum("nkj,nj->nk", n.reshape(-1, 2, 3), axis))
    return np.degrees(np.arccos(np.clip(cos.min(axis=1), 0.0, 1.0)))
