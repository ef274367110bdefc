"""Decoding recorded messages: Foxglove (protobuf or JSON encoding) and ROS 2 messages.

Field access is by attribute on whichever message class decoded it (``_Obj`` for JSON), so the
same code reads Foxglove ``timestamp``/``frame_id`` and ROS ``header.stamp``/``header.frame_id``.
mcap is imported when a JSON decoder is made.
"""

from __future__ import annotations

import base64
import json
from typing import Any

import numpy as np

from fgcore.errors import FuncGraspError
from fgcore.lazy import lazy

mcap_decoder = lazy("mcap.decoder")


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
    class JsonDecoderFactory(mcap_decoder.DecoderFactory):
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
        # mm / 1000 in float32: bit-identical to depth quantised as round(d * 1000) / 1000 in float32
        # (the render's quantize_mm), so 16UC1 stores such depth losslessly
        return (img.astype(np.float32) / np.float32(1000.0)).astype(np.float32)
    return img.astype(np.uint8)
