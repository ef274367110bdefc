"""Single camera views and the MCAP camera-recording format they are stored in.

A :class:`View` is one depth frame of a calibrated pinhole camera (OpenCV frame: x right, y down,
z forward), with an optional instance mask and the poses ``T_world_cam`` and ``T_world_obj``.

Recording format (written by :func:`write_views`, read by :func:`read_views`; docs/render.md)::

    /camera/calibration  foxglove.CameraCalibration  K, width, height, frame_id "camera"
    /camera/mask         foxglove.RawImage mono8     255 = object pixels (optional for readers)
    /camera/depth        foxglove.RawImage 32FC1     metres, 0 = no return (16UC1 mm accepted)
    /tf                  foxglove.FrameTransforms    world->camera, and world->object for our renders
    metadata "funcgrasp.view" (one record per view): view_id, object_id, category, split,
             log_time_ns, and T_world_cam / T_world_obj as 16 exact floats (row-major JSON)

View k is logged at ``log_time_ns`` (default k * 100 ms) and every message's header timestamp is
that time, so the same views give byte-identical files. The reader matches depth, mask and
calibration by header timestamp (the log time where a header stamp is zero), resolves the camera
and object poses from any transforms on /tf and /tf_static (a chain through a tf tree is fine;
the exact metadata copy of a pose is used when it agrees with /tf, so poses round-trip
bit-exactly through the quaternions), and decodes protobuf (Foxglove SDK) or JSON-encoded
Foxglove messages, so a user's own recording of an RGB-D camera can be read with the same
function.
"""

from __future__ import annotations

import base64
import bisect
import dataclasses
import json
import logging
from collections import defaultdict, deque
from pathlib import Path
from typing import Any, Iterable, Iterator, Sequence

import numpy as np

from fgcore.artifacts import atomic_path
from fgcore.errors import FuncGraspError
from fgcore.transforms import matrix_to_quat
from fgcore.schemas import VIEWS_SCHEMA  # noqa: F401 (re-exported)

log = logging.getLogger(__name__)

VIEW_METADATA = "funcgrasp.view"
"""Name of the MCAP metadata record written once per view."""
RECORDING_METADATA = "funcgrasp.recording"
"""Name of the MCAP metadata record describing the whole file."""
FORMAT_VERSION = "views/v1"
"""Version of the recording layout, stored in the ``funcgrasp.recording`` metadata."""
VIEW_PERIOD_NS = 100_000_000
"""Default spacing of views in log time (100 ms)."""
DEPTH_ENCODINGS = ("32FC1", "16UC1")
"""Depth encodings read and written: float32 metres and uint16 millimetres (``mono16`` too)."""


# --------------------------------------------------------------------------------------------
# The View
# --------------------------------------------------------------------------------------------


@dataclasses.dataclass(eq=False)
class View:
    """One calibrated depth frame.

    Attributes
    ----------
    view_id : str, unique in a recording (ours: ``"<object_id>/<k>"``; a user's: ``"view_<n>"``).
    depth : (H, W) float32 metres, 0 = no return.
    K : (3, 3) float64 pinhole intrinsics [[fx, 0, cx], [0, fy, cy], [0, 0, 1]].
    T_world_cam : (4, 4) float64, camera (OpenCV) -> world. Identity when a recording has no
        transform to the camera frame (then "world" is the camera frame).
    mask : (H, W) bool object pixels, or None when the recording has no mask topic.
    T_world_obj : (4, 4) float64, metric canonical object frame -> world, or None if unknown.
    object_id, category, split : str or None (known for our renders).
    log_time_ns : int, time of the view in the recording.
    frame_id : str, the camera's frame name.
    """

    view_id: str
    depth: np.ndarray
    K: np.ndarray
    T_world_cam: np.ndarray
    mask: np.ndarray | None = None
    T_world_obj: np.ndarray | None = None
    object_id: str | None = None
    category: str | None = None
    split: str | None = None
    log_time_ns: int = 0
    frame_id: str = "camera"

    def __post_init__(self) -> None:
        self.depth = np.ascontiguousarray(self.depth, dtype=np.float32)
        self.K = np.asarray(self.K, dtype=np.float64).reshape(3, 3)
        self.T_world_cam = np.asarray(self.T_world_cam, dtype=np.float64).reshape(4, 4)
        if self.depth.ndim != 2:
            raise FuncGraspError(f"view {self.view_id}: depth must be (H, W), got {self.depth.shape}")
        if self.mask is not None:
            self.mask = np.ascontiguousarray(self.mask, dtype=bool)
            if self.mask.shape != self.depth.shape:
                raise FuncGraspError(f"view {self.view_id}: mask {self.mask.shape} differs from depth {self.depth.shape}")
        if self.T_world_obj is not None:
            self.T_world_obj = np.asarray(self.T_world_obj, dtype=np.float64).reshape(4, 4)

    @property
    def height(self) -> int:
        return int(self.depth.shape[0])

    @property
    def width(self) -> int:
        return int(self.depth.shape[1])

    @property
    def T_cam_obj(self) -> np.ndarray | None:
        """(4, 4) object -> camera, or None when the object pose is unknown."""
        if self.T_world_obj is None:
            return None
        from fgcore.transforms import invert

        return invert(self.T_world_cam) @ self.T_world_obj

    def valid(self) -> np.ndarray:
        """(H, W) bool: finite depth > 0 inside the mask (all valid pixels when there is no mask)."""
        ok = np.isfinite(self.depth) & (self.depth > 0)
        return ok & self.mask if self.mask is not None else ok

    def partial_cloud(self, frame: str = "camera") -> np.ndarray:
        """Back-project masked valid depth pixels.

        Parameters
        ----------
        frame : "camera" (OpenCV camera frame), "world", or "object" (needs ``T_world_obj``).

        Returns
        -------
        (N, 3) float32 points in row-major pixel order. Without a mask every valid pixel is used.
        """
        v, u = np.nonzero(self.valid())
        z = self.depth[v, u].astype(np.float64)
        fx, fy, cx, cy = self.K[0, 0], self.K[1, 1], self.K[0, 2], self.K[1, 2]
        pts = np.stack([(u - cx) * z / fx, (v - cy) * z / fy, z], axis=1)
        if frame == "camera":
            T = None
        elif frame == "world":
            T = self.T_world_cam
        elif frame == "object":
            if self.T_world_obj is None:
                raise FuncGraspError(f"view {self.view_id}: no object pose, cannot return an object-frame cloud")
            T = self.T_cam_obj
            from fgcore.transforms import invert

            T = invert(T)
        else:
            raise FuncGraspError(f"frame: expected 'camera', 'world' or 'object', got {frame!r}")
        if T is not None:
            pts = pts @ T[:3, :3].T + T[:3, 3]
        return pts.astype(np.float32)


# --------------------------------------------------------------------------------------------
# Poses <-> FrameTransform (quaternions)
# --------------------------------------------------------------------------------------------


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """(4,) quaternion (x, y, z, w), normalised here -> (3, 3) rotation."""
    x, y, z, w = np.asarray(q, dtype=np.float64) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def pose_from_tq(t: Sequence[float], q: Sequence[float]) -> np.ndarray:
    """Translation (3,) and quaternion (x, y, z, w) -> (4, 4) float64 rigid transform."""
    T = np.eye(4)
    T[:3, :3] = quat_to_matrix(np.asarray(q, dtype=np.float64))
    T[:3, 3] = np.asarray(t, dtype=np.float64)
    return T


# --------------------------------------------------------------------------------------------
# Writing
# --------------------------------------------------------------------------------------------


def _stamp(ns: int):
    from foxglove.messages import Timestamp

    return Timestamp(sec=int(ns // 1_000_000_000), nsec=int(ns % 1_000_000_000))


def _transform(ns: int, parent: str, child: str, T: np.ndarray):
    from foxglove.messages import FrameTransform, Quaternion, Vector3

    q = matrix_to_quat(T[:3, :3])
    t = T[:3, 3]
    return FrameTransform(
        timestamp=_stamp(ns),
        parent_frame_id=parent,
        child_frame_id=child,
        translation=Vector3(x=float(t[0]), y=float(t[1]), z=float(t[2])),
        rotation=Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])),
    )


def encode_depth(depth: np.ndarray, encoding: str) -> tuple[bytes, int]:
    """(H, W) float32 metres -> (row bytes, step) in ``encoding`` ("32FC1" or "16UC1" mm)."""
    if encoding == "32FC1":
        data = np.ascontiguousarray(depth, dtype="<f4")
        return data.tobytes(), 4 * data.shape[1]
    if encoding == "16UC1":
        mm = np.where(np.isfinite(depth), np.round(np.asarray(depth, dtype=np.float64) * 1000.0), 0.0)
        data = np.clip(mm, 0, 65535).astype("<u2")
        return data.tobytes(), 2 * data.shape[1]
    raise FuncGraspError(f"depth_encoding: expected one of {', '.join(DEPTH_ENCODINGS)}, got {encoding!r}")


def _pose_text(T: np.ndarray) -> str:
    """(4, 4) -> JSON list of 16 floats written with repr (float64 round-trips exactly)."""
    return "[" + ", ".join(repr(float(x)) for x in np.asarray(T, dtype=np.float64).reshape(-1)) + "]"


def _exact_pose(meta: dict[str, str], key: str, T_tf: np.ndarray | None) -> np.ndarray | None:
    """The exact pose stored in view metadata if it agrees with the /tf one (else the /tf one)."""
    text = meta.get(key)
    if text is None or T_tf is None:
        return T_tf
    try:
        T = np.asarray(json.loads(text), dtype=np.float64).reshape(4, 4)
    except (ValueError, TypeError):
        return T_tf
    return T if np.allclose(T, T_tf, atol=1e-6) else T_tf


def write_views(
    path: str | Path,
    views: Iterable[View],
    *,
    topic_prefix: str = "/camera",
    depth_encoding: str = "32FC1",
    world_frame: str = "world",
    object_frame: str = "object",
) -> int:
    """Write views as an MCAP camera recording, atomically; returns the number of views written.

    Parameters
    ----------
    path : output ``.mcap`` file (written to a temporary sibling, then renamed).
    views : the views; view k is logged at ``view.log_time_ns`` if non-zero, else k * 100 ms
        (log times must increase).
    topic_prefix : camera topics are ``<prefix>/depth``, ``<prefix>/mask``, ``<prefix>/calibration``.
    depth_encoding : "32FC1" (float32 metres, exact) or "16UC1" (uint16 millimetres, rounded).
    world_frame, object_frame : frame names on /tf (parent, and the object's child frame).

    Bytes depend only on the inputs: explicit log times, fixed compression, no wall-clock time.
    """
    from foxglove.messages import CameraCalibration, FrameTransforms, RawImage

    from fgcore.viz.mcap_out import McapOut

    if depth_encoding not in DEPTH_ENCODINGS:
        raise FuncGraspError(f"depth_encoding: expected one of {', '.join(DEPTH_ENCODINGS)}, got {depth_encoding!r}")
    path = Path(path)
    n = 0
    last = -1
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        out = McapOut(fh)
        out.metadata(RECORDING_METADATA, {"format": FORMAT_VERSION, "topic_prefix": topic_prefix, "world_frame": world_frame, "object_frame": object_frame})
        # Register channels in a fixed order so channel ids do not depend on which views come first.
        out.channel("/tf", FrameTransforms)
        out.channel(f"{topic_prefix}/calibration", CameraCalibration)
        out.channel(f"{topic_prefix}/mask", RawImage)
        out.channel(f"{topic_prefix}/depth", RawImage)
        for k, view in enumerate(views):
            t = int(view.log_time_ns) if view.log_time_ns else k * VIEW_PERIOD_NS
            if t <= last:
                raise FuncGraspError(f"{path}: view {view.view_id} log time {t} ns does not increase")
            last = t
            h, w = view.height, view.width
            fid = view.frame_id or "camera"
            tfs = [_transform(t, world_frame, fid, view.T_world_cam)]
            if view.T_world_obj is not None:
                tfs.append(_transform(t, world_frame, object_frame, view.T_world_obj))
            out.write("/tf", FrameTransforms(transforms=tfs), t)
            K = view.K
            P = [K[0, 0], 0.0, K[0, 2], 0.0, 0.0, K[1, 1], K[1, 2], 0.0, 0.0, 0.0, 1.0, 0.0]
            out.write(
                f"{topic_prefix}/calibration",
                CameraCalibration(
                    timestamp=_stamp(t), frame_id=fid, width=w, height=h, distortion_model="plumb_bob",
                    D=[0.0] * 5, K=[float(x) for x in K.reshape(-1)], R=[1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0], P=[float(x) for x in P],
                ),
                t,
            )
            if view.mask is not None:
                m = np.where(view.mask, 255, 0).astype(np.uint8)
                out.write(f"{topic_prefix}/mask", RawImage(timestamp=_stamp(t), frame_id=fid, width=w, height=h, encoding="mono8", step=w, data=m.tobytes()), t)
            data, step = encode_depth(view.depth, depth_encoding)
            out.write(f"{topic_prefix}/depth", RawImage(timestamp=_stamp(t), frame_id=fid, width=w, height=h, encoding=depth_encoding, step=step, data=data), t)
            meta = {"view_id": view.view_id, "log_time_ns": str(t), "T_world_cam": _pose_text(view.T_world_cam)}
            if view.T_world_obj is not None:
                meta["T_world_obj"] = _pose_text(view.T_world_obj)
            for key in ("object_id", "category", "split"):
                if getattr(view, key) is not None:
                    meta[key] = getattr(view, key)
            out.metadata(VIEW_METADATA, meta)
            n += 1
        out.finish()
    return n


# --------------------------------------------------------------------------------------------
# Reading
# --------------------------------------------------------------------------------------------


class _Obj:
    """Attribute access over a decoded JSON message (Foxglove JSON encoding)."""

    def __init__(self, d: dict) -> None:
        self._d = d

    def __getattr__(self, name: str) -> Any:
        v = self._d.get(name)
        if isinstance(v, dict):
            return _Obj(v)
        if isinstance(v, list):
            return [(_Obj(x) if isinstance(x, dict) else x) for x in v]
        return v


def _json_decoder_factory():
    from mcap.decoder import DecoderFactory

    class JsonDecoderFactory(DecoderFactory):
        def decoder_for(self, message_encoding, schema):
            if message_encoding != "json":
                return None

            def decode(data: bytes):
                d = json.loads(data)
                if isinstance(d.get("data"), str):
                    d["data"] = base64.b64decode(d["data"])
                return _Obj(d)

            return decode

    return JsonDecoderFactory()


def _ns(stamp: Any) -> int:
    """Foxglove (sec, nsec), protobuf (seconds, nanos) or ROS 2 (sec, nanosec) stamp -> ns."""
    if stamp is None:
        return 0
    sec = getattr(stamp, "sec", None) or getattr(stamp, "seconds", None) or 0
    nsec = getattr(stamp, "nsec", None) or getattr(stamp, "nanos", None) or getattr(stamp, "nanosec", None) or 0
    return int(sec) * 1_000_000_000 + int(nsec)


def _header(msg: Any) -> Any:
    return getattr(msg, "header", None)


def _msg_time(msg: Any, log_time: int) -> int:
    """Header time of a Foxglove (``timestamp``) or ROS (``header.stamp``) message, else log time."""
    stamp = getattr(msg, "timestamp", None)
    if stamp is None and _header(msg) is not None:
        stamp = getattr(_header(msg), "stamp", None)
    t = _ns(stamp)
    return t if t else int(log_time)


def _frame_id(msg: Any) -> str:
    """``frame_id`` of a Foxglove message or ``header.frame_id`` of a ROS one."""
    f = getattr(msg, "frame_id", None)
    if f is None and _header(msg) is not None:
        f = getattr(_header(msg), "frame_id", None)
    return f or ""


def decode_image(msg: Any, where: str) -> np.ndarray:
    """A RawImage-like message -> (H, W) array (float32 metres for depth encodings, uint8 for mono8)."""
    w, h, step = int(msg.width or 0), int(msg.height or 0), int(msg.step or 0)
    enc = (msg.encoding or "").strip()
    data = bytes(msg.data or b"")
    big = bool(getattr(msg, "is_bigendian", 0) or 0)  # ROS sensor_msgs/Image
    dtypes = {"32FC1": "<f4", "16UC1": "<u2", "mono16": "<u2", "mono8": "u1", "8UC1": "u1"}
    if enc not in dtypes:
        raise FuncGraspError(f"{where}: unsupported image encoding {enc!r} (expected one of {', '.join(dtypes)})")
    if w <= 0 or h <= 0:
        raise FuncGraspError(f"{where}: image has no size ({w}x{h})")
    item = np.dtype(dtypes[enc]).itemsize
    step = step or w * item
    if step < w * item or len(data) < step * (h - 1) + w * item:
        raise FuncGraspError(f"{where}: image data of {len(data)} bytes is too short for {w}x{h} {enc} (step {step})")
    rows = np.frombuffer(data[: step * h].ljust(step * h, b"\0"), dtype=np.uint8).reshape(h, step)[:, : w * item]
    img = np.ascontiguousarray(rows).view(dtypes[enc].replace("<", ">") if big else dtypes[enc]).reshape(h, w)
    if enc == "32FC1":
        return img.astype(np.float32)
    if enc in ("16UC1", "mono16"):
        return (img.astype(np.float32) * np.float32(0.001)).astype(np.float32)
    return img.astype(np.uint8)


class _TfBuffer:
    """Transforms per (parent, child) edge over time; static ones hold for all times."""

    def __init__(self) -> None:
        self.edges: dict[tuple[str, str], tuple[list[int], list[np.ndarray]]] = {}

    def add(self, msg: Any, log_time: int, static: bool) -> None:
        items = getattr(msg, "transforms", None)
        if items is None:
            items = [msg]
        for tf in items:
            parent = getattr(tf, "parent_frame_id", None)
            if parent is None:  # ROS 2 geometry_msgs/TransformStamped
                parent = _frame_id(tf)
            child = getattr(tf, "child_frame_id", None) or ""
            tr, rot = getattr(tf, "translation", None), getattr(tf, "rotation", None)
            if tr is None and getattr(tf, "transform", None) is not None:
                tr, rot = tf.transform.translation, tf.transform.rotation
            if tr is None or rot is None or not child:
                continue
            q = [rot.x or 0.0, rot.y or 0.0, rot.z or 0.0, rot.w if rot.w is not None else 1.0]
            if not np.isfinite(q).all():
                continue
            if np.linalg.norm(q) < 1e-12:  # an unset protobuf quaternion decodes as all zeros
                q = [0.0, 0.0, 0.0, 1.0]
            T = pose_from_tq([tr.x or 0.0, tr.y or 0.0, tr.z or 0.0], q)
            t = -1 if static else _msg_time(tf, log_time)
            times, poses = self.edges.setdefault((parent, child), ([], []))
            i = bisect.bisect_right(times, t)
            times.insert(i, t)
            poses.insert(i, T)

    def _at(self, edge: tuple[str, str], t: int) -> np.ndarray | None:
        times, poses = self.edges[edge]
        i = bisect.bisect_right(times, t) - 1
        return poses[i] if i >= 0 else poses[0]

    def lookup(self, target: str, source: str, t: int) -> np.ndarray | None:
        """T_target_source at time t (latest at or before t, else the first), via a tree path."""
        if target == source:
            return np.eye(4)
        adj: dict[str, list[tuple[str, tuple[str, str], bool]]] = defaultdict(list)
        for parent, child in self.edges:
            adj[parent].append((child, (parent, child), True))
            adj[child].append((parent, (parent, child), False))
        prev: dict[str, tuple[str, tuple[str, str], bool]] = {}
        todo, seen = deque([target]), {target}
        while todo:
            f = todo.popleft()
            for nxt, edge, down in adj[f]:
                if nxt not in seen:
                    seen.add(nxt)
                    prev[nxt] = (f, edge, down)
                    todo.append(nxt)
        if source not in seen:
            return None
        T = np.eye(4)
        f = source
        while f != target:
            p, edge, down = prev[f]
            E = self._at(edge, t)  # T_parent_child
            if down:  # p is the parent of f
                T = E @ T
            else:  # p is the child of f
                from fgcore.transforms import invert

                T = invert(E) @ T
            f = p
        return T


def read_views(
    path: str | Path,
    topic_prefix: str = "/camera",
    *,
    world_frame: str = "world",
    object_frame: str = "object",
    depth_topic: str | None = None,
    mask_topic: str | None = None,
    calibration_topic: str | None = None,
    tf_topics: Sequence[str] = ("/tf", "/tf_static"),
    categories: Iterable[str] | None = None,
    splits: Iterable[str] | None = None,
    object_ids: Iterable[str] | None = None,
) -> Iterator[View]:
    """Yield the views of an MCAP camera recording (ours or a user's), in depth-message order.

    Parameters
    ----------
    path : an ``.mcap`` file.
    topic_prefix : the camera's topic prefix; topics default to ``<prefix>/depth``,
        ``<prefix>/mask`` (optional) and ``<prefix>/calibration``.
    world_frame : the frame ``T_world_cam`` maps into. If the recording has no transform chain
        from it to the camera's frame, ``T_world_cam`` is the identity (world = camera).
    object_frame : the frame whose pose gives ``T_world_obj`` (None when absent).
    depth_topic, mask_topic, calibration_topic : override the topic names.
    tf_topics : topics carrying FrameTransform(s); the last one listed is treated as static.
    categories, splits, object_ids : keep only views whose ``funcgrasp.view`` metadata matches
        (our recordings); the images of other views are skipped undecoded. A recording without
        that metadata yields nothing when a filter is given.

    Depth is RawImage 32FC1 (metres) or 16UC1/mono16 (millimetres); the mask is mono8/8UC1
    (non-zero = object). Messages are matched by header timestamp (log time where it is zero);
    a calibration applies to its own timestamp or, if none matches, the latest one before.

    Raises
    ------
    FuncGraspError (one line, naming the file or topic) for a missing or corrupt file, no depth
    or calibration topic, an unsupported encoding, or images of mismatched sizes.
    """
    path = Path(path)
    depth_topic = depth_topic or f"{topic_prefix}/depth"
    mask_topic = mask_topic or f"{topic_prefix}/mask"
    calibration_topic = calibration_topic or f"{topic_prefix}/calibration"
    if not path.is_file():
        raise FuncGraspError(f"{path}: recording not found")
    try:
        fh = open(path, "rb")
    except OSError as exc:
        raise FuncGraspError(f"{path}: cannot open ({exc.strerror})") from None
    with fh:
        filters = {k: set(v) for k, v in (("category", categories), ("split", splits), ("object_id", object_ids)) if v is not None}
        yield from _read(fh, path, depth_topic, mask_topic, calibration_topic, tuple(tf_topics), world_frame, object_frame, filters)


def _read(fh, path, depth_topic, mask_topic, calib_topic, tf_topics, world_frame, object_frame, filters) -> Iterator[View]:
    from mcap.exceptions import McapError
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    try:
        factories = [DecoderFactory(), _json_decoder_factory()]
        try:  # ROS 2 (cdr) recordings, e.g. the Azure Kinect ROS driver's, when mcap-ros2-support is installed
            from mcap_ros2.decoder import DecoderFactory as Ros2DecoderFactory

            factories.append(Ros2DecoderFactory())
        except ImportError:  # pragma: no cover
            pass
        reader = make_reader(fh, decoder_factories=factories)
        summary = reader.get_summary()
        if summary is None:
            raise McapError("no summary section")
        topics = {c.topic for c in summary.channels.values()}
        meta_by_time: dict[int, dict[str, str]] = {}
        for m in reader.iter_metadata():
            if m.name == VIEW_METADATA and "log_time_ns" in m.metadata:
                meta_by_time[int(m.metadata["log_time_ns"])] = dict(m.metadata)
    except FuncGraspError:
        raise
    except Exception as exc:  # mcap raises many types on corrupt input
        raise FuncGraspError(f"{path}: not a readable MCAP recording ({type(exc).__name__}: {str(exc)[:80]})") from None
    if depth_topic not in topics:
        raise FuncGraspError(f"{path}: no depth topic {depth_topic!r} (topics: {', '.join(sorted(topics)) or 'none'})")
    if calib_topic not in topics:
        raise FuncGraspError(f"{path}: no calibration topic {calib_topic!r} (topics: {', '.join(sorted(topics)) or 'none'})")
    has_mask = mask_topic in topics
    wanted = [depth_topic, calib_topic] + ([mask_topic] if has_mask else []) + [t for t in tf_topics if t in topics]
    static_topic = tf_topics[-1] if tf_topics else None

    tf = _TfBuffer()
    calibs: list[tuple[int, Any]] = []  # (stamp, msg) in arrival order
    masks: dict[int, np.ndarray] = {}
    pending: list[tuple[int, int, np.ndarray]] = []  # (stamp, log_time, depth) waiting for mask/calibration
    count = 0

    def make(stamp: int, log_time: int, depth: np.ndarray, mask: np.ndarray | None, final: bool) -> View | None:
        nonlocal count
        cal = next((c for s, c in reversed(calibs) if s == stamp), None)
        if cal is None:
            before = [c for s, c in calibs if s <= stamp]
            cal = before[-1] if before else (calibs[0][1] if final and calibs else None)
        if cal is None:
            return None
        if has_mask and mask is None and not final:
            return None
        h, w = depth.shape
        if (int(cal.width or w), int(cal.height or h)) != (w, h):
            raise FuncGraspError(f"{path}: {calib_topic} is {cal.width}x{cal.height} but {depth_topic} is {w}x{h}")
        if mask is not None and mask.shape != depth.shape:
            raise FuncGraspError(f"{path}: {mask_topic} is {mask.shape[1]}x{mask.shape[0]} but {depth_topic} is {w}x{h}")
        Kv = list(getattr(cal, "K", None) or getattr(cal, "k", None) or [])
        if len(Kv) != 9 or not np.isfinite(Kv).all() or Kv[0] <= 0 or Kv[4] <= 0:
            raise FuncGraspError(f"{path}: {calib_topic} has no valid K (expected 9 finite values, fx, fy > 0)")
        frame = _frame_id(cal) or "camera"
        T_wc = tf.lookup(world_frame, frame, stamp)
        if T_wc is None:
            T_wc = np.eye(4)
        T_wo = tf.lookup(world_frame, object_frame, stamp) if object_frame else None
        meta = meta_by_time.get(log_time) or meta_by_time.get(stamp) or {}
        T_wc = _exact_pose(meta, "T_world_cam", T_wc)
        T_wo = _exact_pose(meta, "T_world_obj", T_wo)
        if has_mask and mask is None:
            log.warning("%s: no %s message matches depth at %d ns; mask is None", path, mask_topic, stamp)
        view = View(
            view_id=meta.get("view_id") or f"view_{count:06d}",
            depth=depth,
            K=np.asarray(Kv, dtype=np.float64).reshape(3, 3),
            T_world_cam=T_wc,
            mask=None if mask is None else mask > 0,
            T_world_obj=T_wo,
            object_id=meta.get("object_id"),
            category=meta.get("category"),
            split=meta.get("split"),
            log_time_ns=int(log_time),
            frame_id=frame,
        )
        count += 1
        return view

    def flush(final: bool) -> Iterator[View]:
        keep = []
        for stamp, log_time, depth in pending:
            v = make(stamp, log_time, depth, masks.get(stamp), final)
            if v is None:
                keep.append((stamp, log_time, depth))
            else:
                masks.pop(stamp, None)
                yield v
        pending[:] = keep

    decoders: dict[int, Any] = {}
    n_depth = 0

    def selected(log_time: int, msg_time: int | None = None) -> bool:
        if not filters:
            return True
        meta = meta_by_time.get(log_time) or (meta_by_time.get(msg_time) if msg_time is not None else None) or {}
        return all(meta.get(k) in allowed for k, allowed in filters.items())

    def decode(schema, channel, message):
        dec = decoders.get(channel.id)
        if dec is None:
            for f in factories:
                dec = f.decoder_for(channel.message_encoding, schema)
                if dec is not None:
                    break
            if dec is None:
                raise FuncGraspError(f"{path}: cannot decode {channel.topic!r} ({channel.message_encoding}, schema {getattr(schema, 'name', None)!r})")
            decoders[channel.id] = dec
        return dec(message.data)

    def messages():
        if not filters:
            yield from reader.iter_messages(topics=wanted, log_time_order=True)
            return
        # our recordings: read only the chunks of runs of consecutive selected views
        times = sorted(t for t in meta_by_time if selected(t))
        all_times = sorted(meta_by_time)
        pos = {t: i for i, t in enumerate(all_times)}
        runs: list[list[int]] = []
        for t in times:
            if runs and pos[t] == pos[runs[-1][-1]] + 1:
                runs[-1].append(t)
            else:
                runs.append([t])
        import inspect

        new_api = "starting_at" in inspect.signature(reader.iter_messages).parameters  # mcap >= 1.6
        for run in runs:
            span = {"starting_at": run[0], "ending_at": run[-1]} if new_api else {"start_time": run[0], "end_time": run[-1] + 1}
            yield from reader.iter_messages(topics=wanted, log_time_order=True, **span)

    try:
        for schema, channel, message in messages():
            topic = channel.topic
            if topic in (depth_topic, mask_topic):
                n_depth += topic == depth_topic
                if not selected(int(message.log_time)):
                    continue
            msg = decode(schema, channel, message)
            if topic in tf_topics:
                tf.add(msg, message.log_time, static=(topic == static_topic and len(tf_topics) > 1))
                continue
            stamp = _msg_time(msg, message.log_time)
            if topic == calib_topic:
                calibs.append((stamp, msg))
            elif topic == mask_topic:
                masks[stamp] = decode_image(msg, f"{path}: {mask_topic}")
            else:
                depth = decode_image(msg, f"{path}: {depth_topic}")
                if depth.dtype != np.float32:
                    raise FuncGraspError(f"{path}: {depth_topic} has encoding {msg.encoding!r}, expected 32FC1 or 16UC1")
                pending.append((stamp, int(message.log_time), depth))
            yield from flush(final=False)
        yield from flush(final=True)
    except FuncGraspError:
        raise
    except Exception as exc:
        raise FuncGraspError(f"{path}: corrupt MCAP recording ({type(exc).__name__}: {str(exc)[:80]})") from None
    if pending:
        raise FuncGraspError(f"{path}: {len(pending)} depth image(s) on {depth_topic} have no {calib_topic} message")
    if n_depth == 0 and not filters:
        raise FuncGraspError(f"{path}: no messages on {depth_topic}")


# --------------------------------------------------------------------------------------------
# The index table beside a recording (artifacts/render/views.parquet)
# --------------------------------------------------------------------------------------------


def index_row(view: View, view_index: int) -> dict[str, Any]:
    """One ``views/v1`` row (a dict) for ``view`` at position ``view_index`` of its recording."""
    return {
        "view_index": int(view_index),
        "view_id": view.view_id,
        "object_id": view.object_id,
        "category": view.category,
        "split": view.split,
        "log_time_ns": int(view.log_time_ns),
        "T_world_cam": view.T_world_cam.reshape(-1).tolist(),
        "T_world_obj": None if view.T_world_obj is None else view.T_world_obj.reshape(-1).tolist(),
        "n_mask_pixels": int(view.mask.sum()) if view.mask is not None else 0,
        "n_valid_mask_pixels": int(view.valid().sum()) if view.mask is not None else 0,
        "K": view.K.reshape(-1).tolist(),
        "width": view.width,
        "height": view.height,
    }


def views_table(rows: Sequence[dict[str, Any]] | Sequence[View]):
    """A ``views/v1`` table from ``index_row`` dicts (or from Views, indexed in order)."""
    import pyarrow as pa

    rows = [index_row(r, i) if isinstance(r, View) else r for i, r in enumerate(rows)]
    return pa.Table.from_pylist(rows, schema=VIEWS_SCHEMA)


def read_view_index(path: str | Path):
    """Read ``views.parquet`` (``views/v1``), checked and cast (one-line error if missing/other)."""
    from fgcore.artifacts import read_table

    return read_table(path, VIEWS_SCHEMA)
