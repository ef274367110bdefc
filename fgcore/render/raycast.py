"""Depth and instance mask of an object on a table, by ray casting.

The object is cast with ``open3d.t.geometry.RaycastingScene`` (Embree) in its own canonical
frame, only over the pixels its bounding box projects to; the table top (a rectangle on z = 0)
and the floor (z = -floor_depth) are planes intersected analytically over the whole image. Rays go
through pixel centres (u, v integer, OpenCV), with camera-frame direction ((u - cx)/fx,
(v - cy)/fy, 1), so the ray parameter of a hit is its z-depth.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from fgcore.errors import FuncGraspError
from fgcore.lazy import lazy
from fgcore.transforms import invert

o3d = lazy("open3d")


@dataclasses.dataclass(frozen=True)
class Table:
    """The support scene in the world frame: a table-top rectangle on z = 0 and a floor plane."""

    x0: float = -0.6
    x1: float = 0.6
    y0: float = -0.4
    y1: float = 0.4
    floor_z: float | None = -0.75
    """Height of the floor plane (m), None for no floor."""


@dataclasses.dataclass
class Hits:
    """Per-pixel first hits of a view.

    depth : (H, W) float32 z-depth (m), inf where nothing is hit.
    is_object : (H, W) bool, the first hit is the object.
    cos_incidence : (H, W) float32 |cos| of the angle between ray and surface normal (0 for no hit).
    """

    depth: np.ndarray
    is_object: np.ndarray
    cos_incidence: np.ndarray


class ObjectRaycaster:
    """An Embree scene of one mesh in its own frame, reused for all views of that object.

    Parameters
    ----------
    mesh : trimesh.Trimesh (any object with ``vertices`` (V, 3) and ``faces`` (F, 3)).
    nthreads : threads for building and casting (0 = all).
    """

    def __init__(self, mesh, nthreads: int = 0) -> None:
        v = np.asarray(mesh.vertices, dtype=np.float32)
        f = np.asarray(mesh.faces, dtype=np.uint32)
        if len(f) == 0 or not np.isfinite(v).all():
            raise FuncGraspError("render: mesh has no faces or non-finite vertices")
        self.nthreads = int(nthreads)
        self.scene = o3d.t.geometry.RaycastingScene(nthreads=self.nthreads)
        self.scene.add_triangles(o3d.core.Tensor(v), o3d.core.Tensor(f))
        self.bounds = np.array([v.min(axis=0), v.max(axis=0)], dtype=np.float64)
        self._o3d = o3d

    def cast(self, origin: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rays from one (3,) origin along (M, 3) directions -> (M,) hit parameters (inf: miss)
        and (M,) |cos| incidence."""
        o3d = self._o3d
        rays = np.empty((len(dirs), 6), dtype=np.float32)
        rays[:, :3] = origin
        rays[:, 3:] = dirs
        ans = self.scene.cast_rays(o3d.core.Tensor(rays), nthreads=self.nthreads)
        t = ans["t_hit"].numpy()
        n = ans["primitive_normals"].numpy()
        norm = np.linalg.norm(dirs, axis=1)
        cos = np.abs(np.einsum("ij,ij->i", n, dirs)) / np.maximum(norm, 1e-12)
        return t, np.where(np.isfinite(t), cos, 0.0).astype(np.float32)


    def distance(self, points: np.ndarray) -> np.ndarray:
        """(N, 3) points in the mesh frame -> (N,) float32 unsigned distance to the surface (m)."""
        q = self._o3d.core.Tensor(np.asarray(points, dtype=np.float32).reshape(-1, 3))
        return self.scene.compute_distance(q, nthreads=self.nthreads).numpy()


def pixel_directions(K: np.ndarray, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """Camera-frame ray directions (x_u, y_v, 1) through pixel centres: (W,) x_u and (H,) y_v."""
    K = np.asarray(K, dtype=np.float64)
    xu = (np.arange(width) - K[0, 2]) / K[0, 0]
    yv = (np.arange(height) - K[1, 2]) / K[1, 1]
    return xu, yv


def project_box(bounds: np.ndarray, T_cam_obj: np.ndarray, K: np.ndarray, width: int, height: int) -> tuple[int, int, int, int] | None:
    """Pixel rectangle (u0, u1, v0, v1), end-exclusive, covering a (2, 3) box, or None for the
    whole image (a corner behind or near the camera plane). Empty when the box is out of view."""
    lo, hi = np.asarray(bounds, dtype=np.float64)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    pc = corners @ T_cam_obj[:3, :3].T + T_cam_obj[:3, 3]
    if (pc[:, 2] < 1e-3).any():
        return None
    u = K[0, 0] * pc[:, 0] / pc[:, 2] + K[0, 2]
    v = K[1, 1] * pc[:, 1] / pc[:, 2] + K[1, 2]
    u0, u1 = int(np.clip(np.floor(u.min()) - 1, 0, width)), int(np.clip(np.ceil(u.max()) + 2, 0, width))
    v0, v1 = int(np.clip(np.floor(v.min()) - 1, 0, height)), int(np.clip(np.ceil(v.max()) + 2, 0, height))
    return u0, u1, v0, v1


def _affine(R: np.ndarray, row: int, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World component ``row`` of the ray direction R @ (x, y, 1) as (1, W) and (H, 1) parts."""
    return (R[row, 0] * x)[None, :], (R[row, 1] * y + R[row, 2])[:, None]


def _planes(xu: np.ndarray, yv: np.ndarray, T_world_cam: np.ndarray, table: Table | None) -> tuple[np.ndarray, np.ndarray]:
    """z-depth (H, W) float32 of the first table/floor hit (inf: none) and its |cos| incidence.

    With the ray direction D = R (x, y, 1) affine in the image coordinates (x, y), "the ray
    goes down and meets z = 0 inside [x0, x1] x [y0, y1]" is five affine half-plane tests
    (for D_z < 0: x0 <= C_x - C_z D_x / D_z  <=>  (x0 - C_x) D_z + C_z D_x >= 0, ...), so the
    table mask costs a few broadcast sums; depth is t = (z_plane - C_z) / D_z.
    """
    H, W = len(yv), len(xu)
    if table is None:
        return np.full((H, W), np.inf, dtype=np.float32), np.zeros((H, W), dtype=np.float32)
    R = T_world_cam[:3, :3].astype(np.float64)
    C = T_world_cam[:3, 3].astype(np.float64)
    x, y = xu.astype(np.float64), yv.astype(np.float64)
    (zx, zy), (xx, xy), (yx, yy) = _affine(R, 2, x, y), _affine(R, 0, x, y), _affine(R, 1, x, y)
    f32 = np.float32
    Dz = (zx.astype(f32) + zy.astype(f32))
    down = Dz < 0
    on = down
    if C[2] > 0:
        # hit x = C_x - C_z D_x / D_z; with D_z < 0:  x >= x0 <=> C_z D_x - (C_x - x0) D_z >= 0
        # and x <= x1 <=> -C_z D_x - (x1 - C_x) D_z >= 0 (the same for y)
        for sgn, (px, py), c in ((1.0, (xx, xy), C[0] - table.x0), (-1.0, (xx, xy), table.x1 - C[0]),
                                 (1.0, (yx, yy), C[1] - table.y0), (-1.0, (yx, yy), table.y1 - C[1])):
            a = sgn * C[2] * px - c * zx
            b = sgn * C[2] * py - c * zy
            on = on & ((a.astype(f32) + b.astype(f32)) >= 0)
    else:
        on = np.zeros((H, W), dtype=bool)
    with np.errstate(divide="ignore"):
        inv = f32(1.0) / Dz
    top = f32(-C[2])
    if table.floor_z is not None:
        floor = f32(table.floor_z - C[2])
        depth = np.where(on, top * inv, np.where(down, floor * inv, f32(np.inf)))
    else:
        depth = np.where(on, top * inv, f32(np.inf))
    norm = np.sqrt((x * x)[None, :].astype(f32) + (y * y + 1.0)[:, None].astype(f32))
    cos = np.where(np.isfinite(depth), np.abs(Dz) / norm, f32(0.0))
    return depth.astype(np.float32, copy=False), cos.astype(np.float32, copy=False)


def raycast_view(
    raycaster: ObjectRaycaster,
    K: np.ndarray,
    width: int,
    height: int,
    T_world_cam: np.ndarray,
    T_world_obj: np.ndarray,
    table: Table | None = Table(),
) -> Hits:
    """First hits of every pixel of a pinhole camera on the object, the table and the floor.

    Parameters
    ----------
    raycaster : the object's scene (its canonical frame).
    K : (3, 3) intrinsics; width, height : image size (px).
    T_world_cam : (4, 4) OpenCV camera -> world; T_world_obj : (4, 4) object -> world.
    table : support planes, or None for the object alone.
    """
    T_world_cam = np.asarray(T_world_cam, dtype=np.float64)
    T_world_obj = np.asarray(T_world_obj, dtype=np.float64)
    xu, yv = pixel_directions(K, width, height)
    depth, cos = _planes(xu, yv, T_world_cam, table)
    is_obj = np.zeros((height, width), dtype=bool)
    T_obj_cam = invert(T_world_obj) @ T_world_cam
    box = project_box(raycaster.bounds, invert(T_obj_cam), K, width, height)
    u0, u1, v0, v1 = (0, width, 0, height) if box is None else box
    if u1 > u0 and v1 > v0:
        gx, gy = np.meshgrid(xu[u0:u1], yv[v0:v1])
        d_cam = np.stack([gx.ravel(), gy.ravel(), np.ones(gx.size)], axis=1)
        d_obj = (d_cam @ T_obj_cam[:3, :3].T).astype(np.float32)
        t, c = raycaster.cast(T_obj_cam[:3, 3].astype(np.float32), d_obj)
        t = t.reshape(v1 - v0, u1 - u0)
        c = c.reshape(v1 - v0, u1 - u0)
        sub = depth[v0:v1, u0:u1]
        front = np.isfinite(t) & (t <= sub)
        is_obj[v0:v1, u0:u1] = front
        depth[v0:v1, u0:u1] = np.where(front, t, sub)
        cos[v0:v1, u0:u1] = np.where(front, c, cos[v0:v1, u0:u1])
    return Hits(depth=depth, is_object=is_obj, cos_incidence=cos)


def render_depth(
    mesh,
    K: np.ndarray,
    width: int,
    height: int,
    T_world_cam: np.ndarray,
    T_world_obj: np.ndarray,
    *,
    table: Table | None = Table(),
    min_range: float = 0.0,
    max_range: float = float("inf"),
    raycaster: ObjectRaycaster | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Noise-free depth and instance mask of ``mesh`` (in its canonical frame) at ``T_world_obj``.

    Returns
    -------
    depth : (H, W) float32 z-depth (m), 0 = no return (nothing hit or outside [min_range, max_range]).
    mask : (H, W) bool, pixels whose first hit is the object.
    """
    rc = raycaster if raycaster is not None else ObjectRaycaster(mesh)
    hits = raycast_view(rc, K, width, height, T_world_cam, T_world_obj, table)
    return finalize_depth(hits.depth, min_range, max_range), hits.is_object


def table_depth(K: np.ndarray, width: int, height: int, T_world_cam: np.ndarray, table: Table = Table(), *,
                min_range: float = 0.0, max_range: float = float("inf")) -> np.ndarray:
    """(H, W) float32 z-depth (m) of the table and floor alone, 0 = no return: a scene without an object."""
    xu, yv = pixel_directions(K, width, height)
    depth, _ = _planes(xu, yv, np.asarray(T_world_cam, dtype=np.float64), table)
    return finalize_depth(depth, min_range, max_range)


def finalize_depth(depth: np.ndarray, min_range: float, max_range: float) -> np.ndarray:
    """(H, W) z-depth with inf misses -> float32 with 0 for no return (miss or out of range)."""
    ok = np.isfinite(depth) & (depth >= min_range) & (depth <= max_range)
    return np.where(ok, depth, 0.0).astype(np.float32)
