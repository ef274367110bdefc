"""The generated hand URDF is in the ACRONYM panda frame (checked against ACRONYM's mesh)."""

from __future__ import annotations

import numpy as np
import pybullet
import trimesh

from fgcore import gripper
from fgcore.sim.hand import LEFT_FINGER, RIGHT_FINGER, franka_mesh_dir, hand_urdf


def _hand_bounds(half_opening: float) -> np.ndarray:
    cid = pybullet.connect(pybullet.DIRECT)
    try:
        hand = pybullet.loadURDF(str(hand_urdf()), useFixedBase=True, physicsClientId=cid)
        for j in (LEFT_FINGER, RIGHT_FINGER):
            pybullet.resetJointState(hand, j, half_opening, physicsClientId=cid)
        # vertices of the collision meshes placed by the URDF's link frames
        verts = []
        for link, name in ((-1, "hand"), (LEFT_FINGER, "finger"), (RIGHT_FINGER, "finger")):
            if link == -1:
                pos, quat = pybullet.getBasePositionAndOrientation(hand, physicsClientId=cid)
            else:
                pos, quat = pybullet.getLinkState(hand, link, physicsClientId=cid)[4:6]
            R = np.array(pybullet.getMatrixFromQuaternion(quat)).reshape(3, 3)
            vis = pybullet.getVisualShapeData(hand, physicsClientId=cid)
            yaw = [v for v in vis if v[1] == link][0][6]  # local visual frame orientation
            Rl = np.array(pybullet.getMatrixFromQuaternion(yaw)).reshape(3, 3)
            m = trimesh.load(franka_mesh_dir() / "collision" / f"{name}.obj", force="mesh")
            verts.append(m.vertices @ (R @ Rl).T + np.asarray(pos))
        v = np.concatenate(verts)
        return np.stack([v.min(0), v.max(0)])
    finally:
        pybullet.disconnect(cid)


def test_hand_frame_matches_acronym_convention():
    b = _hand_bounds(0.04)
    assert abs(b[1, 2] - gripper.FINGERTIP_Z) < 1e-3  # fingertips at z = 0.112
    assert b[1, 0] > 0.09 and b[0, 0] < -0.09  # the hand is wide along x (fingers close along x)
    assert abs(b[1, 1]) < 0.04 and abs(b[0, 1]) < 0.04


def test_hand_bounds_match_acronym_collision_mesh(acronym_dir):
    ref = trimesh.load(acronym_dir / "franka_gripper_collision_mesh.stl").bounds
    np.testing.assert_allclose(_hand_bounds(0.04), ref, atol=0.005)


def test_contact_depth_lies_on_finger_pads():
    b = _hand_bounds(0.04)
    finger_base = 0.0584
    assert finger_base < gripper.CONTACT_DEPTH < b[1, 2]
