"""Procedural mugs, bowls and bottles at real sizes, with known parameters and keypoints.

Each generator takes a seeded ``numpy.random.Generator`` and returns a ``Generated``: a
watertight manifold ``trimesh.Trimesh`` in the canonical frame (metres, z up, bounding-box
centre at the origin, a mug's handle along +x), the sampled parameters, and named keypoints.

Construction: the body is a 2-D (r, z) profile region (manifold3d ``CrossSection``: offsets for
wall thickness, fillets for rims and edges, 2-D booleans for foot rings and lips) revolved about
z; a mug handle is an elliptical tube swept along a planar path and unioned with the body by an
exact manifold boolean; a rounded-square bottle is a revolved bottle whose cross-sections are
warped radially into superellipses. Ranges (see ``docs/dataset.md``) follow real objects:

- mug: 8-13 cm tall (``height_range``), body 6.4-9.2 cm across (``width_range``); straight, tapered or curved
  body; wall 2.5-7 mm, bottom 4-14 mm, optional recessed base; round, D-shaped or squarish
  handle 4.5-7 cm high with a 1.4-2.8 cm finger hole, 6-12 mm thick and 8-18 mm wide.
- bowl: 10-25 cm across (``diameter_range``), depth 0.28-0.5 of the diameter; hemispherical,
  conical or flat-bottomed; wall 3-9 mm; optional foot ring and rim lip.
- bottle: 15-35 cm tall (``height_range``), body 4.5-7.8 cm across (the gripper opens 8 cm; ``width_range``),
  round or rounded-square; round, conical or S-shaped shoulder; neck 2-3.8 cm wide and
  1.5-30% of the height long; a cap, optionally a bead below it.

Keypoints (canonical frame, metres) lie on the surface unless named ``*_centre`` on an axis:
mug ``handle_top``, ``handle_outer``, ``handle_hole`` (centre of the finger hole, outside the
solid), ``rim_front`` (+x, handle side), ``rim_back``, ``bottom_centre``, ``cavity_bottom``;
bowl ``rim_front``, ``rim_back``, ``bottom_centre``, ``cavity_bottom``; bottle ``cap_top``,
``neck_base``, ``bottom_centre``, ``body_side`` (+x, mid body), ``cap_side``.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

import numpy as np
import trimesh

from fgcore.dataset import shapes
from fgcore.errors import FuncGraspError

MUG_HEIGHT = (0.08, 0.13)
MUG_WIDTH = (0.064, 0.092)
BOWL_DIAMETER = (0.10, 0.25)
BOTTLE_HEIGHT = (0.15, 0.35)


@dataclasses.dataclass
class Generated:
    """One generated object in the canonical frame."""

    mesh: trimesh.Trimesh
    """Watertight manifold mesh (metres, z up, bbox centre at the origin)."""
    params: dict[str, Any]
    """The sampled shape parameters (metres; strings for discrete styles)."""
    keypoints: dict[str, np.ndarray]
    """Named (3,) float64 points in the canonical frame."""


def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def _recentre(mesh: trimesh.Trimesh, keypoints: dict[str, np.ndarray]) -> tuple[trimesh.Trimesh, dict]:
    """Translate mesh and keypoints so the bbox centre is at the origin; canonical vertex order."""
    lo, hi = mesh.bounds
    c = (lo + hi) / 2.0
    mesh = trimesh.Trimesh(mesh.vertices - c, mesh.faces, process=False)
    mesh = shapes.canonical_order(mesh)
    return mesh, {k: np.round(np.asarray(v, dtype=np.float64) - c, 9) for k, v in keypoints.items()}


def _check(mesh: trimesh.Trimesh, what: str) -> None:
    if not (mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0):
        raise RuntimeError(f"procedural {what} is not a watertight volume (generator bug)")


# ----------------------------------------------------------------------------------------- mug


def _mug_radius(params: dict[str, Any]) -> Callable[[np.ndarray], np.ndarray]:
    """Outer body radius r(z) (m) of a mug, z in [0, H]."""
    H, R, style = params["height"], params["radius"], params["body"]
    if style == "straight":
        return lambda z: np.full_like(np.asarray(z, dtype=float), R)
    if style == "tapered":
        rb, rt = params["radius_bottom"], params["radius_top"]
        return lambda z: rb + (rt - rb) * np.asarray(z, dtype=float) / H
    c = params["bulge"]
    return lambda z: R * (1.0 + c * np.sin(np.pi * np.asarray(z, dtype=float) / H))


def _handle_path(p: dict[str, Any], r_of: Callable) -> np.ndarray:
    """Handle centre line (P, 2) in the x-z plane, both ends inside the mug wall."""
    zt, zb, reach, b, w = p["handle_top_z"], p["handle_bottom_z"], p["handle_reach"], p["handle_half_height"], p["wall"]
    r_top, r_bot = float(r_of(zt)), float(r_of(zb))
    x_out = max(r_top, r_bot) + reach
    zm, span = (zt + zb) / 2, zt - zb
    if p["handle"] == "round":
        th0 = np.deg2rad(p["handle_end_angle"])
        r_end = min(r_top, r_bot) - w / 2
        xc = (r_end - x_out * np.cos(th0)) / (1 - np.cos(th0))
        ax, az = x_out - xc, (span / 2) / np.sin(th0)
        t = np.linspace(th0, -th0, 48)
        return np.stack([xc + ax * np.cos(t), zm + az * np.sin(t)], axis=1)
    limit = min(span / 2, x_out - max(r_top, r_bot)) * 0.95
    rc = limit if p["handle"] == "d_shaped" else max(1.6 * b, 0.35 * limit)
    rc = min(rc, limit)
    xa_t, xa_b = r_top - w / 2, r_bot - w / 2
    pts = []
    pts += [(x, zt) for x in np.linspace(xa_t, x_out - rc, 8)[:-1]]
    pts += [(x_out - rc + rc * np.cos(a), zt - rc + rc * np.sin(a)) for a in np.linspace(np.pi / 2, 0, 10)[:-1]]
    n_v = max(2, int(np.ceil((span - 2 * rc) / 0.004)) + 1)
    pts += [(x_out, z) for z in np.linspace(zt - rc, zb + rc, n_v)[:-1]]
    pts += [(x_out - rc + rc * np.cos(a), zb + rc + rc * np.sin(a)) for a in np.linspace(0, -np.pi / 2, 10)[:-1]]
    pts += [(x, zb) for x in np.linspace(x_out - rc, xa_b, 8)]
    path = np.asarray(pts)
    keep = np.r_[True, np.linalg.norm(np.diff(path, axis=0), axis=1) > 1e-6]
    return path[keep]


def _handle_top(path: np.ndarray, r_of: Callable, b: float) -> np.ndarray:
    """(3,) highest point of the handle's upper surface outside the body (x-z plane)."""
    tang = np.gradient(path, axis=0)
    normal = np.stack([-tang[:, 1], tang[:, 0]], axis=1)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    normal *= np.sign(normal[:, 1:2] + 1e-12)  # the side facing up
    surf = path + b * normal
    outside = path[:, 0] - b > r_of(path[:, 1])
    cand = surf[outside] if outside.any() else surf
    top = cand[cand[:, 1] > cand[:, 1].max() - 1e-4]
    i = np.argmin(np.abs(cand[:, 0] - top[:, 0].mean()) + 10 * (cand[:, 1] < cand[:, 1].max() - 1e-4))
    return np.array([cand[i, 0], 0.0, cand[i, 1]])


def _rim(shell) -> tuple[float, float]:
    """(r, z) of the middle of the rim: centre of the wall's top 0.5 mm in the (r, z) profile."""
    top = (shell ^ shapes.box(0.0, 1.0, -1.0, 1.0)).bounds()[3]
    b = (shell ^ shapes.box(0.0, 1.0, top - 5e-4, top + 1.0)).bounds()
    r = (b[0] + b[2]) / 2
    z = (shell ^ shapes.box(r - 1e-4, r + 1e-4, -1.0, 1.0)).bounds()[3]  # the surface above r
    return float(r), float(z)


def sample_mug_params(rng: np.random.Generator, height_range: tuple[float, float] = MUG_HEIGHT,
                      width_range: tuple[float, float] | None = None) -> dict[str, Any]:
    """Sample mug parameters (metres): body style, radii, thicknesses, handle style and size.

    ``width_range``: (min, max) mean body diameter (m), None = ``MUG_WIDTH``; the same draws
    as without it, so only the radius changes."""
    p: dict[str, Any] = {}
    p["height"] = H = _u(rng, *height_range)
    lo, hi = MUG_WIDTH if width_range is None else width_range
    p["radius"] = R = _u(rng, lo / 2, hi / 2)
    p["body"] = str(rng.choice(["straight", "tapered", "curved"]))
    q = _u(rng, 0.78, 0.9) if rng.random() < 0.5 else _u(rng, 1.1, 1.25)
    p["radius_bottom"], p["radius_top"] = 2 * R / (1 + q), 2 * R * q / (1 + q)
    p["bulge"] = _u(rng, -0.1, -0.04) if rng.random() < 0.4 else _u(rng, 0.05, 0.12)
    p["wall"] = _u(rng, 0.0025, 0.007)
    p["bottom"] = tb = _u(rng, 0.004, 0.014)
    p["base_fillet"] = _u(rng, 0.002, 0.007)
    p["base_recess"] = _u(rng, 0.0012, min(0.003, tb - 0.0025)) if rng.random() < 0.5 else 0.0
    p["handle"] = str(rng.choice(["round", "d_shaped", "squarish"]))
    p["handle_half_height"] = b = _u(rng, 0.003, 0.006)
    p["handle_half_width"] = _u(rng, max(b, 0.004), 0.009)
    top_margin = _u(rng, 0.008, 0.02) + b
    span = min(_u(rng, 0.045, 0.07), H - top_margin - (0.01 + b))
    p["handle_top_z"] = H - top_margin
    p["handle_bottom_z"] = H - top_margin - span
    p["handle_reach"] = _u(rng, 0.014, 0.028) + b  # centre line; the finger hole is 1.4-2.8 cm
    p["handle_end_angle"] = _u(rng, 60.0, 75.0)
    return p


def build_mug(p: dict[str, Any], segments: int = 48) -> Generated:
    """Build a mug from its parameters (see ``sample_mug_params``)."""
    H, w, tb = p["height"], p["wall"], p["bottom"]
    r_of = _mug_radius(p)
    z = np.linspace(0.0, H, 25)
    outline = np.concatenate([[[0.0, 0.0]], np.stack([r_of(z), z], axis=1), [[0.0, H]]])
    tall = np.concatenate([outline[:-1], [[float(r_of(H)), H + 0.05], [0.0, H + 0.05]]])
    outer = shapes.fillet(shapes.polygon(tall), p["base_fillet"]) ^ shapes.box(-1.0, 1.0, -1.0, H)  # round base only
    if p["base_recess"] > 0:
        rr = float(r_of(0.0)) - p["base_fillet"] - 0.003
        outer = shapes.fillet(outer - shapes.box(-rr, rr, -0.01, p["base_recess"]), 0.0008)
    top = float(r_of(H))
    walls = shapes.polygon(np.concatenate([[[0.0, -0.05], [float(r_of(0.0)), -0.05]], outline[1:]]))
    cavity = shapes.offset(walls + shapes.box(-top, top, H - 1e-3, H + 0.05), -w)  # no floor yet
    cavity = cavity ^ shapes.box(-1.0, 1.0, tb, H + 0.1)
    cavity = shapes.fillet(cavity, min(0.006, 0.4 * (H - tb)))
    shell = shapes.fillet(outer - cavity, min(0.45 * w, 0.3 * (tb - p["base_recess"])))
    body = shapes.revolve(shell, segments)
    path = _handle_path(p, r_of)
    handle = shapes.tube(path, p["handle_half_width"], p["handle_half_height"])
    cut = shapes.revolve(shapes.offset(cavity, 2e-4), segments)
    mesh = shapes.union(body, shapes.difference(handle, cut))
    _check(mesh, "mug")
    b = p["handle_half_height"]
    zm = (p["handle_top_z"] + p["handle_bottom_z"]) / 2
    x_out = path[:, 0].max()
    rim_r, rim_z = _rim(shell)
    kp = {
        "handle_top": _handle_top(path, r_of, b).tolist(),
        "handle_outer": [float(x_out + b), 0.0, float(path[np.argmax(path[:, 0]), 1])],
        "handle_hole": [float((r_of(zm) + x_out - b) / 2), 0.0, zm],
        "rim_front": [rim_r, 0.0, rim_z],
        "rim_back": [-rim_r, 0.0, rim_z],
        "bottom_centre": [0.0, 0.0, p["base_recess"]],
        "cavity_bottom": [0.0, 0.0, tb],
    }
    mesh, kp = _recentre(mesh, kp)
    return Generated(mesh, p, kp)


def mug(rng: np.random.Generator, height_range: tuple[float, float] = MUG_HEIGHT) -> Generated:
    """A random mug (see the module docstring for the ranges)."""
    return build_mug(sample_mug_params(rng, height_range))


# ---------------------------------------------------------------------------------------- bowl


def sample_bowl_params(rng: np.random.Generator, diameter_range: tuple[float, float] = BOWL_DIAMETER) -> dict[str, Any]:
    """Sample bowl parameters (metres): style, diameter, depth, thickness, foot ring, lip."""
    p: dict[str, Any] = {}
    p["diameter"] = D = _u(rng, *diameter_range)
    p["style"] = style = str(rng.choice(["hemispherical", "conical", "flat_bottomed"]))
    p["thickness"] = t = _u(rng, 0.003, 0.006) + 0.02 * (D - 0.10)
    p["bottom"] = t * _u(rng, 1.0, 1.6)
    p["foot"] = bool(rng.random() < 0.5)
    p["lip"] = bool(rng.random() < 0.5)
    p["lip_radius"] = t * _u(rng, 0.6, 0.9) if p["lip"] else 0.0
    p["depth"] = D * (_u(rng, 0.38, 0.5) if style == "hemispherical" else _u(rng, 0.28, 0.42))
    rb = {"hemispherical": (0.15, 0.35), "conical": (0.3, 0.5), "flat_bottomed": (0.55, 0.72)}[style]
    p["base_fraction"] = _u(rng, max(rb[0], 0.32 if p["foot"] else 0.0), max(rb[1], 0.4 if p["foot"] else 0.0))
    p["exponent"] = {"hemispherical": 2.0, "conical": 1.0, "flat_bottomed": _u(rng, 2.5, 4.0)}[style]
    p["foot_height"] = _u(rng, 0.004, 0.009) if p["foot"] else 0.0
    p["foot_width"] = _u(rng, 0.003, 0.006)
    p["foot_position"] = _u(rng, 0.75, 0.95)
    return p


def build_bowl(p: dict[str, Any], segments: int = 64) -> Generated:
    """Build a bowl from its parameters (see ``sample_bowl_params``)."""
    t, tb, lr = p["thickness"], p["bottom"], p["lip_radius"]
    R = p["diameter"] / 2 - 0.3 * lr
    H, z0 = p["depth"], p["foot_height"]
    rb = R * p["base_fraction"]
    n = p["exponent"]
    phi = np.linspace(0.0, np.pi / 2, 40)
    r = rb + (R - rb) * np.sin(phi) ** (2.0 / n)
    z = z0 + (H - z0) * (1.0 - np.cos(phi) ** (2.0 / n))
    outline = np.concatenate([[[0.0, z0]], np.stack([r, z], axis=1), [[0.0, H]]])
    outer = shapes.fillet(shapes.polygon(outline), min(0.004, 0.3 * rb + 1e-4))
    column = shapes.box(-R, R, H - 1e-4, H + 0.05)
    cavity = shapes.offset(outer + column, -t) ^ shapes.box(-1.0, 1.0, z0 + tb, H + 0.1)
    shell = outer - cavity
    if p["lip"]:
        shell = shell + shapes.disc(R - 0.7 * lr, H - lr, lr)
    if p["foot"]:
        rf = rb * p["foot_position"]
        shell = shell + shapes.ring(rf - p["foot_width"], rf, 0.0, z0 + tb / 2)
    shell = shapes.fillet(shell, 0.4 * t)
    mesh = shapes.revolve(shell, segments, simplify=1.5e-4)
    _check(mesh, "bowl")
    rim_r, rim_z = _rim(shell)
    kp = {
        "rim_front": [rim_r, 0.0, rim_z],
        "rim_back": [-rim_r, 0.0, rim_z],
        "bottom_centre": [0.0, 0.0, z0],
        "cavity_bottom": [0.0, 0.0, z0 + tb],
    }
    mesh, kp = _recentre(mesh, kp)
    return Generated(mesh, p, kp)


def bowl(rng: np.random.Generator, diameter_range: tuple[float, float] = BOWL_DIAMETER) -> Generated:
    """A random bowl (see the module docstring for the ranges)."""
    return build_bowl(sample_bowl_params(rng, diameter_range))


# -------------------------------------------------------------------------------------- bottle


def sample_bottle_params(rng: np.random.Generator, height_range: tuple[float, float] = BOTTLE_HEIGHT,
                         width_range: tuple[float, float] | None = None) -> dict[str, Any]:
    """Sample bottle parameters (metres): body section, shoulder, neck, cap.

    ``width_range``: (min, max) body diameter (m), at most 0.45 of the height; None = the
    default 4.5-7.8 cm, at most 0.3 of the height (and 5.4 cm always allowed)."""
    p: dict[str, Any] = {}
    p["height"] = H = _u(rng, *height_range)
    if width_range is None:
        p["radius"] = Rb = _u(rng, 0.0225, min(0.039, max(0.027, 0.15 * H)))
    else:
        lo, hi = width_range[0] / 2, width_range[1] / 2
        p["radius"] = Rb = _u(rng, lo, max(lo, min(hi, 0.225 * H)))
    p["section"] = str(rng.choice(["round", "round", "rounded_square"]))
    p["square_exponent"] = _u(rng, 3.0, 5.0)
    p["shoulder"] = str(rng.choice(["round", "conical", "s_curve"]))
    p["neck_radius"] = Rn = min(_u(rng, 0.010, 0.019), 0.6 * Rb)
    p["cap_height"] = hc = _u(rng, 0.012, 0.028)
    p["cap_radius"] = Rn + _u(rng, 0.001, 0.004)
    p["neck_length"] = Ln = H * _u(rng, 0.03, 0.25)
    p["shoulder_height"] = hs = max(H * _u(rng, 0.08, 0.22), 1.2 * (Rb - Rn))
    excess = 0.4 * H - (H - hc - Ln - hs)
    if excess > 0:  # keep the body at least 40% of the height
        scale = 1 - excess / (Ln + hs)
        p["neck_length"], p["shoulder_height"] = Ln * scale, hs * scale
    p["base_fillet"] = _u(rng, 0.003, 0.009)
    p["waist"] = _u(rng, 0.02, 0.07) if rng.random() < 0.3 else 0.0
    p["bead"] = bool(rng.random() < 0.5)
    return p


def _superellipse_gain(theta: np.ndarray, n: float) -> np.ndarray:
    """Radius of the superellipse |x|^n + |y|^n = 1 in direction ``theta`` (>= 1 off the axes)."""
    return 1.0 / (np.abs(np.cos(theta)) ** n + np.abs(np.sin(theta)) ** n) ** (1.0 / n)


def build_bottle(p: dict[str, Any], segments: int = 64) -> Generated:
    """Build a bottle from its parameters (see ``sample_bottle_params``)."""
    H, Rb, Rn, Rc = p["height"], p["radius"], p["neck_radius"], p["cap_radius"]
    hc, Ln, hs = p["cap_height"], p["neck_length"], p["shoulder_height"]
    Hb = H - hc - Ln - hs
    zb = np.linspace(0.0, Hb, 16)
    rbody = Rb * (1.0 - p["waist"] * np.sin(np.pi * zb / Hb))
    s = np.linspace(0.0, 1.0, 24)[1:]
    if p["shoulder"] == "round":
        rs = Rn + (Rb - Rn) * np.cos(s * np.pi / 2)
    elif p["shoulder"] == "conical":
        rs = Rb + (Rn - Rb) * s
    else:
        rs = Rn + (Rb - Rn) * 0.5 * (1 + np.cos(np.pi * s))
    zs = Hb + hs * (np.sin(s * np.pi / 2) if p["shoulder"] == "round" else s)
    zn = Hb + hs + Ln
    outline = np.concatenate(
        [[[0.0, 0.0]], np.stack([rbody, zb], axis=1), np.stack([rs, zs], axis=1), [[Rn, zn], [Rc, zn], [Rc, H], [0.0, H]]]
    )
    region = shapes.polygon(outline)
    if p["bead"]:
        region = region + shapes.disc(Rn, zn - 0.003, min(0.0015, 0.5 * (Rc - Rn) + 0.001))
    region = shapes.fillet(region, 0.001)
    base = shapes.offset(shapes.offset(region, -p["base_fillet"]), p["base_fillet"])
    region = (region - shapes.box(-1.0, 1.0, -0.01, 0.02)) + (base ^ shapes.box(-1.0, 1.0, -0.01, 0.02))
    mesh = shapes.revolve(region, segments)
    if p["section"] == "rounded_square":
        v = mesh.vertices.copy()
        theta = np.arctan2(v[:, 1], v[:, 0])
        wz = np.clip(1.0 - (v[:, 2] - Hb) / (0.8 * hs), 0.0, 1.0)
        wz = wz * wz * (3 - 2 * wz)  # smoothstep: square body, round neck
        gain = 1.0 + (_superellipse_gain(theta, p["square_exponent"]) - 1.0) * wz
        v[:, :2] *= gain[:, None]
        mesh = trimesh.Trimesh(v, mesh.faces, process=False)
    _check(mesh, "bottle")
    kp = {
        "cap_top": [0.0, 0.0, H],
        "cap_side": [Rc, 0.0, H - hc / 2],
        "neck_base": [Rn, 0.0, Hb + hs],
        "body_side": [float(Rb * (1.0 - p["waist"])), 0.0, Hb / 2],
        "bottom_centre": [0.0, 0.0, 0.0],
    }
    mesh, kp = _recentre(mesh, kp)
    return Generated(mesh, p, kp)


def bottle(rng: np.random.Generator, height_range: tuple[float, float] = BOTTLE_HEIGHT) -> Generated:
    """A random bottle (see the module docstring for the ranges)."""
    return build_bottle(sample_bottle_params(rng, height_range))


GENERATORS: dict[str, Callable[..., Generated]] = {"mug": mug, "bowl": bowl, "bottle": bottle}
"""Generator name (a registry entry's ``generator``) -> ``f(rng, size_range) -> Generated``."""


@dataclasses.dataclass(frozen=True)
class Builder:
    """A generator in two steps, as the augment stage uses it: parameters, then the mesh."""

    sample: Callable[..., dict[str, Any]]
    """``sample(rng, size_range) -> params``."""
    build: Callable[..., Generated]
    """``build(params, segments) -> Generated``."""
    segments_num: int = 1
    segments_den: int = 1
    """The body gets ``augment.segments * num // den`` facets around its axis."""
    takes_width: bool = False
    """``sample(rng, size_range, width_range)`` accepts a body width range (the registry's ``width``)."""

    def segments(self, base_segments: int) -> int:
        return base_segments * self.segments_num // self.segments_den


BUILDERS: dict[str, Builder] = {
    "mug": Builder(sample_mug_params, build_mug, takes_width=True),
    "bowl": Builder(sample_bowl_params, build_bowl, 4, 3),
    "bottle": Builder(sample_bottle_params, build_bottle, 4, 3, takes_width=True),
}
"""Generator name -> its two-step builder (``fgcore.dataset.pipeline.procedural_shapes``)."""


def generate(category: str, rng: np.random.Generator, size_range: tuple[float, float] | None = None) -> Generated:
    """Generate one object of ``category`` ("mug" | "bowl" | "bottle").

    ``size_range`` is the (min, max) height in metres for mugs and bottles and the rim diameter
    for bowls; None uses the module defaults.
    """
    if category not in GENERATORS:
        raise FuncGraspError(f"category: no procedural generator for {category!r} (known: {', '.join(GENERATORS)})")
    fn = GENERATORS[category]
    return fn(rng) if size_range is None else fn(rng, tuple(size_range))
