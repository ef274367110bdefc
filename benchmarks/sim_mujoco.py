"""Probe: ACRONYM's grasp protocol in MuJoCo instead of pybullet, against FleX's labels (issue 13).

Measurement only (no stage uses it). Some forty single changes to the pybullet trial moved kappa
with FleX between 0.2 and 0.35 (docs/sim.md); this asks whether another rigid-body engine, with
soft, convex-hull contacts and an implicit solver, agrees better with the same hand, the same
object parts (the calibration's CoACD decomposition, cached) and the same protocol:

1. the hand (the Franka collision meshes of pybullet_data, in the ACRONYM frame as in
   ``fgcore.sim.hand``) welded to a mocap body at ``T_obj_gripper``, fingers fully open; a start
   pose whose hand lies deeper than ``start_depth`` inside a part is ``initial_collision``;
2. gravity off, each finger pushed closed by ``finger_force`` against a joint damping of
   ``finger_force / finger_speed`` (free, it closes at ``finger_speed``; stalled, it squeezes
   with ``finger_force``: pybullet's force-limited velocity motor at its two ends, and stable
   under MuJoCo's implicit damping, which a clipped velocity servo is not), the two coupled by
   a joint equality; neither finger within ``contact_distance``: ``no_contact``;
   one, or fully closed: ``slipped_closing`` (with a ``margin``, "within" counts from the grown
   parts: ``contact_distance + margin`` from the parts);
3. the same shake as the pybullet trial (``SimConfig.shake_*``, over ``shake_time`` s); success:
   both fingers still within ``contact_distance`` of the object.

``python -m benchmarks.sim_mujoco --split tune --n-per-object 100 --seed 1 --set margin=0.006``
(the calibration's tuning subset; ``--set`` takes the keys of ``MjSettings``) writes the same
agreement figures as ``fgcore.sim.calibrate`` to ``--out``; ``--pybullet`` also runs the shipped
pybullet trial on the same grasps and reports how the two engines agree with each other.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import multiprocessing as mp
import time
from dataclasses import dataclass

import mujoco
import numpy as np
import yaml
from scipy.spatial.transform import Rotation

from fgcore.acronym import load_acronym_mesh, read_acronym
from fgcore.artifacts import write_json
from fgcore.sim import calibrate as cal
from fgcore.sim.config import SimConfig
from fgcore.sim.decompose import load_parts
from fgcore.sim.hand import franka_mesh_dir
from fgcore.sim.runner import SerialRunner, object_spec, run_trials


@dataclass(frozen=True)
class MjSettings:
    """The probe's physics and protocol (MuJoCo units: m, s, N)."""

    timestep: float = 0.002
    friction: float = 1.0
    """Sliding friction of every contact (MuJoCo takes the max of the two geoms')."""
    torsional: float = 0.005
    """Torsional friction (m; used with condim >= 4)."""
    condim: int = 4
    cone: str = "elliptic"
    impratio: float = 1.0
    solref: tuple[float, float] = (0.004, 1.0)
    """Contact stiffness (time constant, damping ratio)."""
    solimp: tuple[float, float, float] = (0.95, 0.99, 0.001)
    margin: float = 0.0
    """Contact margin of the object's parts (m): contacts act on the parts grown by it."""
    start_depth: float = 0.001
    """A start whose hand lies deeper than this inside the (ungrown) parts is initial_collision (m)."""
    finger_speed: float = 0.2
    finger_force: float = 70.0
    close_time: float = 0.3
    shake_time: float = 0.2
    contact_distance: float = 0.003
    min_closed_width: float = 0.0005
    hand_mass: float = 0.81
    weld_solref: tuple[float, float] = (0.004, 1.0)


_Q = math.sqrt(0.5)


def _floats(a) -> str:
    return " ".join(f"{x:.7g}" for x in np.ravel(a))


def model_xml(parts: list[tuple[np.ndarray, np.ndarray]], mass: float, com, inertia, inertia_quat_xyzw, s: MjSettings) -> str:
    """MJCF of the hand (ACRONYM frame: fingers along x, approach +z) and one object of convex
    ``parts`` (vertices in the object frame, m) with the given mass properties."""
    qx, qy, qz, qw = inertia_quat_xyzw
    meshes = "\n".join(f'<mesh name="p{i}" vertex="{_floats(v)}"/>' for i, (v, _) in enumerate(parts))
    geoms = "\n".join(
        f'<geom name="obj{i}" type="mesh" mesh="p{i}" margin="{s.margin}" gap="0"/>' for i in range(len(parts)))
    return f"""<mujoco model="funcgrasp_probe">
  <compiler angle="radian" meshdir="{franka_mesh_dir().as_posix()}"/>
  <option timestep="{s.timestep}" gravity="0 0 0" integrator="implicitfast" cone="{s.cone}" impratio="{s.impratio}"/>
  <default>
    <geom condim="{s.condim}" friction="{s.friction} {s.torsional} 0.0001" solref="{_floats(s.solref)}" solimp="{_floats(s.solimp)}"/>
  </default>
  <asset>
    <mesh name="hand" file="collision/hand.obj"/>
    <mesh name="finger" file="collision/finger.obj"/>
    {meshes}
  </asset>
  <worldbody>
    <body name="target" mocap="true" pos="0 0 10"/>
    <body name="hand" pos="0 0 10">
      <freejoint name="hand"/>
      <inertial pos="0 0 0" mass="{s.hand_mass}" diaginertia="0.0025 0.0025 0.0017"/>
      <geom name="palm" type="mesh" mesh="hand" quat="{_Q} 0 0 {_Q}"/>
      <body name="left" pos="0 0 0.0584">
        <joint name="left" type="slide" axis="-1 0 0" range="0 0.04" limited="true" damping="{s.finger_force / s.finger_speed}"/>
        <inertial pos="-0.01 0 0.02" mass="0.1" diaginertia="2e-5 2e-5 1e-5"/>
        <geom name="left" type="mesh" mesh="finger" quat="{_Q} 0 0 {_Q}"/>
      </body>
      <body name="right" pos="0 0 0.0584">
        <joint name="right" type="slide" axis="1 0 0" range="0 0.04" limited="true" damping="{s.finger_force / s.finger_speed}"/>
        <inertial pos="0.01 0 0.02" mass="0.1" diaginertia="2e-5 2e-5 1e-5"/>
        <geom name="right" type="mesh" mesh="finger" quat="{_Q} 0 0 -{_Q}"/>
      </body>
    </body>
    <body name="obj" pos="0 0 0">
      <freejoint name="obj"/>
      <inertial pos="{_floats(com)}" quat="{qw} {qx} {qy} {qz}" mass="{mass}" diaginertia="{_floats(inertia)}"/>
      {geoms}
    </body>
  </worldbody>
  <contact>
    <exclude body1="left" body2="right"/>
    <exclude body1="hand" body2="left"/>
    <exclude body1="hand" body2="right"/>
  </contact>
  <equality>
    <weld body1="target" body2="hand" solref="{_floats(s.weld_solref)}"/>
    <joint joint1="left" joint2="right" polycoef="0 1 0 0 0"/>
  </equality>
  <actuator>
    <motor name="left" joint="left"/>
    <motor name="right" joint="right"/>
  </actuator>
</mujoco>"""


class MjGrasp:
    """One compiled MuJoCo world (hand + object); ``trial`` runs one grasp from a reset state."""

    def __init__(self, parts, mass, com, inertia, inertia_quat, s: MjSettings, shake: SimConfig) -> None:
        self.s = s
        self.m = mujoco.MjModel.from_xml_string(model_xml(parts, mass, com, inertia, inertia_quat, s))
        self.d = mujoco.MjData(self.m)
        g = lambda n: mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_GEOM, n)  # noqa: E731
        self.fingers = [g("left"), g("right")]
        self.hand_geoms = [g("palm")] + self.fingers
        self.obj_geoms = [g(f"obj{i}") for i in range(len(parts))]
        joint = {n: mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in ("hand", "obj", "left", "right")}
        self.qh, self.qo, self.ql, self.qr = (int(self.m.jnt_qposadr[joint[n]]) for n in ("hand", "obj", "left", "right"))
        self.do, self.dl, self.dr = (int(self.m.jnt_dofadr[joint[n]]) for n in ("obj", "left", "right"))
        n = max(1, round(s.shake_time / s.timestep))
        self.shake = []
        for k in range(n):  # the pybullet trial's shake (fgcore.sim.world._shake_offsets), per step
            ph = 2.0 * np.pi * shake.shake_cycles * (k + 1) / n
            R = Rotation.from_rotvec([0.0, shake.shake_angle * np.sin(2 * ph), 0.0]).as_matrix()
            self.shake.append((np.array([0.0, shake.shake_amplitude * np.sin(2 * ph), shake.shake_amplitude * np.sin(ph)]), R))
        self._ft = np.zeros(6)

    def _dist(self, a: int, others: list[int], cap: float) -> float:
        return min(mujoco.mj_geomDistance(self.m, self.d, a, b, cap, self._ft) for b in others)

    def _touching(self, finger: int) -> bool:
        return self._dist(finger, self.obj_geoms, 0.02) < self.s.contact_distance + self.s.margin

    def _set_target(self, T: np.ndarray) -> None:
        self.d.mocap_pos[0] = T[:3, 3]
        self.d.mocap_quat[0] = Rotation.from_matrix(T[:3, :3]).as_quat(scalar_first=True)

    def trial(self, T: np.ndarray) -> str:
        """The verdict (a ``fgcore.sim.world.REASONS`` name) of a grasp at ``T`` (4, 4), hand in the object frame."""
        m, d, s = self.m, self.d, self.s
        mujoco.mj_resetData(m, d)
        q = Rotation.from_matrix(T[:3, :3]).as_quat(scalar_first=True)
        d.qpos[self.qh:self.qh + 3], d.qpos[self.qh + 3:self.qh + 7] = T[:3, 3], q
        d.qpos[self.ql] = d.qpos[self.qr] = 0.04
        self._set_target(T)
        mujoco.mj_forward(m, d)
        if min(self._dist(h, self.obj_geoms, 0.01) for h in self.hand_geoms) < -s.start_depth:
            return "initial_collision"
        d.ctrl[:] = -s.finger_force
        steps = max(1, round(s.close_time / s.timestep))
        for k in range(steps):
            mujoco.mj_step(m, d)
            if k >= 10 and k % 5 == 0 and abs(d.qvel[self.dl]) < 2e-3 and abs(d.qvel[self.dr]) < 2e-3:
                break
        if not np.isfinite(d.qpos).all():
            return "unstable"
        left, right = self._touching(self.fingers[0]), self._touching(self.fingers[1])
        opening = d.qpos[self.ql] + d.qpos[self.qr]
        if not (left or right):
            return "no_contact"
        if not (left and right) or opening < s.min_closed_width:
            return "slipped_closing"
        T0 = T.copy()
        for dp, R in self.shake:
            Tk = T0.copy()
            Tk[:3, :3] = T0[:3, :3] @ R
            Tk[:3, 3] = T0[:3, 3] + T0[:3, :3] @ dp
            self._set_target(Tk)
            mujoco.mj_step(m, d)
        if not np.isfinite(d.qpos).all() or np.linalg.norm(d.qvel[self.do:self.do + 3]) > 5.0:
            return "unstable"
        opening = d.qpos[self.ql] + d.qpos[self.qr]
        ok = self._touching(self.fingers[0]) and self._touching(self.fingers[1]) and opening >= s.min_closed_width
        return "success" if ok else "dropped_shaking"


def _object_job(job) -> dict:
    path, category, n, seed, s, pybullet = job
    g = read_acronym(path)
    mesh = load_acronym_mesh(path)
    cfg = SimConfig()
    spec = object_spec(mesh, cfg)
    parts = load_parts(spec.decomposition)
    world = MjGrasp(parts, spec.mass, spec.com, spec.inertia, spec.inertia_quat, s, cfg)
    idx = np.arange(len(g.transforms))
    if n is not None and n < len(idx):
        idx = np.sort(np.random.default_rng(seed).choice(idx, size=n, replace=False))
    t0 = time.perf_counter()
    reasons = [world.trial(np.asarray(g.transforms[i], dtype=np.float64)) for i in idx]
    dt = time.perf_counter() - t0
    pb = [r.reason for r in run_trials(mesh, g.transforms[idx], None, cfg, SerialRunner(), progress=False)] if pybullet else None
    return {"path": str(path), "category": category, "sim": [r == "success" for r in reasons],
            "flex": np.asarray(g.success[idx], bool).tolist(), "reasons": reasons, "pybullet": pb, "seconds": dt}


def engines(rows: list[dict], seed: int = 0) -> dict:
    """How the two engines agree with each other and with FleX, pooled over ``rows`` (``_object_job``
    results run with ``pybullet``): MuJoCo against pybullet (accuracy, kappa), the share of grasps
    on which they give the same verdict, FleX's agreement with that shared verdict, and where they
    differ, how often pybullet is the one that matches FleX."""
    mj = [np.array(r["sim"]) for r in rows]
    pb = [np.array([x == "success" for x in r["pybullet"]]) for r in rows]
    fl = np.concatenate([np.array(r["flex"]) for r in rows])
    out = cal.pooled(list(zip(mj, pb)), seed)
    m, p = np.concatenate(mj), np.concatenate(pb)
    same = m == p
    out.update(
        same_verdict=float(same.mean()),
        flex_accuracy_where_same=float((p[same] == fl[same]).mean()) if same.any() else float("nan"),
        pybullet_right_where_different=float((p[~same] == fl[~same]).mean()) if (~same).any() else float("nan"),
        pybullet_vs_flex=cal.agreement(p, fl),
    )
    return out


def run(objects, n: int | None, seed: int, s: MjSettings, processes: int = 2, pybullet: bool = False, verdicts: bool = False) -> dict:
    """Agreement of the probe with FleX over ``objects`` (``fgcore.sim.calibrate`` objects);
    ``pybullet``: also run the shipped pybullet trial on the same grasps and compare the engines;
    ``verdicts``: keep every grasp's verdict(s) in the report."""
    jobs = [(o.path, o.category, n, seed, s, pybullet) for o in objects]
    with mp.get_context("spawn").Pool(processes) as pool:
        rows = pool.map(_object_job, jobs, chunksize=1)
    groups, per = {}, {}
    for o, r in zip(objects, rows):
        sim, ref = np.array(r["sim"]), np.array(r["flex"])
        groups.setdefault(o.category, []).append((sim, ref))
        a = cal.agreement(sim, ref)
        a["reasons"] = {k: r["reasons"].count(k) for k in sorted(set(r["reasons"]))}
        if verdicts:  # per grasp, in the order of the seeded subset (as calibrate --dump)
            a["verdicts"] = r["reasons"]
        per[o.name] = a
    secs = sum(r["seconds"] for r in rows)
    overall = cal.pooled([x for g in groups.values() for x in g], seed)
    overall["trials_per_cpu_second"] = overall["n"] / secs
    rep = {"settings": dataclasses.asdict(s), "n_per_object": n, "subset_seed": seed, "objects": per,
           "categories": {c: cal.pooled(g, seed) for c, g in sorted(groups.items())}, "overall": overall}
    if pybullet:
        by_cat = {}
        for o, r in zip(objects, rows):
            per[o.name]["pybullet_reasons"] = {k: r["pybullet"].count(k) for k in sorted(set(r["pybullet"]))}
            if verdicts:
                per[o.name]["pybullet_verdicts"] = r["pybullet"]
            by_cat.setdefault(o.category, []).append(r)
        rep["engines"] = {c: engines(rs, seed) for c, rs in sorted(by_cat.items())}
        rep["engines"]["overall"] = engines(rows, seed)
    return rep


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--split", default="tune")
    ap.add_argument("--n-per-object", type=int, default=100)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--only", nargs="*")
    ap.add_argument("--processes", type=int, default=2)
    ap.add_argument("--pybullet", action="store_true", help="also run the shipped pybullet trial on the same grasps and compare the engines")
    ap.add_argument("--verdicts", action="store_true", help="keep every grasp's verdict in --out (large)")
    ap.add_argument("--set", nargs="*", default=[], help="MjSettings overrides key=value (YAML values)")
    ap.add_argument("--out", default="benchmarks/results/sim_mujoco.json")
    a = ap.parse_args(argv)
    over = {k: yaml.safe_load(v) for k, v in (x.split("=", 1) for x in a.set)}
    over = {k: tuple(v) if isinstance(v, list) else v for k, v in over.items()}
    s = MjSettings(**over)
    objects = cal.select(cal.find_objects(), cal.load_split(), a.split)
    if a.only:
        objects = [o for o in objects if any(o.name.startswith(p) for p in a.only)]
    t0 = time.perf_counter()
    rep = run(objects, a.n_per_object, a.seed, s, a.processes, a.pybullet, a.verdicts)
    rep.update(split=a.split, overrides=a.set, wall_s=time.perf_counter() - t0, trials_per_second=rep["overall"]["n"] / (time.perf_counter() - t0))
    write_json(rep, a.out)
    for c, r in list(rep["categories"].items()) + [("overall", rep["overall"])]:
        print(f"{c:8s} n {r['n']:6d} acc {r['accuracy']:.3f} kappa {r['kappa']:.3f} [{r['kappa_ci95'][0]:.2f},{r['kappa_ci95'][1]:.2f}] "
              f"prec {r['precision']:.3f} rec {r['recall']:.3f} flex {r['flex_success_rate']:.3f} sim {r['sim_success_rate']:.3f}")
    for c, r in rep.get("engines", {}).items():
        print(f"engines {c:8s} MuJoCo vs pybullet acc {r['accuracy']:.3f} kappa {r['kappa']:.2f} [{r['kappa_ci95'][0]:.2f},{r['kappa_ci95'][1]:.2f}]; "
              f"same verdict {r['same_verdict']:.2f}, FleX agrees with it {r['flex_accuracy_where_same']:.3f}; "
              f"pybullet vs FleX {r['pybullet_vs_flex']['accuracy']:.3f} / {r['pybullet_vs_flex']['kappa']:.2f}")
    print(f"{rep['trials_per_second']:.1f} trials/s wall ({a.processes} processes{', both engines' if a.pybullet else ''})")


if __name__ == "__main__":
    main()
