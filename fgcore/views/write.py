"""Writing Views as an MCAP camera recording (the format in ``fgcore.views``): ``write_views``.

Foxglove messages (``foxglove.messages``) and the MCAP writer are imported when writing starts.
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterable

import numpy as np

from fgcore.artifacts import atomic_path
from fgcore.errors import FuncGraspError
from fgcore.lazy import lazy
from fgcore.transforms import matrix_to_quat
from fgcore.views.view import DEPTH_ENCODINGS, FORMAT_VERSION, RECORDING_METADATA, VIEW_METADATA, VIEW_PERIOD_NS, View, encode_depth
from fgcore.viz.mcap_out import McapOut

messages = lazy("foxglove.messages")
ndimage = lazy("scipy.ndimage")


def _stamp(ns: int):
    """Log time (ns) -> foxglove ``Timestamp``."""
    return messages.Timestamp(sec=int(ns // 1_000_000_000), nsec=int(ns % 1_000_000_000))


def _transform(ns: int, parent: str, child: str, T: np.ndarray):
    """(4, 4) ``T_parent_child`` at ``ns`` -> foxglove ``FrameTransform`` (quaternion x, y, z, w)."""
    q = matrix_to_quat(T[:3, :3])
    t = T[:3, 3]
    return messages.FrameTransform(
        timestamp=_stamp(ns),
        parent_frame_id=parent,
        child_frame_id=child,
        translation=messages.Vector3(x=float(t[0]), y=float(t[1]), z=float(t[2])),
        rotation=messages.Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])),
    )


def depth_near_mask(depth: np.ndarray, mask: np.ndarray, margin_px: int) -> np.ndarray:
    """(H, W) depth -> a copy that keeps the pixels within ``margin_px`` (Chebyshev distance) of
    the (H, W) bool ``mask`` and is 0 (no return) elsewhere; the input is not modified."""
    keep = np.asarray(mask, bool)
    if margin_px > 0:
        keep = ndimage.maximum_filter(keep, size=2 * int(margin_px) + 1, mode="constant", cval=False)
    return np.where(keep, depth, np.zeros((), depth.dtype))


def _view_metadata(view: View, t: int) -> dict[str, str]:
    """The ``funcgrasp.view`` record of a view logged at ``t`` ns: ids and exact pose copies."""
    meta = {"view_id": view.view_id, "log_time_ns": str(t), "T_world_cam": _pose_text(view.T_world_cam)}
    if view.T_world_obj is not None:
        meta["T_world_obj"] = _pose_text(view.T_world_obj)
    for key in ("object_id", "category", "split"):
        if getattr(view, key) is not None:
            meta[key] = getattr(view, key)
    return meta


def _pose_text(T: np.ndarray) -> str:
    """(4, 4) -> JSON list of 16 floats written with repr (float64 round-trips exactly)."""
    return "[" + ", ".join(repr(float(x)) for x in np.asarray(T, dtype=np.float64).reshape(-1)) + "]"


def write_views(
    path: str | Path,
    views: Iterable[View],
    *,
    topic_prefix: str = "/camera",
    depth_encoding: str = "32FC1",
    depth_margin_px: int = -1,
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
    depth_margin_px : >= 0: of a view with a mask, keep the depth within this many pixels of the
        mask (``depth_near_mask``) and write 0 (no return) elsewhere; -1: the whole frame. The
        recording's metadata says which (``depth_region``).
    world_frame, object_frame : frame names on /tf (parent, and the object's child frame).

    Bytes depend only on the inputs: explicit log times, fixed compression, no wall-clock time.
    """
    if depth_encoding not in DEPTH_ENCODINGS:
        raise FuncGraspError(f"depth_encoding: expected one of {', '.join(DEPTH_ENCODINGS)}, got {depth_encoding!r}")
    path = Path(path)
    n = 0
    last = -1
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        out = McapOut(fh)
        region = "frame" if depth_margin_px < 0 else f"mask+{int(depth_margin_px)}px"
        out.metadata(RECORDING_METADATA, {"format": FORMAT_VERSION, "topic_prefix": topic_prefix, "world_frame": world_frame,
                                          "object_frame": object_frame, "depth_region": region})
        # Register channels in a fixed order so channel ids do not depend on which views come first.
        out.channel("/tf", messages.FrameTransforms)
        out.channel(f"{topic_prefix}/calibration", messages.CameraCalibration)
        out.channel(f"{topic_prefix}/mask", messages.RawImage)
        out.channel(f"{topic_prefix}/depth", messages.RawImage)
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
            out.write("/tf", messages.FrameTransforms(transforms=tfs), t)
            K = view.K
            P = [K[0, 0], 0.0, K[0, 2], 0.0, 0.0, K[1, 1], K[1, 2], 0.0, 0.0, 0.0, 1.0, 0.0]
            out.write(
                f"{topic_prefix}/calibration",
                messages.CameraCalibration(
                    timestamp=_stamp(t), frame_id=fid, width=w, height=h, distortion_model="rational_polynomial" if len(view.D) == 8 else "plumb_bob",
                    D=list(view.D) or [0.0] * 5, K=[float(x) for x in K.reshape(-1)], R=[1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0], P=[float(x) for x in P],
                ),
                t,
            )
            if view.mask is not None:
                m = np.where(view.mask, 255, 0).astype(np.uint8)
                mask_msg = messages.RawImage(timestamp=_stamp(t), frame_id=fid, width=w, height=h, encoding="mono8", step=w, data=m.tobytes())
                out.write(f"{topic_prefix}/mask", mask_msg, t)
            depth = view.depth if depth_margin_px < 0 or view.mask is None else depth_near_mask(view.depth, view.mask, depth_margin_px)
            data, step = encode_depth(depth, depth_encoding)
            depth_msg = messages.RawImage(timestamp=_stamp(t), frame_id=fid, width=w, height=h, encoding=depth_encoding, step=step, data=data)
            out.write(f"{topic_prefix}/depth", depth_msg, t)
            out.metadata(VIEW_METADATA, _view_metadata(view, t))
            n += 1
        out.finish()
    return n
