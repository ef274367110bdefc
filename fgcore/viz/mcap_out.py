"""A deterministic MCAP writer for Foxglove protobuf messages (``mcap`` package writer).

Bytes depend only on what is written: fixed library string, zstd chunks, caller-given log
times, per-topic sequence numbers, and channels registered in the caller's order.
"""

from __future__ import annotations

from collections import defaultdict
from typing import BinaryIO

from fgcore.lazy import lazy

mcap_writer = lazy("mcap.writer")

LIBRARY = "funcgrasp"
"""Library string in the MCAP header (no version numbers, so bytes do not change with them)."""


class McapOut:
    """Write Foxglove SDK messages (anything with ``encode()`` and ``get_schema()``) to a stream.

    Parameters
    ----------
    stream : a binary, seekable file object.
    chunk_size : target uncompressed chunk size in bytes.
    """

    def __init__(self, stream: BinaryIO, chunk_size: int = 4 * 1024 * 1024) -> None:
        self.writer = mcap_writer.Writer(stream, compression=mcap_writer.CompressionType.ZSTD, chunk_size=chunk_size)
        self.writer.start(profile="", library=LIBRARY)
        self.schemas: dict[str, int] = {}
        self.channels: dict[str, int] = {}
        self.sequence: dict[str, int] = defaultdict(int)

    def channel(self, topic: str, msg_cls) -> int:
        """Register (once) and return the channel id of ``topic`` carrying ``msg_cls`` messages."""
        if topic not in self.channels:
            s = msg_cls.get_schema()
            if s.name not in self.schemas:
                self.schemas[s.name] = self.writer.register_schema(s.name, s.encoding, s.data)
            self.channels[topic] = self.writer.register_channel(topic, "protobuf", self.schemas[s.name])
        return self.channels[topic]

    def write(self, topic: str, msg, log_time_ns: int) -> None:
        """Write one message at ``log_time_ns`` (also its publish time)."""
        cid = self.channel(topic, type(msg))
        t = int(log_time_ns)
        self.writer.add_message(cid, log_time=t, data=msg.encode(), publish_time=t, sequence=self.sequence[topic])
        self.sequence[topic] += 1

    def metadata(self, name: str, data: dict[str, object]) -> None:
        """Write a metadata record (values converted to str)."""
        self.writer.add_metadata(name, {str(k): str(v) for k, v in data.items()})

    def finish(self) -> None:
        """Write the summary and footer."""
        self.writer.finish()
