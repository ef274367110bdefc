"""MCAP scene files for Foxglove: point clouds, meshes, grippers, frame transforms.

Every stage that outputs something to look at in 3D writes it with :class:`SceneWriter`::

    from fgcore.viz.scene import SceneWriter
    with SceneWriter("artifacts/x/scene.mcap") as sw:
        sw.transform("world", "object", T_world_obj, log_time_ns=0)
        sw.mesh("/scene", "object", mesh.vertices, mesh.faces, color=(0.7, 0.7, 0.7, 1), frame_id="object")
        sw.grippers("/scene", "grasps", T_obj_gripper, widths, colors=success_colors(ok, n), frame_id="object")
        sw.point_cloud("/points", cloud, frame_id="camera", color=(0.2, 0.4, 1.0, 1.0))

Topics: SceneUpdate topics of the caller's choosing (``/scene`` by default), PointCloud topics,
and ``/tf`` (FrameTransforms). Items are buffered and written at close, ordered by log time, then
by the order they were added, so the same calls give byte-identical files; the file appears
atomically. Colours are RGBA floats in [0, 1], one (4,) for all or (N, 4) per item.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from fgcore.artifacts import atomic_path
from fgcore.lazy import lazy
from fgcore.views import matrix_to_quat
from fgcore.viz.mcap_out import McapOut
from fgcore.viz.wire import gripper_segments

messages = lazy("foxglove.messages")

DEFAULT_TOPIC = "/scene"
"""Default SceneUpdate topic."""


def _colors(color, n: int, default=(0.7, 0.7, 0.7, 1.0)) -> np.ndarray:
    """Colour argument -> (n, 4) float64 RGBA; accepts None, (3,), (4,), (n, 3) or (n, 4)."""
    c = np.asarray(default if color is None else color, dtype=np.float64)
    if c.ndim == 1:
        c = np.tile(c, (n, 1))
    if c.shape[0] != n:
        raise ValueError(f"colors: expected {n} rows, got {c.shape[0]}")
    if c.shape[1] == 3:
        c = np.concatenate([c, np.ones((n, 1))], axis=1)
    return np.clip(c, 0.0, 1.0)


def _stamp(ns: int):
    return messages.Timestamp(sec=int(ns // 1_000_000_000), nsec=int(ns % 1_000_000_000))


def _pose(T: np.ndarray | None):
    T = np.eye(4) if T is None else np.asarray(T, dtype=np.float64)
    q = matrix_to_quat(T[:3, :3])
    return messages.Pose(
        position=messages.Vector3(x=float(T[0, 3]), y=float(T[1, 3]), z=float(T[2, 3])),
        orientation=messages.Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])),
    )


def _color(c):
    return messages.Color(r=float(c[0]), g=float(c[1]), b=float(c[2]), a=float(c[3]))


def _points(p: np.ndarray):
    return [messages.Point3(x=float(x), y=float(y), z=float(z)) for x, y, z in np.asarray(p, dtype=np.float64)]


def _metadata(meta: dict | None):
    return [messages.KeyValuePair(key=str(k), value=str(v)) for k, v in sorted((meta or {}).items())]


class SceneWriter:
    """Buffer scene items and write them as one MCAP file on ``close`` (atomic, deterministic).

    Parameters
    ----------
    path : the ``.mcap`` file to write.
    metadata : optional {key: value} written as a ``funcgrasp.scene`` metadata record.
    """

    def __init__(self, path: str | Path, metadata: dict | None = None) -> None:
        self.path = Path(path)
        self._items: list[tuple[int, int, str, object]] = []  # (log_time, order, topic, message)
        self._entities: dict[tuple[int, str], list] = {}
        self._meta = dict(metadata or {})
        self._closed = False

    # -- context manager ------------------------------------------------------------------
    def __enter__(self) -> "SceneWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()

    # -- items ---------------------------------------------------------------------------
    def _add(self, topic: str, msg, log_time_ns: int) -> None:
        self._items.append((int(log_time_ns), len(self._items), topic, msg))

    def _entity(self, topic: str, log_time_ns: int, **kwargs) -> None:
        key = (int(log_time_ns), topic)
        if key not in self._entities:
            self._entities[key] = []
            self._add(topic, key, log_time_ns)  # slot filled with the SceneUpdate at close
        self._entities[key].append(messages.SceneEntity(timestamp=_stamp(log_time_ns), **kwargs))

    def transform(self, parent: str, child: str, T_parent_child: np.ndarray, log_time_ns: int = 0, topic: str = "/tf") -> None:
        """A frame transform (4, 4) ``T_parent_child`` on ``topic`` (FrameTransforms)."""
        T = np.asarray(T_parent_child, dtype=np.float64)
        q = matrix_to_quat(T[:3, :3])
        tf = messages.FrameTransform(
            timestamp=_stamp(log_time_ns), parent_frame_id=parent, child_frame_id=child,
            translation=messages.Vector3(x=float(T[0, 3]), y=float(T[1, 3]), z=float(T[2, 3])),
            rotation=messages.Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])),
        )
        self._add(topic, messages.FrameTransforms(transforms=[tf]), log_time_ns)

    def point_cloud(
        self,
        topic: str,
        points: np.ndarray,
        *,
        colors=None,
        frame_id: str = "world",
        log_time_ns: int = 0,
        pose: np.ndarray | None = None,
    ) -> None:
        """A foxglove PointCloud of (N, 3) points with rgba colours (one (4,) or (N, 4) in [0, 1])."""
        pts = np.asarray(points, dtype=np.float32).reshape(-1, 3)
        rgba = (_colors(colors, len(pts), default=(0.2, 0.45, 1.0, 1.0)) * 255.0 + 0.5).astype(np.uint8)
        rec = np.zeros(len(pts), dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("rgba", "u1", (4,))])
        rec["x"], rec["y"], rec["z"], rec["rgba"] = pts[:, 0], pts[:, 1], pts[:, 2], rgba
        F32, U8 = messages.PackedElementFieldNumericType.Float32, messages.PackedElementFieldNumericType.Uint8
        fields = [messages.PackedElementField(name=n, offset=4 * i, type=F32) for i, n in enumerate("xyz")]
        fields += [messages.PackedElementField(name=n, offset=12 + i, type=U8) for i, n in enumerate(("red", "green", "blue", "alpha"))]
        msg = messages.PointCloud(timestamp=_stamp(log_time_ns), frame_id=frame_id, pose=_pose(pose), point_stride=16, fields=fields, data=rec.tobytes())
        self._add(topic, msg, log_time_ns)

    def mesh(
        self,
        topic: str,
        entity_id: str,
        vertices: np.ndarray,
        faces: np.ndarray,
        *,
        color=(0.7, 0.7, 0.7, 1.0),
        frame_id: str = "world",
        log_time_ns: int = 0,
        pose: np.ndarray | None = None,
        metadata: dict | None = None,
    ) -> None:
        """A triangle mesh entity: (V, 3) vertices, (F, 3) int faces, one RGBA colour."""
        v = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
        f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
        if len(f) and (f.min() < 0 or f.max() >= len(v)):
            raise ValueError(f"mesh {entity_id}: face index out of range")
        tri = messages.TriangleListPrimitive(pose=_pose(pose), points=_points(v), color=_color(_colors(color, 1)[0]), indices=[int(i) for i in f.reshape(-1)])
        self._entity(topic, log_time_ns, frame_id=frame_id, id=entity_id, triangles=[tri], metadata=_metadata(metadata))

    def grippers(
        self,
        topic: str,
        entity_id: str,
        T_frame_gripper: np.ndarray,
        widths: np.ndarray | float | None = None,
        *,
        colors=None,
        frame_id: str = "world",
        log_time_ns: int = 0,
        thickness: float = 1.5,
        per_grasp: bool = False,
        metadata: Sequence[dict] | dict | None = None,
    ) -> None:
        """Grippers as a LINE_LIST wire model (fgcore.viz.wire) in the panda frame.

        Parameters
        ----------
        T_frame_gripper : (N, 4, 4) poses in ``frame_id``.
        widths : (N,) or scalar openings (m); None = fully open.
        colors : (4,) or (N, 4) RGBA (e.g. ``wire.success_colors``).
        thickness : line thickness in pixels (scale invariant).
        per_grasp : one entity per grasp (ids ``<entity_id>/<i>``, selectable in Foxglove) instead
            of one entity for all; ``metadata`` may then be a list of per-grasp dicts.
        """
        seg = gripper_segments(T_frame_gripper, widths)  # (N, 4, 2, 3)
        n = len(seg)
        rgba = _colors(colors, n, default=(0.55, 0.55, 0.55, 1.0))
        if not per_grasp:
            cols = np.repeat(rgba, 8, axis=0)
            line = messages.LinePrimitive(
                type=messages.LinePrimitiveLineType.LineList, pose=_pose(None), thickness=float(thickness), scale_invariant=True,
                points=_points(seg.reshape(-1, 3)), colors=[_color(c) for c in cols],
            )
            meta = metadata if isinstance(metadata, dict) else {"n_grasps": n}
            self._entity(topic, log_time_ns, frame_id=frame_id, id=entity_id, lines=[line], metadata=_metadata(meta))
            return
        for i in range(n):
            line = messages.LinePrimitive(
                type=messages.LinePrimitiveLineType.LineList, pose=_pose(None), thickness=float(thickness), scale_invariant=True,
                points=_points(seg[i].reshape(-1, 3)), color=_color(rgba[i]),
            )
            meta = metadata[i] if isinstance(metadata, (list, tuple)) else metadata
            self._entity(topic, log_time_ns, frame_id=frame_id, id=f"{entity_id}/{i}", lines=[line], metadata=_metadata(meta))

    def spheres(
        self,
        topic: str,
        entity_id: str,
        centres: np.ndarray,
        radii: np.ndarray | float,
        *,
        colors=None,
        frame_id: str = "world",
        log_time_ns: int = 0,
    ) -> None:
        """Spheres (e.g. sphere primitives): (N, 3) centres, (N,) or scalar radii, colours."""
        c = np.asarray(centres, dtype=np.float64).reshape(-1, 3)
        r = np.broadcast_to(np.asarray(radii, dtype=np.float64), (len(c),))
        rgba = _colors(colors, len(c), default=(1.0, 0.55, 0.1, 0.6))
        prims = []
        for i in range(len(c)):
            if not np.isfinite(c[i]).all():
                continue
            T = np.eye(4)
            T[:3, 3] = c[i]
            d = float(2 * r[i])
            prims.append(messages.SpherePrimitive(pose=_pose(T), size=messages.Vector3(x=d, y=d, z=d), color=_color(rgba[i])))
        self._entity(topic, log_time_ns, frame_id=frame_id, id=entity_id, spheres=prims)

    # -- output ----------------------------------------------------------------------------
    def close(self) -> Path:
        """Write the file (atomically) and return its path; later calls do nothing."""
        if self._closed:
            return self.path
        self._closed = True
        with atomic_path(self.path) as tmp, open(tmp, "wb") as fh:
            out = McapOut(fh)
            if self._meta:
                out.metadata("funcgrasp.scene", self._meta)
            for t, _, topic, msg in sorted(self._items, key=lambda x: (x[0], x[1])):
                if isinstance(msg, tuple):
                    msg = messages.SceneUpdate(entities=self._entities[msg])
                out.write(topic, msg, t)
            out.finish()
        return self.path


def read_scene_counts(path: str | Path) -> dict[str, int]:
    """{topic: number of entities (SceneUpdate) or messages (other types)} of a scene MCAP.

    A small reader for tests and sanity checks; uses the ``mcap`` reader with protobuf decoding.
    """
    counts: dict[str, int] = {}
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        for schema, channel, message, msg in reader.iter_decoded_messages():
            n = len(msg.entities) if schema.name == "foxglove.SceneUpdate" else 1
            counts[channel.topic] = counts.get(channel.topic, 0) + n
    return counts

