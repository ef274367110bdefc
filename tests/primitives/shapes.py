"""Tiny procedural meshes for the primitives tests (canonical frame: z up, bbox centre at 0, metres)."""

from __future__ import annotations

import numpy as np
import trimesh


def centred(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """Translate a mesh so its bbox centre is the origin (the canonical frame)."""
    mesh = mesh.copy()
    mesh.apply_translation(-(mesh.bounds[0] + mesh.bounds[1]) / 2)
    return mesh


def make_mug(radius: float = 0.04, height: float = 0.1, wall: float = 0.006, handle: bool = True) -> trimesh.Trimesh:
    """A cup (open cylinder with a bottom) with a torus handle along +x, watertight."""
    outer = trimesh.creation.cylinder(radius=radius, height=height, sections=32)
    inner = trimesh.creation.cylinder(radius=radius - wall, height=height, sections=32)
    inner.apply_translation([0, 0, wall])
    cup = trimesh.boolean.difference([outer, inner], engine="manifold")
    if handle:
        torus = trimesh.creation.torus(major_radius=height * 0.28, minor_radius=wall, major_sections=24, minor_sections=8)
        torus.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
        torus.apply_translation([radius, 0, 0])
        cup = trimesh.boolean.union([cup, torus], engine="manifold")
    return centred(cup)


def two_spheres(r: float = 0.03, gap: float = 0.1) -> trimesh.Trimesh:
    """Two disjoint spheres on the x axis at +-gap/2 (one mesh)."""
    a = trimesh.creation.icosphere(subdivisions=3, radius=r)
    b = a.copy()
    a.apply_translation([-gap / 2, 0, 0])
    b.apply_translation([gap / 2, 0, 0])
    return trimesh.util.concatenate([a, b])
