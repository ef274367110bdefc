"""One pybullet world with a free-floating Franka hand and one object: runs grasp trials.

The world frame *is* the object frame: the object body sits at the identity, so a trial's
``T_obj_gripper`` is the hand's world pose. The hand is a free body held by a fixed constraint
that the protocol moves (shake or lift); the two fingers are velocity-controlled at
``finger_speed`` with ``finger_force`` each and coupled by a gear constraint (q_left = q_right),
so they close symmetrically. Every trial starts in a freshly built world (the bodies are
rebuilt after each simulated trial, ``GraspSimulator._fresh``; ``restoreState`` left contact
caches behind), so a trial's verdict does not depend on which trials ran before it in the same
process: results are identical however trials are batched or ordered.

The object's convex parts collide grown by ``collision_margin`` (6 mm: fingers that start within
a few millimetres of the object start in contact, as in FleX; docs/sim.md).

Protocol (``SimConfig.protocol``):
1. reject a start pose whose hand penetrates the grown parts by more than
   ``penetration_tolerance`` (``getClosestPoints``): ``initial_collision``;
2. close with gravity off; neither finger touching: ``no_contact``; one finger or fully closed:
   ``slipped_closing``;
3. "shake": translate +-``shake_amplitude`` along the approach and y axes and rotate
   +-``shake_angle`` about y; "lift": gravity on along ``gravity_dir`` while the hand lifts
   ``lift_height`` against it and holds; both fingers no longer touching: ``dropped_shaking``
   (``dropped_lifting`` for lift);
4. an object faster than ``max_object_speed``, non-finite, or 2 m away (beyond a 0.4 s free fall), or fingers thrown past
   their joint limits: ``unstable``.
The contact test (both fingers within ``contact_distance`` of the object) replaces a
displacement threshold, because held objects creep in Bullet.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from fgcore.lazy import lazy
from fgcore.transforms import matrix_to_quat

from fgcore.sim.config import SimConfig
from fgcore.sim.hand import LEFT_FINGER, RIGHT_FINGER, hand_urdf, max_half_opening

bullet_client = lazy("pybullet_utils.bullet_client")
pybullet = lazy("pybullet")

REASONS = (
    "success",
    "invalid_pose",
    "initial_collision",
    "no_contact",
    "slipped_closing",
    "dropped_shaking",
    "dropped_lifting",
    "unstable",
)
"""Every verdict a trial can return (``TrialResult.reason``)."""


@dataclass(frozen=True)
class TrialResult:
    """The verdict of one grasp trial.

    success : the object is still held by both fingers at the end.
    reason : one of ``REASONS`` ("success" when ``success``).
    width : finger opening (m) after closing (nan if the trial stopped before closing).
    tip_margin : after closing, the distance (m) along the approach from the fingertips
        (``gripper.fingertip_z``) to the force-weighted mean contact of the finger whose contact lies closer to
        its tip (nan without contacts on both fingers).
    closing_motion : displacement (m) of the object's centre of mass during closing, in the
        object frame (ACRONYM's ``object_motion_during_closing_linear``; nan if not closed).
    shaking_motion : displacement (m) of the object relative to the hand from the end of
        closing to the end of the shake or lift (nan if not shaken).
    """

    success: bool
    reason: str
    width: float = float("nan")
    tip_margin: float = float("nan")
    closing_motion: float = float("nan")
    shaking_motion: float = float("nan")


@dataclass(frozen=True)
class ObjectSpec:
    """What a worker needs to build the object body (picklable).

    decomposition : path of the convex-parts OBJ (``fgcore.sim.decompose``).
    mass : kg. com : (3,) centre of mass, object frame (m).
    inertia : (3,) principal moments (kg m^2). inertia_quat : (4,) xyzw of the principal axes.
    """

    decomposition: str
    mass: float
    com: tuple[float, float, float]
    inertia: tuple[float, float, float]
    inertia_quat: tuple[float, float, float, float]


def _quat(R: np.ndarray) -> list[float]:
    """(3, 3) rotation -> [x, y, z, w] (pybullet order)."""
    return matrix_to_quat(R).tolist()


class GraspSimulator:
    """A headless pybullet world with one object and the hand; ``trial`` runs one grasp."""

    def __init__(self, obj: ObjectSpec, config: SimConfig, gravity_dir=(0.0, 0.0, -1.0)) -> None:
        self.cfg = config
        self.gravity_dir = np.asarray(gravity_dir, dtype=np.float64) / np.linalg.norm(gravity_dir)
        p = bullet_client.BulletClient(connection_mode=pybullet.DIRECT)
        self.p, self.pb = p, pybullet
        p.setPhysicsEngineParameter(
            fixedTimeStep=config.time_step,
            numSolverIterations=config.solver_iterations,
            deterministicOverlappingPairs=1,
        )
        if config.contact_erp > 0:
            p.setPhysicsEngineParameter(contactERP=config.contact_erp)
        self._col = p.createCollisionShape(pybullet.GEOM_MESH, fileName=obj.decomposition)
        # a token visual shape: without one pybullet triangulates every convex part into a
        # visual mesh at each body creation (~30 ms for 31 parts, 2 ms with it); physics unchanged
        self._vis = p.createVisualShape(pybullet.GEOM_SPHERE, radius=1e-3)
        self._spec = obj
        self._urdf = str(hand_urdf(config.friction, config.spinning_friction, config.gripper))
        self._max_half = max_half_opening(config.gripper)
        if config.collision_margin > 0:
            # the margin belongs to the (shared) collision shape: set it once, through a throwaway
            # body, so every trial's body is created from the shape in the same state (setting it
            # per body rebuilt the compound's AABB tree each time and widths changed with order)
            tmp = p.createMultiBody(baseMass=obj.mass, baseCollisionShapeIndex=self._col, baseVisualShapeIndex=self._vis)
            p.changeDynamics(tmp, -1, collisionMargin=config.collision_margin)
            p.removeBody(tmp)
        self._build()
        # Rebuild once now, so the first trial starts in the same world as every later one: built
        # here the object is created before the hand, rebuilt after it, and Bullet's results
        # depend on that order (a trial's width changed by 0.4 mm, measured 22 Dec 2026), which
        # made a verdict depend on whether its trial was the first of its worker
        self._stepped = True
        self._fresh()

    def _build(self, hand: bool = True) -> None:
        """Create the object body, the hand parked at z = 10 m (``hand``: load it, else reset the
        existing one), its hold and gear constraints."""
        p, pybullet, obj, config = self.p, self.pb, self._spec, self.cfg
        p.setGravity(0, 0, 0)
        self.obj = p.createMultiBody(
            baseMass=obj.mass,
            baseCollisionShapeIndex=self._col,
            baseVisualShapeIndex=self._vis,
            baseInertialFramePosition=list(obj.com),
            baseInertialFrameOrientation=list(obj.inertia_quat),
        )
        p.changeDynamics(
            self.obj, -1, lateralFriction=config.friction, spinningFriction=config.spinning_friction,
            localInertiaDiagonal=list(obj.inertia), linearDamping=0.0, angularDamping=0.0,
        )
        if config.contact_stiffness > 0:
            p.changeDynamics(self.obj, -1, contactStiffness=config.contact_stiffness, contactDamping=config.contact_damping)
        if hand:
            self.hand = p.loadURDF(self._urdf, useFixedBase=False, flags=pybullet.URDF_USE_INERTIA_FROM_FILE)
            for link in (-1, LEFT_FINGER, RIGHT_FINGER):
                p.changeDynamics(self.hand, link, lateralFriction=config.friction,
                                 spinningFriction=config.spinning_friction, linearDamping=0.0, angularDamping=0.0)
        # park the hand far away so the fresh world has no contacts
        p.resetBasePositionAndOrientation(self.hand, [0, 0, 10.0], [0, 0, 0, 1])
        p.resetBaseVelocity(self.hand, [0, 0, 0], [0, 0, 0])
        for j in (LEFT_FINGER, RIGHT_FINGER):
            p.resetJointState(self.hand, j, 0.0, 0.0)
        self.hold = p.createConstraint(self.hand, -1, -1, -1, pybullet.JOINT_FIXED, [0, 0, 0], [0, 0, 0], [0, 0, 10.0])
        p.changeConstraint(self.hold, maxForce=2000.0)
        self.gear = p.createConstraint(self.hand, LEFT_FINGER, self.hand, RIGHT_FINGER, pybullet.JOINT_GEAR,
                                       [1, 0, 0], [0, 0, 0], [0, 0, 0])
        p.changeConstraint(self.gear, gearRatio=-1, erp=0.2, maxForce=200.0)
        for j in (LEFT_FINGER, RIGHT_FINGER):
            p.setJointMotorControl2(self.hand, j, pybullet.VELOCITY_CONTROL, targetVelocity=0.0, force=0.0)
        self._stepped = False

    def _fresh(self) -> None:
        """Rebuild the bodies if a trial has stepped the world since they were built.

        ``saveState`` / ``restoreState`` is not enough: with a compound (convex-decomposed) object
        Bullet keeps contact caches and constraint impulses across a restore, so verdicts depended
        on the trials run before (measured: 11 of 200 mug trials changed when run in reverse order;
        bullet3 issue 4387). The object body (its collision shape reused) and both constraints are
        recreated and the hand is reset: 0 of 200 changed, and the verdicts equal those of a new
        simulator per trial; ~2 ms a trial (15 -> 17 ms on the mug)."""
        if not self._stepped:
            return
        p = self.p
        for c in (self.hold, self.gear):
            p.removeConstraint(c)
        p.removeBody(self.obj)
        self._build(hand=False)

    # -- helpers ---------------------------------------------------------------------------
    def _set_hand(self, T: np.ndarray, reset: bool = False) -> None:
        pos, quat = T[:3, 3].tolist(), _quat(T[:3, :3])
        if reset:
            self.p.resetBasePositionAndOrientation(self.hand, pos, quat)
        self.p.changeConstraint(self.hold, pos, quat, maxForce=2000.0)

    def _opening(self) -> float:
        s = self.p.getJointStates(self.hand, [LEFT_FINGER, RIGHT_FINGER])
        return float(s[0][0] + s[1][0])

    def _touching(self, link: int) -> bool:
        return len(self.p.getClosestPoints(self.hand, self.obj, self.cfg.contact_distance, linkIndexA=link)) > 0

    def _tip_margin(self) -> float:
        """Fingertip distance of the shallower finger's mean contact (m); nan without contacts."""
        pos, quat = self.p.getBasePositionAndOrientation(self.hand)
        ipos, iquat = self.p.invertTransform(pos, quat)
        zs = []
        for link in (LEFT_FINGER, RIGHT_FINGER):
            pts = self.p.getContactPoints(self.hand, self.obj, linkIndexA=link)
            if not pts:
                return float("nan")
            f = np.array([max(c[9], 1e-9) for c in pts])
            z = np.array([self.p.multiplyTransforms(ipos, iquat, c[5], [0, 0, 0, 1])[0][2] for c in pts])
            zs.append(float(np.sum(f * z) / np.sum(f)))
        return self.cfg.gripper.fingertip_z - max(zs)

    def _unstable(self) -> bool:
        pos, _ = self.p.getBasePositionAndOrientation(self.obj)
        lin, _ = self.p.getBaseVelocity(self.obj)
        pos, lin = np.asarray(pos), np.asarray(lin)
        opening = self._opening()
        if not np.isfinite(opening) or not -0.005 <= opening <= 2 * self._max_half + 0.005:
            return True  # the fingers were thrown past their limits: the solver blew up
        return (not np.isfinite(pos).all()) or (not np.isfinite(lin).all()) or np.linalg.norm(lin) > self.cfg.max_object_speed or np.linalg.norm(pos) > 2.0

    def _step(self, n: int) -> None:
        self._stepped = True
        for _ in range(n):
            self.p.stepSimulation()

    # -- the trial -------------------------------------------------------------------------
    def penetration(self, T_obj_gripper: np.ndarray, half_opening: float | None = None) -> float:
        """Deepest penetration (m, >= 0) of the hand at the given pose and half opening (default: open), in a
        fresh world (rebuilt if a trial has run since; a pure geometry query steps nothing)."""
        half_opening = self._max_half if half_opening is None else half_opening
        self._fresh()
        self._set_hand(np.asarray(T_obj_gripper, dtype=np.float64), reset=True)
        for j in (LEFT_FINGER, RIGHT_FINGER):
            self.p.resetJointState(self.hand, j, half_opening)
        pts = self.p.getClosestPoints(self.hand, self.obj, 0.0)
        return max([0.0] + [-c[8] for c in pts])

    def start_opening(self, width: float | None) -> float:
        """Half opening (m) a trial starts at for a given width (None or nan: fully open)."""
        if width is None or not np.isfinite(width):
            return self._max_half
        return min(self._max_half, 0.5 * float(width) + 0.5 * self.cfg.pre_open_margin)

    def start_penetration(self, T_obj_gripper: np.ndarray, width: float | None = None) -> float:
        """Penetration (m) of the hand at a trial's start pose and opening (see ``trial``)."""
        return self.penetration(np.asarray(T_obj_gripper, dtype=np.float64), self.start_opening(width))

    def trial(self, T_obj_gripper: np.ndarray, width: float | None = None) -> TrialResult:
        """Run one grasp trial from ``T_obj_gripper`` (4, 4), starting at opening ``width`` (or open)."""
        cfg, p = self.cfg, self.p
        T0 = np.asarray(T_obj_gripper, dtype=np.float64)
        q0 = self.start_opening(width)
        if self.penetration(T0, q0) > cfg.penetration_tolerance:
            return TrialResult(False, "initial_collision")
        p.setGravity(0, 0, 0)
        force = cfg.finger_force if cfg.finger_force is not None else cfg.gripper.force
        for j in (LEFT_FINGER, RIGHT_FINGER):
            p.setJointMotorControl2(self.hand, j, self.pb.VELOCITY_CONTROL, targetVelocity=-cfg.finger_speed, force=force)
        done = 0
        while done < cfg.close_steps:
            self._step(6)
            done += 6
            s = p.getJointStates(self.hand, [LEFT_FINGER, RIGHT_FINGER])
            if done >= 12 and abs(s[0][1]) < 2e-3 and abs(s[1][1]) < 2e-3:
                break
            if self._unstable():
                return TrialResult(False, "unstable")
        if self._unstable():
            return TrialResult(False, "unstable")
        width_closed = self._opening()
        moved = float(np.linalg.norm(np.asarray(p.getBasePositionAndOrientation(self.obj)[0]) - np.asarray(self._spec.com)))
        rel0 = self._object_in_hand()
        left, right = self._touching(LEFT_FINGER), self._touching(RIGHT_FINGER)
        if not left and not right:
            return TrialResult(False, "no_contact", width_closed, closing_motion=moved)
        if not (left and right) or width_closed < cfg.min_closed_width:
            return TrialResult(False, "slipped_closing", width_closed, closing_motion=moved)
        margin = self._tip_margin()
        if cfg.min_tip_margin > 0 and not margin >= cfg.min_tip_margin:
            return TrialResult(False, "slipped_closing", width_closed, margin, moved)
        fail = self._shake(T0) if cfg.protocol == "shake" else self._lift(T0)
        shaken = float(np.linalg.norm(self._object_in_hand() - rel0))
        if fail is not None:
            return TrialResult(False, fail, width_closed, margin, moved, shaken)
        if self._touching(LEFT_FINGER) and self._touching(RIGHT_FINGER) and self._opening() >= cfg.min_closed_width:
            return TrialResult(True, "success", width_closed, margin, moved, shaken)
        return TrialResult(False, "dropped_shaking" if cfg.protocol == "shake" else "dropped_lifting", width_closed, margin, moved, shaken)

    def _object_in_hand(self) -> np.ndarray:
        """(3,) the object's centre of mass in the hand frame (m)."""
        hpos, hquat = self.p.getBasePositionAndOrientation(self.hand)
        opos, _ = self.p.getBasePositionAndOrientation(self.obj)
        ipos, iquat = self.p.invertTransform(hpos, hquat)
        return np.asarray(self.p.multiplyTransforms(ipos, iquat, opos, [0, 0, 0, 1])[0])

    def _shake_offsets(self) -> list[tuple[list[float], list[float]]]:
        """The shake trajectory as (position, xyzw quaternion) offsets in the gripper frame, per step."""
        cfg, out = self.cfg, []
        n = cfg.shake_steps
        for k in range(n):
            phase = 2.0 * np.pi * cfg.shake_cycles * (k + 1) / n
            quat = Rotation.from_rotvec([0.0, cfg.shake_angle * np.sin(2 * phase), 0.0]).as_quat().tolist()
            out.append(([0.0, cfg.shake_amplitude * np.sin(2 * phase), cfg.shake_amplitude * np.sin(phase)], quat))
        return out

    def _shake(self, T0: np.ndarray) -> str | None:
        if not hasattr(self, "_offsets"):
            self._offsets = self._shake_offsets()
        p = self.p
        pos0, quat0 = T0[:3, 3].tolist(), _quat(T0[:3, :3])
        for k, (dp, dq) in enumerate(self._offsets):
            pos, quat = p.multiplyTransforms(pos0, quat0, dp, dq)
            p.changeConstraint(self.hold, pos, quat, maxForce=2000.0)
            p.stepSimulation()
            if k % 8 == 7:
                if self._unstable():
                    return "unstable"
                if self._let_go():
                    return "dropped_shaking"
        return None

    def _let_go(self) -> bool:
        """The fingers are shut (opening < ``min_closed_width``) and neither touches the object:
        the final test can no longer pass, so the shake or lift stops early (same verdict)."""
        return self._opening() < self.cfg.min_closed_width and not (
            self._touching(LEFT_FINGER) or self._touching(RIGHT_FINGER))

    def _lift(self, T0: np.ndarray) -> str | None:
        cfg = self.cfg
        g = cfg.gravity * self.gravity_dir
        self.p.setGravity(*g.tolist())
        n = cfg.lift_steps
        for k in range(n):
            frac = min(1.0, 2.0 * (k + 1) / max(n, 1))
            T = T0.copy()
            T[:3, 3] -= frac * cfg.lift_height * self.gravity_dir
            self._set_hand(T)
            self.p.stepSimulation()
            if k % 8 == 7:
                if self._unstable():
                    return "unstable"
                if self._let_go():
                    return "dropped_lifting"
        return None

    def close(self) -> None:
        """Disconnect the pybullet client."""
        try:
            self.p.disconnect()
        except Exception:
            pass
