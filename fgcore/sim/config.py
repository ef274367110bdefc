"""The simulator's one documented parameter set (``SimConfig``).

The same values are used for every object (calibration, source labelling, filtering and
evaluation). They were chosen by the calibration against ACRONYM's FleX labels in docs/sim.md.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from fgcore import gripper
from fgcore.config import check
from fgcore.gripper import GripperSpec

DECOMPOSITION_EFFORTS = ("standard", "fast", "vhacd")
"""The names of ``SimConfig.decomposition_effort`` (``fgcore.sim.decompose.EFFORTS`` defines them)."""


@dataclass(frozen=True)
class SimConfig:
    """Physics and protocol settings of one grasp trial (pybullet, free-floating Franka hand)."""

    protocol: str = "shake"
    """"shake": ACRONYM-like, gravity off, close then shake; "lift": close, then gravity on
    along -z of the object frame while the hand lifts and holds."""
    time_step: float = 1.0 / 240.0
    """Physics time step (s)."""
    solver_iterations: int = 20
    """Bullet constraint-solver iterations per step (20 agreed with FleX better than 50, see
    docs/sim.md, and is faster)."""
    density: float = 150.0
    """Object density (kg/m^3) used for mass = volume * density (ACRONYM's value)."""
    min_mass: float = 0.05
    """Lower bound on object mass (kg); ACRONYM's tiny masses are unstable in Bullet."""
    friction: float = 1.0
    """Lateral (Coulomb) friction of object and fingers."""
    spinning_friction: float = 0.1
    """Torsional friction at the contacts (pybullet ``spinningFriction``)."""
    finger_force: float | None = None
    """Maximum force of each finger motor (N); None: the gripper's ``force`` (the Franka hand's
    continuous force is 70 N)."""
    finger_speed: float = 0.2
    """Maximum closing speed of each finger (m/s)."""
    close_steps: int = 60
    """Maximum steps of the closing phase (stops early once the fingers have settled)."""
    penetration_tolerance: float = 0.007
    """A start pose whose hand penetrates the object by more than this (m) is "initial_collision".
    Measured against the parts grown by ``collision_margin``: 7 mm with the 6 mm margin is about
    1 mm into the parts themselves (2 mm before the margin)."""
    shake_steps: int = 48
    """Steps of the shaking phase (``protocol: shake``). 48 (0.2 s, with ``shake_cycles`` 1: the
    same frequencies as 96 steps and 2 cycles) agreed with FleX as well on the 31 tuning objects
    (kappa 0.30 vs 0.32, 9,300 grasps, docs/sim.md) at 1.5x the speed."""
    shake_amplitude: float = 0.01
    """Peak translation of the shake along the approach axis and the gripper y axis (m)."""
    shake_angle: float = 0.2
    """Peak rotation of the shake about the gripper y axis (rad)."""
    shake_cycles: float = 1.0
    """Oscillation periods (of the approach-axis motion) during the shake phase."""
    lift_height: float = 0.1
    """How far the hand lifts along +z of the object frame (``protocol: lift``) (m)."""
    lift_steps: int = 96
    """Steps of the lift-and-hold phase (``protocol: lift``)."""
    gravity: float = 9.81
    """Gravity magnitude during the lift phase (m/s^2)."""
    contact_distance: float = 0.003
    """A finger counts as touching the object when their distance is below this (m)."""
    min_tip_margin: float = 0.0
    """A closed grasp whose contact (on either finger) lies closer than this to the fingertip
    edge (m, along the approach) counts as "slipped_closing"; 0 disables the test."""
    min_closed_width: float = 0.0005
    """Finger opening below which the gripper counts as fully closed (nothing held) (m). 0.5 mm:
    ShapeNet rims are 1-2 mm thick, and at 2 mm 46 of 100 grasps of one ACRONYM bowl (which FleX
    holds 99 times in 100) were called "slipped_closing" (tuning-set bowl agreement 0.772 -> 0.813)."""
    max_object_speed: float = 5.0
    """Object speed above which the simulation counts as "unstable" (m/s)."""
    pre_open_margin: float = 0.01
    """With given widths, the fingers start this much wider than the width (m), capped at the gripper's stroke."""
    decomposition_threshold: float = 0.05
    """CoACD concavity threshold of the object's convex decomposition."""
    max_convex_hulls: int = 32
    """Upper bound on convex parts per object (CoACD ``max_convex_hull``)."""
    decomposition_faces: int = 0
    """The mesh is decimated to at most this many faces before CoACD (``fgcore.sim.decompose.decimated``;
    0 = decompose it as it is). Transfer's filter sets it for the completed meshes (``transfer.filter_decomposition_faces``)."""
    decomposition_effort: str = "standard"
    """The decomposition: CoACD's ``standard`` or ``fast`` search, or pybullet's ``vhacd`` (faster,
    coarser; ``fgcore.sim.decompose.EFFORTS``)."""
    collision_margin: float = 0.006
    """Bullet collision margin of the object's convex parts (m): contacts act on the parts grown
    by about it; 0 keeps Bullet's default (about 1 mm for these meshes). 6 mm: FleX drops grasps
    whose open fingers start close to the object (success 0.35 under 1 mm of clearance, 0.96 over
    2 cm, on the tuning objects, benchmarks/results/sim_clearance.json) far more than Bullet did; with the object grown, such grasps start
    in contact and are pushed while closing, as in FleX (tuning kappa 0.30 -> 0.34, docs/sim.md)."""
    contact_stiffness: float = 0.0
    """Soft contact of the object (pybullet ``contactStiffness``, N/m; 0: Bullet's rigid contact)."""
    contact_damping: float = 0.0
    """Damping of the soft contact (pybullet ``contactDamping``; used with ``contact_stiffness``)."""
    contact_erp: float = 0.0
    """Error reduction of contacts (pybullet ``contactERP``: the share of a penetration removed
    per step, as velocity for these multibodies); 0 keeps Bullet's default."""
    hull_tolerance: float = 0.0005
    """Each convex part is reduced to a subset of its vertices whose hull is within this distance
    (m) of the part (``fgcore.sim.decompose.simplify_hull``; 0 keeps every vertex). 0.5 mm: a mug's
    5,787 part vertices -> 548, 24 -> 13.5 ms a trial, same agreement with FleX (docs/sim.md)."""
    gripper: GripperSpec = field(default_factory=gripper.active, metadata={"section": "gripper"})
    """The hand (params.yaml's top-level ``gripper``, not a key of ``sim``): the process's active
    gripper when the config is made, carried with every trial batch to the workers."""

    def validate(self) -> None:
        check(self.protocol in ("shake", "lift"), "protocol", "must be 'shake' or 'lift'")
        check(0.0 < self.time_step <= 0.02, "time_step", "must be in (0, 0.02] s")
        check(self.solver_iterations >= 1, "solver_iterations", "must be >= 1")
        check(self.density > 0, "density", "must be > 0")
        check(self.min_mass > 0, "min_mass", "must be > 0")
        check(self.friction >= 0, "friction", "must be >= 0")
        check(self.spinning_friction >= 0, "spinning_friction", "must be >= 0")
        check(self.finger_force is None or self.finger_force > 0, "finger_force", "must be > 0 (or null: the gripper's)")
        check(self.finger_speed > 0, "finger_speed", "must be > 0")
        check(self.close_steps >= 1, "close_steps", "must be >= 1")
        check(self.shake_steps >= 0, "shake_steps", "must be >= 0")
        check(self.lift_steps >= 0, "lift_steps", "must be >= 0")
        check(self.penetration_tolerance >= 0, "penetration_tolerance", "must be >= 0")
        check(self.min_tip_margin >= 0, "min_tip_margin", "must be >= 0")
        check(self.contact_distance >= 0, "contact_distance", "must be >= 0")
        check(0 < self.decomposition_threshold < 1, "decomposition_threshold", "must be in (0, 1)")
        check(self.max_convex_hulls >= 1, "max_convex_hulls", "must be >= 1")
        check(self.decomposition_faces == 0 or self.decomposition_faces >= 100, "decomposition_faces", "must be 0 (off) or >= 100")
        check(self.decomposition_effort in DECOMPOSITION_EFFORTS, "decomposition_effort", f"must be one of {', '.join(DECOMPOSITION_EFFORTS)}")
        check(0 <= self.hull_tolerance <= 0.005, "hull_tolerance", "must be in [0, 0.005] m")
        check(0 <= self.collision_margin <= 0.02, "collision_margin", "must be in [0, 0.02] m")
