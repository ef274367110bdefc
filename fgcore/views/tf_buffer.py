"""The transform buffer: FrameTransform(s) from the tf topics, looked up through the tf tree.

Edges are (parent, child) with ``T_parent_child`` over time (header stamp; static ones at all
times); ``lookup(target, source, t)`` chains edges along the tree path to ``T_target_source``.
"""

from __future__ import annotations

import bisect
from collections import defaultdict, deque
from typing import Any

import numpy as np

from fgcore.transforms import invert
from fgcore.views.decode import _frame_id, _msg_time
from fgcore.views.view import pose_from_tq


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
                T = invert(E) @ T
            f = p
        return T
