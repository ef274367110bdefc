"""Reading an MCAP camera recording (ours or a user's) as Views: ``read_views``.

``_read`` opens the file (``_Recording``: summary, ``funcgrasp.view`` metadata, decoders, the
chunks to read under view filters), checks the topics (``_check_topics``), and feeds the messages
in log-time order to a ``_Matcher``, which matches depth, mask and calibration by header timestamp,
resolves the camera and object poses from the tf topics (``fgcore.views.tf_buffer``) and the exact
metadata copies, and builds each View. mcap and its decoders are imported when reading starts.
"""

from __future__ import annotations

import dataclasses
import inspect
import json
import logging
from pathlib import Path
from typing import Any, Iterable, Iterator, Sequence

import numpy as np

from fgcore.errors import FuncGraspError
from fgcore.lazy import lazy, loaded
from fgcore.views.decode import _frame_id, _json_decoder_factory, _msg_time, decode_image
from fgcore.views.tf_buffer import _TfBuffer
from fgcore.views.view import VIEW_METADATA, View

log = logging.getLogger("fgcore.views")  # the package's name, as before the split into modules

mcap_exceptions = lazy("mcap.exceptions")
mcap_reader = lazy("mcap.reader")
mcap_protobuf_decoder = lazy("mcap_protobuf.decoder")
mcap_ros2_decoder = lazy("mcap_ros2.decoder")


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


class _Recording:
    """An open MCAP recording: its reader and decoders, channel topics, the ``funcgrasp.view``
    metadata by log time (ours), and the view filters (metadata key -> allowed values)."""

    def __init__(self, path: Path, reader: Any, factories: list, topics: set[str], meta_by_time: dict[int, dict[str, str]],
                 filters: dict[str, set[str]]) -> None:
        self.path = path
        self.reader = reader
        self.factories = factories
        self.topics = topics
        self.meta_by_time = meta_by_time
        self.filters = filters
        self.decoders: dict[int, Any] = {}  # channel id -> decoder

    @classmethod
    def open(cls, fh, path: Path, filters: dict[str, set[str]]) -> _Recording:
        """Read the summary and metadata of the open file ``fh`` (one-line error if not MCAP)."""
        for module in (mcap_exceptions, mcap_reader, mcap_protobuf_decoder):
            loaded(module)  # before the try: a missing mcap or mcap_protobuf is an ImportError, not "not readable"
        try:
            factories = [mcap_protobuf_decoder.DecoderFactory(), _json_decoder_factory()]
            try:  # ROS 2 (cdr) recordings, e.g. the Azure Kinect ROS driver's, when mcap-ros2-support is installed
                factories.append(mcap_ros2_decoder.DecoderFactory())
            except ImportError:  # pragma: no cover
                pass
            reader = mcap_reader.make_reader(fh, decoder_factories=factories)
            summary = reader.get_summary()
            if summary is None:
                raise mcap_exceptions.McapError("no summary section")
            topics = {c.topic for c in summary.channels.values()}
            meta_by_time: dict[int, dict[str, str]] = {}
            for m in reader.iter_metadata():
                if m.name == VIEW_METADATA and "log_time_ns" in m.metadata:
                    meta_by_time[int(m.metadata["log_time_ns"])] = dict(m.metadata)
        except FuncGraspError:
            raise
        except Exception as exc:  # mcap raises many types on corrupt input
            raise FuncGraspError(f"{path}: not a readable MCAP recording ({type(exc).__name__}: {str(exc)[:80]})") from None
        return cls(path, reader, factories, topics, meta_by_time, filters)

    def selected(self, log_time: int, msg_time: int | None = None) -> bool:
        """Whether the view at ``log_time`` passes the filters (always, without filters)."""
        if not self.filters:
            return True
        meta = self.meta_by_time.get(log_time) or (self.meta_by_time.get(msg_time) if msg_time is not None else None) or {}
        return all(meta.get(k) in allowed for k, allowed in self.filters.items())

    def decode(self, schema: Any, channel: Any, message: Any) -> Any:
        """The decoded message, by the first factory with a decoder for its channel (cached per channel)."""
        dec = self.decoders.get(channel.id)
        if dec is None:
            for f in self.factories:
                dec = f.decoder_for(channel.message_encoding, schema)
                if dec is not None:
                    break
            if dec is None:
                raise FuncGraspError(f"{self.path}: cannot decode {channel.topic!r} ({channel.message_encoding}, schema {getattr(schema, 'name', None)!r})")
            self.decoders[channel.id] = dec
        return dec(message.data)

    def messages(self, wanted: list[str]) -> Iterator[tuple[Any, Any, Any]]:
        """(schema, channel, message) on the ``wanted`` topics in log-time order; with filters,
        only the chunks of runs of consecutive selected views (our recordings)."""
        reader = self.reader
        if not self.filters:
            yield from reader.iter_messages(topics=wanted, log_time_order=True)
            return
        # our recordings: read only the chunks of runs of consecutive selected views
        times = sorted(t for t in self.meta_by_time if self.selected(t))
        all_times = sorted(self.meta_by_time)
        pos = {t: i for i, t in enumerate(all_times)}
        runs: list[list[int]] = []
        for t in times:
            if runs and pos[t] == pos[runs[-1][-1]] + 1:
                runs[-1].append(t)
            else:
                runs.append([t])
        new_api = "starting_at" in inspect.signature(reader.iter_messages).parameters  # mcap >= 1.6
        for run in runs:
            span = {"starting_at": run[0], "ending_at": run[-1]} if new_api else {"start_time": run[0], "end_time": run[-1] + 1}
            yield from reader.iter_messages(topics=wanted, log_time_order=True, **span)


@dataclasses.dataclass
class _Topics:
    """The topics read: ``wanted`` = depth, calibration, mask (if recorded), the tf topics present."""

    depth: str
    mask: str
    calib: str
    tf: tuple[str, ...]  # as given; the last one is static when more than one is given
    has_mask: bool
    wanted: list[str]
    static: str | None


def _check_topics(path: Path, topics: set[str], depth_topic: str, mask_topic: str, calib_topic: str, tf_topics: tuple[str, ...]) -> _Topics:
    """The topics to read from a recording with channel ``topics`` (error if no depth or calibration topic)."""
    if depth_topic not in topics:
        raise FuncGraspError(f"{path}: no depth topic {depth_topic!r} (topics: {', '.join(sorted(topics)) or 'none'})")
    if calib_topic not in topics:
        raise FuncGraspError(f"{path}: no calibration topic {calib_topic!r} (topics: {', '.join(sorted(topics)) or 'none'})")
    has_mask = mask_topic in topics
    wanted = [depth_topic, calib_topic] + ([mask_topic] if has_mask else []) + [t for t in tf_topics if t in topics]
    static_topic = tf_topics[-1] if tf_topics else None
    return _Topics(depth_topic, mask_topic, calib_topic, tf_topics, has_mask, wanted, static_topic)


class _Matcher:
    """Depth images waiting for their calibration and mask (matched by header timestamp) -> Views.

    Calibrations are kept in arrival order, masks by stamp until their depth image becomes a View;
    poses come from the transforms in ``tf`` and the exact copies in the view metadata.
    """

    def __init__(self, path: Path, topics: _Topics, meta_by_time: dict[int, dict[str, str]], world_frame: str, object_frame: str) -> None:
        self.path = path
        self.topics = topics
        self.meta_by_time = meta_by_time
        self.world_frame = world_frame
        self.object_frame = object_frame
        self.tf = _TfBuffer()
        self.calibs: list[tuple[int, Any]] = []  # (stamp, msg) in arrival order
        self.masks: dict[int, np.ndarray] = {}
        self.pending: list[tuple[int, int, np.ndarray]] = []  # (stamp, log_time, depth) waiting for mask/calibration
        self.count = 0  # views made so far

    def add(self, msg: Any, topic: str, log_time: int) -> None:
        """File a decoded calibration, mask or depth message (not a transform) under its header stamp."""
        t = self.topics
        stamp = _msg_time(msg, log_time)
        if topic == t.calib:
            self.calibs.append((stamp, msg))
        elif topic == t.mask:
            self.masks[stamp] = decode_image(msg, f"{self.path}: {t.mask}")
        else:
            depth = decode_image(msg, f"{self.path}: {t.depth}")
            if depth.dtype != np.float32:
                raise FuncGraspError(f"{self.path}: {t.depth} has encoding {msg.encoding!r}, expected 32FC1 or 16UC1")
            self.pending.append((stamp, int(log_time), depth))

    def flush(self, final: bool) -> Iterator[View]:
        """Yield the pending depth images that can be made Views now (``final``: at the end of the file)."""
        keep = []
        for stamp, log_time, depth in self.pending:
            v = self.make(stamp, log_time, depth, self.masks.get(stamp), final)
            if v is None:
                keep.append((stamp, log_time, depth))
            else:
                self.masks.pop(stamp, None)
                yield v
        self.pending[:] = keep

    def _calibration(self, stamp: int, final: bool) -> Any:
        """The latest calibration at ``stamp``, else the latest before it, else (``final``) the first; or None."""
        calibs = self.calibs
        cal = next((c for s, c in reversed(calibs) if s == stamp), None)
        if cal is None:
            before = [c for s, c in calibs if s <= stamp]
            cal = before[-1] if before else (calibs[0][1] if final and calibs else None)
        return cal

    def _distortion(self, cal: Any) -> tuple[float, ...]:
        """``cal``'s lens distortion as a View's ``D``: () when none or all zero; plumb_bob (4 or 5
        numbers) and rational_polynomial (8) are read, other models are a one-line error."""
        Dv = [float(x) for x in (getattr(cal, "D", None) or getattr(cal, "d", None) or [])]
        if not any(Dv):
            return ()
        model = (getattr(cal, "distortion_model", "") or "plumb_bob").strip().lower()
        if model not in ("plumb_bob", "rational_polynomial") or len(Dv) not in (4, 5, 8) or not np.isfinite(Dv).all():
            raise FuncGraspError(f"{self.path}: {self.topics.calib} has distortion_model {model!r} with {len(Dv)} D values "
                                 "(supported: plumb_bob with 4 or 5, rational_polynomial with 8, finite)")
        return tuple(Dv)

    def _intrinsics(self, cal: Any, depth: np.ndarray, mask: np.ndarray | None) -> list:
        """The 9 row-major K values of ``cal``, checked, and the image sizes checked against it."""
        t = self.topics
        h, w = depth.shape
        if (int(cal.width or w), int(cal.height or h)) != (w, h):
            raise FuncGraspError(f"{self.path}: {t.calib} is {cal.width}x{cal.height} but {t.depth} is {w}x{h}")
        if mask is not None and mask.shape != depth.shape:
            raise FuncGraspError(f"{self.path}: {t.mask} is {mask.shape[1]}x{mask.shape[0]} but {t.depth} is {w}x{h}")
        Kv = list(getattr(cal, "K", None) or getattr(cal, "k", None) or [])
        if len(Kv) != 9 or not np.isfinite(Kv).all() or Kv[0] <= 0 or Kv[4] <= 0:
            raise FuncGraspError(f"{self.path}: {t.calib} has no valid K (expected 9 finite values, fx, fy > 0)")
        return Kv

    def _poses(self, frame: str, stamp: int, meta: dict[str, str]) -> tuple[np.ndarray, np.ndarray | None]:
        """(4, 4) ``T_world_cam`` (identity without a tf chain) and ``T_world_obj`` (or None) at ``stamp``."""
        T_wc = self.tf.lookup(self.world_frame, frame, stamp)
        if T_wc is None:
            T_wc = np.eye(4)
        T_wo = self.tf.lookup(self.world_frame, self.object_frame, stamp) if self.object_frame else None
        return _exact_pose(meta, "T_world_cam", T_wc), _exact_pose(meta, "T_world_obj", T_wo)

    def make(self, stamp: int, log_time: int, depth: np.ndarray, mask: np.ndarray | None, final: bool) -> View | None:
        """The View of a depth image, or None while its calibration (or, unless ``final``, its mask) is missing."""
        cal = self._calibration(stamp, final)
        if cal is None:
            return None
        has_mask = self.topics.has_mask
        if has_mask and mask is None and not final:
            return None
        Kv = self._intrinsics(cal, depth, mask)
        frame = _frame_id(cal) or "camera"
        meta = self.meta_by_time.get(log_time) or self.meta_by_time.get(stamp) or {}
        T_wc, T_wo = self._poses(frame, stamp, meta)
        if has_mask and mask is None:
            log.warning("%s: no %s message matches depth at %d ns; mask is None", self.path, self.topics.mask, stamp)
        view = View(
            view_id=meta.get("view_id") or f"view_{self.count:06d}",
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
            D=self._distortion(cal),
        )
        self.count += 1
        return view


def _read(fh, path, depth_topic, mask_topic, calib_topic, tf_topics, world_frame, object_frame, filters) -> Iterator[View]:
    """The views of the open recording ``fh``, in depth-message order (``read_views``' reader)."""
    rec = _Recording.open(fh, path, filters)
    topics = _check_topics(path, rec.topics, depth_topic, mask_topic, calib_topic, tf_topics)
    matcher = _Matcher(path, topics, rec.meta_by_time, world_frame, object_frame)
    n_depth = 0
    try:
        for schema, channel, message in rec.messages(topics.wanted):
            topic = channel.topic
            if topic in (depth_topic, mask_topic):
                n_depth += topic == depth_topic
                if not rec.selected(int(message.log_time)):
                    continue
            msg = rec.decode(schema, channel, message)
            if topic in tf_topics:
                matcher.tf.add(msg, message.log_time, static=(topic == topics.static and len(tf_topics) > 1))
                continue
            matcher.add(msg, topic, message.log_time)
            yield from matcher.flush(final=False)
        yield from matcher.flush(final=True)
    except FuncGraspError:
        raise
    except Exception as exc:
        raise FuncGraspError(f"{path}: corrupt MCAP recording ({type(exc).__name__}: {str(exc)[:80]})") from None
    if matcher.pending:
        raise FuncGraspError(f"{path}: {len(matcher.pending)} depth image(s) on {depth_topic} have no {calib_topic} message")
    if n_depth == 0 and not filters:
        raise FuncGraspError(f"{path}: no messages on {depth_topic}")
