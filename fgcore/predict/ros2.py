"""Grasps as ROS 2 messages in an MCAP file (ros2msg schemas, CDR), for a robot stack to play back.

``write_ros2_grasps(path, T_frame_gripper, width, score, frame_id)`` writes

- ``/grasps``: one ``geometry_msgs/msg/PoseArray`` (header.frame_id = ``frame_id``), the grasps
  in rank order (index 0 = the best), each pose the gripper frame (ACRONYM's Franka hand: origin
  at the hand base, +z approach, fingers closing along x) in ``frame_id``;
- ``/grasp_markers``: one ``visualization_msgs/msg/MarkerArray``, a LINE_LIST wire gripper per
  grasp at its opening (``id`` = rank, ``ns`` "grasps", red for the best, green otherwise;
  the marker pose is the identity, the points are in ``frame_id``);
- ``/grasp_scores``: the confidences as ``std_msgs/msg/Float64MultiArray`` in rank order.

The message definitions are ROS 2 Humble's (the LTS layout: ``Marker`` without the texture and
``mesh_file`` fields added in Iron), embedded in the file as ros2msg schemas, so
``ros2 bag play`` and Foxglove read them. Positions in metres; quaternions (x, y, z, w).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fgcore.artifacts import atomic_path
from fgcore.lazy import lazy
from fgcore.transforms import matrix_to_quat
from fgcore.viz.wire import gripper_segments

ros2_writer = lazy("mcap_ros2.writer")

_TIME = "int32 sec\nuint32 nanosec\n"
_HEADER = "builtin_interfaces/Time stamp\nstring frame_id\n"
_POINT = "float64 x\nfloat64 y\nfloat64 z\n"
_QUAT = "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n"
_POSE = "Point position\nQuaternion orientation\n"
_COLOR = "float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n"
_SEP = "=" * 80 + "\n"


def _msgdef(main: str, deps: list[tuple[str, str]]) -> str:
    """A ros2msg schema: the main definition, then each dependency after a separator line and
    ``MSG: <type>`` (the concatenated form ``ros2 bag record`` writes)."""
    return main + "".join(f"{_SEP}MSG: {name}\n{text}" for name, text in deps)


POSE_ARRAY = _msgdef("std_msgs/Header header\ngeometry_msgs/Pose[] poses\n", [
    ("std_msgs/Header", _HEADER), ("builtin_interfaces/Time", _TIME), ("geometry_msgs/Pose", _POSE),
    ("geometry_msgs/Point", _POINT), ("geometry_msgs/Quaternion", _QUAT)])
"""``geometry_msgs/msg/PoseArray`` with its dependencies."""

_MARKER = ("int32 ARROW=0\nint32 CUBE=1\nint32 SPHERE=2\nint32 CYLINDER=3\nint32 LINE_STRIP=4\nint32 LINE_LIST=5\n"
           "int32 CUBE_LIST=6\nint32 SPHERE_LIST=7\nint32 POINTS=8\nint32 TEXT_VIEW_FACING=9\nint32 MESH_RESOURCE=10\n"
           "int32 TRIANGLE_LIST=11\nint32 ADD=0\nint32 MODIFY=0\nint32 DELETE=2\nint32 DELETEALL=3\n"
           "std_msgs/Header header\nstring ns\nint32 id\nint32 type\nint32 action\ngeometry_msgs/Pose pose\n"
           "geometry_msgs/Vector3 scale\nstd_msgs/ColorRGBA color\nbuiltin_interfaces/Duration lifetime\nbool frame_locked\n"
           "geometry_msgs/Point[] points\nstd_msgs/ColorRGBA[] colors\nstring text\nstring mesh_resource\n"
           "bool mesh_use_embedded_materials\n")
MARKER_ARRAY = _msgdef("visualization_msgs/Marker[] markers\n", [
    ("visualization_msgs/Marker", _MARKER), ("std_msgs/Header", _HEADER), ("builtin_interfaces/Time", _TIME),
    ("geometry_msgs/Pose", _POSE), ("geometry_msgs/Point", _POINT), ("geometry_msgs/Quaternion", _QUAT),
    ("geometry_msgs/Vector3", _POINT), ("std_msgs/ColorRGBA", _COLOR), ("builtin_interfaces/Duration", _TIME)])
"""``visualization_msgs/msg/MarkerArray`` (Humble layout) with its dependencies."""

FLOAT64_MULTI_ARRAY = _msgdef("std_msgs/MultiArrayLayout layout\nfloat64[] data\n", [
    ("std_msgs/MultiArrayLayout", "std_msgs/MultiArrayDimension[] dim\nuint32 data_offset\n"),
    ("std_msgs/MultiArrayDimension", "string label\nuint32 size\nuint32 stride\n")])
"""``std_msgs/msg/Float64MultiArray`` with its dependencies."""

TOPICS = {"poses": "/grasps", "markers": "/grasp_markers", "scores": "/grasp_scores"}


def _header(frame_id: str, stamp_ns: int) -> dict:
    return {"stamp": {"sec": int(stamp_ns // 1_000_000_000), "nanosec": int(stamp_ns % 1_000_000_000)}, "frame_id": frame_id}


def pose_dicts(T: np.ndarray) -> list[dict]:
    """(N, 4, 4) rigid transforms -> ``geometry_msgs/Pose`` dicts (position m, quaternion xyzw)."""
    out = []
    for M in np.asarray(T, dtype=np.float64).reshape(-1, 4, 4):
        q = matrix_to_quat(M[:3, :3])
        out.append({"position": {"x": float(M[0, 3]), "y": float(M[1, 3]), "z": float(M[2, 3])},
                    "orientation": {"x": float(q[0]), "y": float(q[1]), "z": float(q[2]), "w": float(q[3])}})
    return out


def marker_dicts(T: np.ndarray, width: np.ndarray, frame_id: str, stamp_ns: int, line_width: float = 0.002) -> list[dict]:
    """One LINE_LIST wire gripper (``fgcore.viz.wire.gripper_segments``, points in ``frame_id``)
    per grasp (N, 4, 4) at its opening (N,), id = rank, the best red and the others green."""
    segs = gripper_segments(T, width) if len(width) else np.zeros((0, 4, 2, 3))
    identity = {"position": {"x": 0.0, "y": 0.0, "z": 0.0}, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}
    out = []
    for i, s in enumerate(segs):
        color = {"r": 0.9, "g": 0.1, "b": 0.1, "a": 1.0} if i == 0 else {"r": 0.1, "g": 0.7, "b": 0.1, "a": 0.8}
        out.append({"header": _header(frame_id, stamp_ns), "ns": "grasps", "id": i, "type": 5, "action": 0, "pose": identity,
                    "scale": {"x": line_width, "y": 0.0, "z": 0.0}, "color": color, "lifetime": {"sec": 0, "nanosec": 0},
                    "frame_locked": False, "points": [{"x": float(p[0]), "y": float(p[1]), "z": float(p[2])} for p in s.reshape(-1, 3)],
                    "colors": [], "text": "", "mesh_resource": "", "mesh_use_embedded_materials": False})
    return out


def write_ros2_grasps(path: str | Path, T_frame_gripper: np.ndarray, width: np.ndarray, score: np.ndarray,
                      frame_id: str = "camera", stamp_ns: int = 0) -> Path:
    """Write the grasps (N, 4, 4) in ``frame_id``, openings (N,) m and confidences (N,), rank
    order, as ROS 2 messages (``TOPICS``) at log time ``stamp_ns``, atomically. Bytes depend only
    on the inputs."""
    path = Path(path)
    T = np.asarray(T_frame_gripper, dtype=np.float64).reshape(-1, 4, 4)
    w = np.asarray(width, dtype=np.float64).reshape(-1)
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        writer = ros2_writer.Writer(fh)
        schemas = {k: writer.register_msgdef(name, text) for k, name, text in (
            ("poses", "geometry_msgs/msg/PoseArray", POSE_ARRAY), ("markers", "visualization_msgs/msg/MarkerArray", MARKER_ARRAY),
            ("scores", "std_msgs/msg/Float64MultiArray", FLOAT64_MULTI_ARRAY))}
        t = int(stamp_ns)
        writer.write_message(TOPICS["poses"], schemas["poses"], {"header": _header(frame_id, t), "poses": pose_dicts(T)}, t, t)
        writer.write_message(TOPICS["markers"], schemas["markers"], {"markers": marker_dicts(T, w, frame_id, t)}, t, t)
        layout = {"dim": [{"label": "rank", "size": len(w), "stride": len(w)}], "data_offset": 0}
        writer.write_message(TOPICS["scores"], schemas["scores"], {"layout": layout, "data": [float(x) for x in np.asarray(score).reshape(-1)]}, t, t)
        writer.finish()
    return path
