"""The parallel-jaw gripper as a specification, in the ACRONYM / Contact-GraspNet convention.

Gripper frame (``T_obj_gripper`` maps gripper points into the object frame):
origin at the hand base, +z the approach direction, fingers close along +-x, +y = z x x.
For opening ``w`` the finger contact centres are at (-w/2, 0, d) ("left", the contact point
``p`` of the NSGF) and (+w/2, 0, d) ("right", ``p' = p + w b``) with d = ``contact_depth``.
So the NSGF triple maps to the gripper axes as: baseline b = +x, tangential t = +y,
approach a = +z, and b = t x a.

A ``GripperSpec`` holds the geometry every stage needs (stroke, contact depth, fingertip, the
box model of palm and fingers, the control points, the finger force); ``PRESETS`` has the
Franka hand (the default, the ACRONYM hand) and the Robotiq 2F-85. The params file's top-level
``gripper`` (a preset name, or a mapping ``{preset: ..., <field>: ...}``) selects the process's
*active* gripper: each stage that uses a hand calls ``activate(params.get("gripper"))`` before
it builds anything (``SimConfig`` takes the active gripper for the simulator's hand), and so
does the predictor's settings loader; the functions below use it unless given a ``spec``. The module attributes ``MAX_WIDTH``, ``CONTACT_DEPTH``,
``FINGERTIP_Z``, ``HAND_DEPTH`` and ``CONTROL_POINTS`` read the active gripper at access time.
"""

from __future__ import annotations

import contextlib
import dataclasses
from typing import Any, Iterator, Mapping

import numpy as np

from fgcore.config import check, from_dict
from fgcore.errors import ConfigError
from fgcore.lazy import lazy

torch = lazy("torch")


@dataclasses.dataclass(frozen=True)
class GripperSpec:
    """A parallel-jaw hand in the gripper frame above (lengths in m). Defaults: the Franka hand."""

    name: str = "franka_panda"
    """Preset name (or a user's name for a custom hand)."""
    max_width: float = 0.08
    """Maximum finger opening (stroke)."""
    contact_depth: float = 0.1034
    """z of the finger contact centres (the middle of the pads)."""
    fingertip_z: float = 0.112
    """z of the fingertips."""
    palm: tuple[float, float, float] = (0.1025, 0.031, 0.066)
    """Palm box: half extents along x and y, and its depth: it spans z in [0, depth]."""
    finger_root_z: float = 0.0584
    """z where the finger boxes start (the finger joints' origin)."""
    finger_thickness: float = 0.02
    """Finger box extent along x, outwards from the inner face at x = +-w/2."""
    finger_half_width: float = 0.01
    """Finger box half extent along y."""
    control_points: tuple[tuple[float, float, float], ...] = (
        (0.0, 0.0, 0.0), (0.05269, 0.0, 0.07527), (-0.05269, 0.0, 0.07527),
        (0.05269, 0.0, 0.10527), (-0.05269, 0.0, 0.10527))
    """(5, 3) Contact-GraspNet control points, for rotation losses and grasp distances."""
    force: float = 70.0
    """Force of each finger (N): the simulator's finger motors unless ``sim.finger_force`` is set."""
    mass: float = 0.81
    """Mass of the hand body (kg; the simulator's hand, whose inertia is the Franka URDF's for every preset)."""
    sim_model: str = "franka_meshes"
    """The simulator's hand: ``franka_meshes`` (pybullet_data's Franka meshes, the calibrated
    hand) or ``boxes`` (the box model below as primitive boxes)."""

    def validate(self) -> None:
        check(self.max_width > 0, "max_width", "must be > 0")
        check(0 < self.finger_root_z < self.contact_depth < self.fingertip_z, "contact_depth",
              "need 0 < finger_root_z < contact_depth < fingertip_z")
        check(len(self.palm) == 3 and min(self.palm) > 0, "palm", "need three positive lengths [half_x, half_y, depth]")
        check(self.finger_thickness > 0 and self.finger_half_width > 0, "finger_thickness", "finger sizes must be > 0")
        check(np.shape(self.control_points) == (5, 3), "control_points", "need five [x, y, z] points")
        check(self.force > 0 and self.mass > 0, "force", "force and mass must be > 0")
        check(self.sim_model in ("franka_meshes", "boxes"), "sim_model", "expected franka_meshes or boxes")

    @property
    def control_array(self) -> np.ndarray:
        """(5, 3) float64 ``control_points``."""
        return np.asarray(self.control_points, dtype=np.float64)


FRANKA_PANDA = GripperSpec()
"""The Franka hand of ACRONYM and Contact-GraspNet (the project's calibrated default)."""

ROBOTIQ_2F85 = GripperSpec(
    name="robotiq_2f85",
    max_width=0.085,
    contact_depth=0.1415,
    fingertip_z=0.160,
    palm=(0.0575, 0.035, 0.110),
    finger_root_z=0.110,
    finger_thickness=0.012,
    finger_half_width=0.011,
    control_points=((0.0, 0.0, 0.0), (0.0552, 0.0, 0.1135), (-0.0552, 0.0, 0.1135),
                    (0.0552, 0.0, 0.1435), (-0.0552, 0.0, 0.1435)),
    force=70.0,
    mass=0.925,
    sim_model="boxes",
)
"""The Robotiq 2F-85 as a parallel jaw, from its published figures (rounded): 85 mm stroke,
0.925 kg, 20-235 N grip force (70 N here: the force the simulator is calibrated at; at 100 N
Bullet squeezed thin-walled 50 g objects out of the grip, docs/gripper.md), 22 mm wide pads about 38 mm long
whose tips are about 0.16 m from the coupling, the body and the open linkage about 115 mm wide
and 70 mm deep. The real fingertips follow the linkage's arc (they rise a few mm as they close);
this model keeps them parallel at a fixed depth (docs/gripper.md)."""

PRESETS: dict[str, GripperSpec] = {g.name: g for g in (FRANKA_PANDA, ROBOTIQ_2F85)}
"""Grippers by name: ``params.yaml`` ``gripper: <name>``."""

_ACTIVE: list[GripperSpec] = [FRANKA_PANDA]


def active() -> GripperSpec:
    """The process's active gripper (``FRANKA_PANDA`` unless ``set_active`` / ``use`` changed it)."""
    return _ACTIVE[0]


def set_active(spec: GripperSpec) -> GripperSpec:
    """Make ``spec`` the active gripper; returns the previous one."""
    prev, _ACTIVE[0] = _ACTIVE[0], spec
    return prev


@contextlib.contextmanager
def use(spec: GripperSpec) -> Iterator[GripperSpec]:
    """``with use(ROBOTIQ_2F85): ...`` runs the block with ``spec`` active, then restores."""
    prev = set_active(spec)
    try:
        yield spec
    finally:
        set_active(prev)


def load_gripper(value: Any, where: str = "gripper") -> GripperSpec:
    """A params ``gripper`` value -> ``GripperSpec``: a preset name, or a mapping
    ``{preset: <name>, <field>: <value>, ...}`` overriding a preset's fields (default preset:
    franka_panda). A missing value is the Franka hand; anything else is a one-line ``ConfigError``."""
    if value is None:
        return FRANKA_PANDA
    if isinstance(value, str):
        if value not in PRESETS:
            raise ConfigError(f"{where}: unknown gripper {value!r} (presets: {', '.join(PRESETS)})")
        return PRESETS[value]
    if not isinstance(value, Mapping):
        raise ConfigError(f"{where}: expected a preset name ({', '.join(PRESETS)}) or a mapping, got {value!r:.40}")
    data = dict(value)
    preset = data.pop("preset", FRANKA_PANDA.name)
    base = load_gripper(preset, f"{where}.preset")
    data.setdefault("name", base.name if not (set(data) - {"name"}) else f"{base.name}_custom")
    return from_dict(GripperSpec, data, where, base=base)


def activate(value: Any, where: str = "gripper") -> GripperSpec:
    """``load_gripper(value)`` made the active gripper (a stage's first step); returns it."""
    spec = load_gripper(value, where)
    set_active(spec)
    return spec


def h5_type(spec: GripperSpec | None = None) -> str:
    """The ``gripper/type`` string of ACRONYM-style h5 files: "panda" for the Franka hand (as
    ACRONYM writes it), else the preset name."""
    spec = spec or active()
    return "panda" if spec == FRANKA_PANDA else spec.name


def __getattr__(name: str):
    """``MAX_WIDTH`` & co.: the active gripper's values, read at access time."""
    spec = active()
    if name == "MAX_WIDTH":
        return spec.max_width
    if name == "CONTACT_DEPTH":
        return spec.contact_depth
    if name == "FINGERTIP_Z":
        return spec.fingertip_z
    if name == "HAND_DEPTH":
        return spec.palm[2]
    if name == "FINGER_ROOT_Z":
        return spec.finger_root_z
    if name == "CONTROL_POINTS":
        return spec.control_array
    raise AttributeError(f"module 'fgcore.gripper' has no attribute {name!r}")


ROLL_180 = np.diag([-1.0, -1.0, 1.0, 1.0])
"""T_gripper_gripper' of a 180-degree roll about +z: the same physical grasp."""


def grasp_pose(contact: np.ndarray, approach: np.ndarray, baseline: np.ndarray, width: np.ndarray,
               spec: GripperSpec | None = None) -> np.ndarray:
    """Gripper poses from the left contact point, approach, baseline and opening.

    Parameters
    ----------
    contact : (N, 3) left contact points p in the object frame.
    approach : (N, 3) approach directions a (need not be unit or exactly orthogonal to b).
    baseline : (N, 3) baseline directions b, from p towards the right contact.
    width : (N,) openings w (m).
    spec : the gripper (default: the active one); its ``contact_depth`` places the hand base.

    Returns
    -------
    (N, 4, 4) float64 ``T_obj_gripper``; b is kept exactly and a is orthogonalised against it.
    """
    p = np.asarray(contact, dtype=np.float64).reshape(-1, 3)
    b = _unit(np.asarray(baseline, dtype=np.float64).reshape(-1, 3))
    a = np.asarray(approach, dtype=np.float64).reshape(-1, 3)
    a = _unit(a - np.sum(a * b, axis=1, keepdims=True) * b)
    t = np.cross(a, b)
    w = np.asarray(width, dtype=np.float64).reshape(-1)
    T = np.zeros((len(p), 4, 4))
    T[:, :3, 0], T[:, :3, 1], T[:, :3, 2] = b, t, a
    T[:, :3, 3] = p + 0.5 * w[:, None] * b - (spec or active()).contact_depth * a
    T[:, 3, 3] = 1.0
    return T


def contacts(T_obj_gripper: np.ndarray, width: np.ndarray, spec: GripperSpec | None = None) -> np.ndarray:
    """(N, 4, 4) poses and (N,) openings -> (N, 2, 3) left and right contact points."""
    T = np.asarray(T_obj_gripper, dtype=np.float64).reshape(-1, 4, 4)
    w = np.asarray(width, dtype=np.float64).reshape(-1)
    centre = T[:, :3, 3] + (spec or active()).contact_depth * T[:, :3, 2]
    half = 0.5 * w[:, None] * T[:, :3, 0]
    return np.stack([centre - half, centre + half], axis=1)


def control_points(T_obj_gripper: np.ndarray, symmetric: bool = False, spec: GripperSpec | None = None) -> np.ndarray:
    """(N, 4, 4) poses -> (N, 5, 3) control points in the object frame (swapped fingers if symmetric)."""
    pts = (spec or active()).control_array.copy()
    if symmetric:
        pts[:, 0] *= -1.0
    T = np.asarray(T_obj_gripper, dtype=np.float64).reshape(-1, 4, 4)
    return np.einsum("nij,kj->nki", T[:, :3, :3], pts) + T[:, None, :3, 3]


def grasp_distance(T_a: np.ndarray, T_b: np.ndarray) -> np.ndarray:
    """Symmetry-aware control-point distance (m) between (N, 4, 4) pose pairs -> (N,)."""
    ca = control_points(T_a)
    d0 = np.linalg.norm(ca - control_points(T_b), axis=-1).mean(axis=1)
    d1 = np.linalg.norm(ca - control_points(T_b, symmetric=True), axis=-1).mean(axis=1)
    return np.minimum(d0, d1)


def box_model(width: float, spec: GripperSpec | None = None) -> list[tuple[np.ndarray, np.ndarray]]:
    """Axis-aligned boxes (lo, hi) in the gripper frame approximating the hand at opening ``width``.

    Three boxes: the hand body and the two fingers (inner faces at x = +-width/2). A fast
    stand-in for the meshes in collision checks against an occupancy or signed distance.
    """
    g = spec or active()
    half = 0.5 * float(width)
    (hx, hy, depth), th, fy, z0, z1 = g.palm, g.finger_thickness, g.finger_half_width, g.finger_root_z, g.fingertip_z
    return [
        (np.array([-hx, -hy, 0.0]), np.array([hx, hy, depth])),
        (np.array([-half - th, -fy, z0]), np.array([-half, fy, z1])),
        (np.array([half, -fy, z0]), np.array([half + th, fy, z1])),
    ]


def box_surface_points(width: float, spacing: float = 0.006, spec: GripperSpec | None = None) -> np.ndarray:
    """(M, 3) points on the faces of ``box_model(width)`` at about ``spacing`` m, gripper frame."""
    out = []
    for lo, hi in box_model(width, spec):
        axes = [np.linspace(lo[i], hi[i], max(2, int(np.ceil((hi[i] - lo[i]) / spacing)) + 1)) for i in range(3)]
        g = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        on_face = np.zeros(len(g), dtype=bool)
        for i in range(3):
            on_face |= np.isclose(g[:, i], lo[i]) | np.isclose(g[:, i], hi[i])
        out.append(g[on_face])
    return np.concatenate(out, axis=0)


def box_points_with_sides(spacing: float = 0.006, spec: GripperSpec | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Box-model surface points at opening 0 and their finger side: (M, 3) points, (M,) side.

    side is 0 for the hand body, -1 / +1 for the left / right finger, so the points at opening w
    are ``points + side * w / 2 * e_x`` (the finger boxes translate with the opening): one point
    set serves a whole batch of grasps with different openings.
    """
    w = (spec or active()).max_width
    p0 = box_surface_points(0.0, spacing, spec)
    p1 = box_surface_points(w, spacing, spec)
    side = np.round((p1[:, 0] - p0[:, 0]) / (0.5 * w)).astype(np.float64)
    return p0, side


def points_in_hand(T_frame_gripper: np.ndarray, width: np.ndarray, points: np.ndarray, tolerance: float = 0.0,
                   chunk: int = 64, spec: GripperSpec | None = None) -> np.ndarray:
    """(N,) bool: some of the (P, 3) ``points`` (same frame as the poses) lie inside the box model
    of the (N, 4, 4) grasps at their (N,) openings, each box shrunk by ``tolerance`` (m) per side.

    With points sampled on an object's surface this catches walls thinner than any sampling of
    the gripper (a wall crossing a finger puts surface points inside it); ``tolerance`` lets a
    grasp touch the object that deep, as the simulator's penetration tolerance does.

    Each box is tested axis by axis on (n, P) slices, and the two fingers (which differ only in
    x) share their y and z tests: the same float32 comparisons as a test of each whole box, so
    the same answers, 2-3x faster (a predict frame tests ~2,500 grasps against ~5,000 points).
    """
    T = torch.as_tensor(np.asarray(T_frame_gripper, np.float64).reshape(-1, 4, 4), dtype=torch.float32)
    g = spec or active()
    half = torch.as_tensor(0.5 * np.clip(np.asarray(width, np.float64).reshape(-1), 0.0, g.max_width), dtype=torch.float32)
    P = torch.as_tensor(np.asarray(points, np.float64).reshape(-1, 3), dtype=torch.float32)
    (palm_lo, palm_hi), (left_lo, left_hi), (right_lo, right_hi) = box_model(0.0, g)
    assert np.allclose(left_lo[1:], right_lo[1:]) and np.allclose(left_hi[1:], right_hi[1:])  # fingers differ in x only

    def f32(v):
        return torch.as_tensor(np.asarray(v, np.float64), dtype=torch.float32)

    plo, phi = f32(palm_lo + tolerance), f32(palm_hi - tolerance)
    flo, fhi = f32(left_lo + tolerance), f32(left_hi - tolerance)  # y and z bounds of both fingers
    xl = (f32(left_lo[0] + tolerance), f32(left_hi[0] - tolerance))  # left finger x at opening 0, moves by -half
    xr = (f32(right_lo[0] + tolerance), f32(right_hi[0] - tolerance))  # right finger, moves by +half
    out = np.zeros(len(T), bool)
    with torch.no_grad():
        for s in range(0, len(T), chunk):
            R, t = T[s : s + chunk, :3, :3], T[s : s + chunk, :3, 3]
            q = torch.einsum("nji,npj->inp", R, P[None] - t[:, None])  # (3, n, P) gripper frame
            x, y, z = q[0], q[1], q[2]
            h = half[s : s + chunk, None]
            palm = (x > plo[0]) & (x < phi[0]) & (y > plo[1]) & (y < phi[1]) & (z > plo[2]) & (z < phi[2])
            fingers_yz = (y > flo[1]) & (y < fhi[1]) & (z > flo[2]) & (z < fhi[2])
            # the box test compares x with (bound + shift) rounded to float32, as here
            left = (x > xl[0] - h) & (x < xl[1] - h)
            right = (x > xr[0] + h) & (x < xr[1] + h)
            out[s : s + chunk] = (palm | (fingers_yz & (left | right))).any(dim=1).numpy()
    return out


def box_points_at(T_frame_gripper: np.ndarray, width: np.ndarray, spacing: float = 0.006, spec: GripperSpec | None = None) -> np.ndarray:
    """(N, 4, 4) poses and (N,) openings -> (N, M, 3) box-model surface points in that frame."""
    T = np.asarray(T_frame_gripper, dtype=np.float64).reshape(-1, 4, 4)
    w = np.clip(np.asarray(width, dtype=np.float64).reshape(-1), 0.0, (spec or active()).max_width)
    p0, side = box_points_with_sides(spacing, spec)
    local = p0[None] + (side[None, :] * 0.5 * w[:, None])[..., None] * np.array([1.0, 0.0, 0.0])
    return np.einsum("nij,nmj->nmi", T[:, :3, :3], local) + T[:, None, :3, 3]


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(n, 1e-12)
