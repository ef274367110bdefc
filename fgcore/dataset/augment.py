"""TransGrasp-style shape augmentation (taper and stretch) and the train/test split.

Taper and stretch act on a canonical mesh (z up, bbox centre at the origin). With
``z0 = min z``, ``h = max z - min z`` and normalised height ``u = (z - z0) / h`` in [0, 1]:

    x' = x * s(u),  y' = y * s(u),  s(u) = 1 + (taper - 1) * u
    z' = z0 + (z - z0) * stretch

so the horizontal scale is 1 at the bottom and ``taper`` at the top, linear in height, about
the vertical axis x = y = 0; the height is multiplied by ``stretch``. The map is one-to-one for
``taper > 0`` and ``stretch > 0`` (a watertight mesh stays watertight), it is applied to the
keypoints too, and the result is re-centred on its bounding box.

TransGrasp (and the paper) give mugs and bowls 8 variants, ``MUG_BOWL_VARIANTS``, and bottles
the 4 stretch-only ones, ``BOTTLE_VARIANTS``; with the original that is x9 and x5.
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np
import trimesh

MUG_BOWL_VARIANTS: tuple[tuple[float, float], ...] = (
    (0.7, 1.0), (0.8, 1.0), (1.2, 1.0), (1.4, 1.0), (1.0, 0.7), (1.0, 0.8), (1.0, 1.2), (1.0, 1.4),
)
"""(taper, stretch) pairs for mugs and bowls."""
BOTTLE_VARIANTS: tuple[tuple[float, float], ...] = ((1.0, 0.7), (1.0, 0.8), (1.0, 1.2), (1.0, 1.4))
"""(taper, stretch) pairs for bottles (stretch only)."""


VARIANTS: dict[str, tuple[tuple[float, float], ...]] = {
    "taper_stretch": MUG_BOWL_VARIANTS, "stretch": BOTTLE_VARIANTS, "none": (),
}
"""The registry's ``variants`` families (TransGrasp: mugs and bowls taper_stretch, bottles stretch)."""


def variants(family: str) -> tuple[tuple[float, float], ...]:
    """The (taper, stretch) variants of an augmentation ``family`` (without the original)."""
    return VARIANTS[family]


def variant_name(taper: float, stretch: float) -> str:
    """``"orig"``, ``"taper0.7"``, ``"stretch1.2"`` or ``"taper0.8_stretch1.2"``."""
    parts = []
    if taper != 1.0:
        parts.append(f"taper{taper:g}")
    if stretch != 1.0:
        parts.append(f"stretch{stretch:g}")
    return "_".join(parts) or "orig"


def taper_stretch_points(points: np.ndarray, taper: float, stretch: float, z_range: tuple[float, float]) -> np.ndarray:
    """Apply the taper/stretch map (module docstring) to (N, 3) points.

    ``z_range`` = (z0, z1) is the mesh's height range that defines the normalised height, so
    points and keypoints of one mesh use the same map. Returns (N, 3) float64 (not re-centred).
    """
    if taper <= 0 or stretch <= 0:
        raise ValueError(f"taper and stretch must be > 0, got {taper}, {stretch}")
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    z0, z1 = z_range
    u = (p[:, 2] - z0) / (z1 - z0)
    s = 1.0 + (taper - 1.0) * u
    out = np.empty_like(p)
    out[:, 0] = p[:, 0] * s
    out[:, 1] = p[:, 1] * s
    out[:, 2] = z0 + (p[:, 2] - z0) * stretch
    return out


def augment(
    mesh: trimesh.Trimesh, taper: float, stretch: float, keypoints: Mapping[str, np.ndarray] | None = None
) -> tuple[trimesh.Trimesh, dict[str, np.ndarray]]:
    """Taper and stretch a canonical mesh and its keypoints, then re-centre on the bbox.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        Canonical mesh (z up).
    taper, stretch : float
        Top-to-bottom horizontal scale ratio and height factor (1, 1 is the identity).
    keypoints : {name: (3,)} or None
        Canonical keypoints; transformed with the same map.

    Returns
    -------
    mesh : trimesh.Trimesh
        New mesh (same faces), bbox centre at the origin.
    keypoints : {name: (3,) float64}
    """
    v = np.asarray(mesh.vertices, dtype=np.float64)
    zr = (float(v[:, 2].min()), float(v[:, 2].max()))
    nv = taper_stretch_points(v, taper, stretch, zr)
    lo, hi = nv.min(axis=0), nv.max(axis=0)
    c = (lo + hi) / 2.0
    out = trimesh.Trimesh(nv - c, np.asarray(mesh.faces).copy(), process=False)
    kps = {}
    for name, p in (keypoints or {}).items():
        kps[name] = taper_stretch_points(np.asarray(p), taper, stretch, zr)[0] - c
    return out, kps


def split_base_shapes(base_shapes: Sequence[str], test_fraction: float, rng: np.random.Generator) -> dict[str, str]:
    """Assign each base shape to "train" or "test"; siblings inherit their base's split.

    ``round(test_fraction * n)`` shapes go to test (at least one when ``test_fraction > 0``
    and there are two or more shapes, so both splits exist), chosen by a seeded permutation of
    the sorted names: the result does not depend on the input order.
    """
    names = sorted(set(base_shapes))
    n = len(names)
    n_test = int(round(test_fraction * n))
    if test_fraction > 0 and n >= 2:
        n_test = min(max(n_test, 1), n - 1)
    order = rng.permutation(n)
    test = {names[i] for i in order[:n_test]}
    return {name: ("test" if name in test else "train") for name in names}
