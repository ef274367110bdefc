"""Solid-modelling helpers for the procedural generators: 2-D profiles, revolve, tubes, booleans.

Profiles live in the (r, z) half plane of a solid of revolution and are built as
``manifold3d.CrossSection`` regions mirrored about r = 0 (so offsets near the axis behave);
``revolve`` turns one into a watertight ``trimesh.Trimesh`` about +z. ``tube`` sweeps an
elliptical cross-section along a planar path in the x-z plane (mug handles). ``union`` /
``difference`` are exact manifold booleans (manifold3d). All lengths are metres.
"""

from __future__ import annotations

import manifold3d as mf
import numpy as np
import trimesh

ROUND = mf.JoinType.Round
_ARC_SEGMENTS = 32
"""Segments per full circle used by round offsets (corner fillets)."""


def polygon(points_rz: np.ndarray) -> mf.CrossSection:
    """A region from a right-half outline mirrored about r = 0.

    Parameters
    ----------
    points_rz : (K, 2) float
        Outline points (r >= 0, z) from the axis at the bottom, up the outside, back to the axis
        at the top (counter-clockwise in the (r, z) plane). The mirror image closes the polygon.

    Returns
    -------
    CrossSection
        The symmetric region (x = r in [-r, r], y = z).
    """
    p = np.asarray(points_rz, dtype=np.float64)
    left = p[::-1] * np.array([-1.0, 1.0])
    return mf.CrossSection([np.concatenate([p, left])])


def box(r0: float, r1: float, z0: float, z1: float) -> mf.CrossSection:
    """The axis-aligned rectangle r in [r0, r1], z in [z0, z1] (not mirrored)."""
    return mf.CrossSection.square((r1 - r0, z1 - z0)).translate((r0, z0))


def ring(r_in: float, r_out: float, z0: float, z1: float) -> mf.CrossSection:
    """Both mirrored copies of a rectangle r in [r_in, r_out], z in [z0, z1] (a ring once revolved)."""
    return box(r_in, r_out, z0, z1) + box(-r_out, -r_in, z0, z1)


def disc(centre_r: float, centre_z: float, radius: float) -> mf.CrossSection:
    """Both mirrored copies of a disc (a torus once revolved)."""
    c = mf.CrossSection.circle(radius, _ARC_SEGMENTS)
    return c.translate((centre_r, centre_z)) + c.translate((-centre_r, centre_z))


def offset(region: mf.CrossSection, delta: float) -> mf.CrossSection:
    """Grow (delta > 0) or shrink (delta < 0) a region with round joins."""
    return region.offset(delta, ROUND, 2.0, _ARC_SEGMENTS)


def fillet(region: mf.CrossSection, radius: float) -> mf.CrossSection:
    """Round convex corners (opening) then concave corners (closing) with ``radius``."""
    if radius <= 0:
        return region
    opened = offset(offset(region, -radius), radius)
    return offset(offset(opened, radius), -radius)


def revolve(region: mf.CrossSection, segments: int = 48, simplify: float = 5e-5) -> trimesh.Trimesh:
    """Revolve a mirrored (r, z) region about +z into a watertight mesh.

    Parameters
    ----------
    region : CrossSection
        Symmetric about r = 0; only r >= 0 is used.
    segments : int
        Facets around the axis.
    simplify : float
        Outline simplification tolerance (m) before revolving, to keep face counts modest.
    """
    region = region.simplify(simplify) if simplify > 0 else region
    return to_trimesh(mf.Manifold.revolve(region, segments))


def to_manifold(mesh: trimesh.Trimesh) -> mf.Manifold:
    """A trimesh (watertight, outward) as a ``manifold3d.Manifold``."""
    m = mf.Manifold(
        mf.Mesh(
            vert_properties=np.ascontiguousarray(mesh.vertices, dtype=np.float32),
            tri_verts=np.ascontiguousarray(mesh.faces, dtype=np.uint32),
        )
    )
    if m.status() != mf.Error.NoError:
        raise ValueError(f"mesh is not a valid manifold: {m.status()}")
    return m


def to_trimesh(solid: mf.Manifold) -> trimesh.Trimesh:
    """A ``manifold3d.Manifold`` as a trimesh with float64 vertices (no processing)."""
    mesh = solid.to_mesh64() if hasattr(solid, "to_mesh64") else solid.to_mesh()
    v = np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3]
    f = np.asarray(mesh.tri_verts, dtype=np.int64)
    return trimesh.Trimesh(v, f, process=False)


def union(*meshes: trimesh.Trimesh) -> trimesh.Trimesh:
    """Exact boolean union of watertight meshes."""
    solid = to_manifold(meshes[0])
    for m in meshes[1:]:
        solid = solid + to_manifold(m)
    return to_trimesh(solid)


def difference(a: trimesh.Trimesh, b: trimesh.Trimesh) -> trimesh.Trimesh:
    """Exact boolean difference a - b of watertight meshes."""
    return to_trimesh(to_manifold(a) - to_manifold(b))


def tube(path_xz: np.ndarray, half_width: float, half_height: float, sides: int = 12) -> trimesh.Trimesh:
    """Sweep an ellipse along a planar path in the x-z plane (y = 0), capped at both ends.

    Parameters
    ----------
    path_xz : (P, 2) float
        Centre-line points (x, z); consecutive points distinct, curvature radius > ``half_height``.
    half_width : float
        Semi-axis of the cross-section along y (m).
    half_height : float
        Semi-axis in the path plane, along the in-plane normal (m).
    sides : int
        Vertices around the cross-section.

    Returns
    -------
    trimesh.Trimesh
        Watertight, outward-facing tube with P * sides + 2 vertices.
    """
    p = np.asarray(path_xz, dtype=np.float64)
    tang = np.gradient(p, axis=0)
    tang /= np.linalg.norm(tang, axis=1, keepdims=True)
    normal = np.stack([-tang[:, 1], tang[:, 0]], axis=1)  # in-plane normal (x, z)
    phi = np.linspace(0.0, 2 * np.pi, sides, endpoint=False)
    cy, cn = half_width * np.cos(phi), half_height * np.sin(phi)
    verts = np.zeros((len(p), sides, 3))
    verts[:, :, 0] = p[:, None, 0] + cn[None] * normal[:, None, 0]
    verts[:, :, 1] = cy[None]
    verts[:, :, 2] = p[:, None, 1] + cn[None] * normal[:, None, 1]
    verts = verts.reshape(-1, 3)
    faces = []
    for i in range(len(p) - 1):
        a, b = i * sides, (i + 1) * sides
        for j in range(sides):
            k = (j + 1) % sides
            faces.append([a + j, b + j, b + k])
            faces.append([a + j, b + k, a + k])
    start, end = len(verts), len(verts) + 1
    verts = np.vstack([verts, [p[0, 0], 0.0, p[0, 1]], [p[-1, 0], 0.0, p[-1, 1]]])
    last = (len(p) - 1) * sides
    for j in range(sides):
        k = (j + 1) % sides
        faces.append([start, j, k])
        faces.append([end, last + k, last + j])
    mesh = trimesh.Trimesh(verts, np.asarray(faces), process=False)
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def canonical_order(mesh: trimesh.Trimesh, decimals: int = 9) -> trimesh.Trimesh:
    """Round vertices and sort vertices and faces lexicographically (deterministic bytes).

    The geometry is unchanged (up to ``decimals`` rounding); each face keeps its winding but is
    rotated to start at its smallest vertex index.
    """
    v = np.round(np.asarray(mesh.vertices, dtype=np.float64), decimals) + 0.0  # no -0.0
    order = np.lexsort(v.T[::-1])
    inverse = np.empty_like(order)
    inverse[order] = np.arange(len(order))
    f = inverse[np.asarray(mesh.faces)]
    roll = np.argmin(f, axis=1)
    f = f[np.arange(len(f))[:, None], (roll[:, None] + np.arange(3)) % 3]
    f = f[np.lexsort(f.T[::-1])]
    return trimesh.Trimesh(v[order], f, process=False)
