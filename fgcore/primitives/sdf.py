"""Signed-distance training samples per shape, in the normalised canonical frame.

A canonical mesh (metres, bbox centre at the origin) is scaled by ``1 / s`` with s its bbox
diagonal, so the normalised shape has unit diagonal and lies in [-0.5, 0.5]^3. Samples are
surface points with small and large Gaussian offsets plus points uniform in a cube, each with
its true signed distance from open3d's ``RaycastingScene.compute_signed_distance`` (negative
inside; the sign is a ray-parity vote, so the mesh should be watertight).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from fgcore.errors import FuncGraspError
from fgcore.geometry.sampling import sample_surface
from fgcore.lazy import lazy

o3d = lazy("open3d")


class ShapeSkipped(FuncGraspError):
    """A shape that cannot be used (too small to sample, non-finite, fit diverged): recorded, skipped."""


@dataclass(frozen=True)
class SdfSamples:
    """SDF samples of one shape in the normalised canonical frame."""

    points: np.ndarray
    """(M, 3) float32 normalised sample positions."""
    sdf: np.ndarray
    """(M,) float32 true signed distance (normalised units, negative inside)."""
    scale: float
    """s: the bbox diagonal of the metric mesh (m); metric = normalised * s."""


def check_mesh(mesh: trimesh.Trimesh, name: str, min_area: float = 1e-5) -> float:
    """Validate a canonical mesh for sampling and return its bbox diagonal s (m).

    Raises ``ShapeSkipped`` (one line naming ``name``) for empty, non-finite or tiny meshes.
    """
    if mesh is None or len(mesh.faces) < 4 or len(mesh.vertices) < 4:
        raise ShapeSkipped(f"{name}: mesh has too few faces to sample")
    if not np.isfinite(mesh.vertices).all():
        raise ShapeSkipped(f"{name}: mesh has non-finite vertices")
    area = float(mesh.area)
    if not np.isfinite(area) or area < min_area:
        raise ShapeSkipped(f"{name}: surface area {area:.3g} m^2 is below min_area {min_area:g}")
    scale = float(np.linalg.norm(mesh.bounds[1] - mesh.bounds[0]))
    if not scale > 1e-4:
        raise ShapeSkipped(f"{name}: bbox diagonal {scale:.3g} m is too small")
    return scale


def normalised(mesh: trimesh.Trimesh, scale: float) -> trimesh.Trimesh:
    """The mesh scaled by 1 / scale (canonical -> normalised canonical frame), a copy."""
    out = mesh.copy()
    out.apply_scale(1.0 / scale)
    return out


def signed_distance(mesh: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    """(M, 3) query points -> (M,) float32 signed distance to ``mesh`` (negative inside)."""
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(np.asarray(mesh.vertices, dtype=np.float32)),
        o3d.core.Tensor(np.asarray(mesh.faces, dtype=np.uint32)),
    )
    query = o3d.core.Tensor(np.ascontiguousarray(points, dtype=np.float32))
    return scene.compute_signed_distance(query, nthreads=1, nsamples=3).numpy().astype(np.float32)


def sample_sdf(
    mesh: trimesh.Trimesh,
    rng: np.random.Generator,
    n_near: int = 6000,
    n_uniform: int = 3000,
    sigma_near: float = 0.005,
    sigma_far: float = 0.03,
    cube: float = 0.55,
    name: str = "mesh",
    min_area: float = 1e-5,
) -> SdfSamples:
    """SDF samples of a canonical (metric) mesh in its normalised frame.

    Parameters
    ----------
    mesh : canonical mesh in metres (bbox centre at the origin).
    rng : seeded generator; the same seed gives the same samples.
    n_near : surface points offset by N(0, sigma_near^2) (half) and N(0, sigma_far^2) (half).
    n_uniform : points uniform in [-cube, cube]^3.

    Returns
    -------
    SdfSamples with (n_near + n_uniform, 3) points and their SDF, both normalised.
    """
    scale = check_mesh(mesh, name, min_area)
    norm = normalised(mesh, scale)
    surf, _ = sample_surface(norm, n_near, int(rng.integers(2**31)))
    sig = np.where(np.arange(n_near) < n_near // 2, sigma_near, sigma_far)[:, None]
    near = surf + rng.normal(size=surf.shape) * sig
    uni = rng.uniform(-cube, cube, size=(n_uniform, 3))
    pts = np.concatenate([near, uni]).astype(np.float32)
    sdf = signed_distance(norm, pts)
    if not np.isfinite(sdf).all():
        raise ShapeSkipped(f"{name}: signed distance is not finite (broken mesh)")
    if not (sdf < 0).any():
        raise ShapeSkipped(f"{name}: no sample lies inside the mesh (not closed or too thin)")
    return SdfSamples(points=pts, sdf=sdf, scale=scale)
