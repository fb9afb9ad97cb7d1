"""One recording file: an MCAP writer with the recorder's schemas, channels, metadata
and attachments, written so that a crash keeps every finished chunk.

The file begins with its header, schemas and channels, the ``qolo`` metadata and
the vehicle and profile files as attachments, flushed at once; messages then go
into chunks, each finished and written at :meth:`McapFile.flush` (the recorder
calls it every ``recorder.flush_period_s``) and fsynced when asked. Closing writes
the summary (indexes, statistics); a file cut short (SIGKILL, power cut) has no
summary and is read by :mod:`firmware_bridge.recorder.reader` chunk by chunk.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter

from firmware_bridge.recorder.files import (
    METADATA_NAME,
    PROFILE_ATTACHMENT,
    VEHICLE_ATTACHMENT,
    SessionInfo,
)
from firmware_bridge.recorder.schemas import MSGDEFS, TOPIC_TYPES

_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                "none": CompressionType.NONE}
LIBRARY = "qolo-hil flight recorder"


class McapFile:
    """One open recording file.

    Args:
        path: the file (created; an existing one is replaced).
        info: the session it belongs to; ``index``: its place in the session.
        chunk_bytes: uncompressed chunk size, bytes; ``compression``: zstd, lz4, none.
        fsync: fsync after each :meth:`flush`.
        opener: opens the file for writing (``open`` by default).

    Raises:
        OSError: the file cannot be created or its first records written.
    """

    def __init__(self, path: Path, info: SessionInfo, index: int, *, chunk_bytes: int,
                 compression: str = "zstd", fsync: bool = True,
                 opener: Callable[[Path], IO[bytes]] | None = None) -> None:
        self.path = path
        self.index = index
        self._fsync = fsync
        self._stream: IO[bytes] = (opener or _open)(path)
        try:
            self._w = McapWriter(self._stream, chunk_size=chunk_bytes,
                                 compression=_COMPRESSION[compression])
            self._w.start(profile="ros2", library=LIBRARY)
            schema_ids = {name: self._w.register_schema(name, "ros2msg", text.encode())
                          for name, text in MSGDEFS.items()}
            self.channels = {topic: self._w.register_channel(topic, "cdr", schema_ids[tname])
                             for topic, tname in TOPIC_TYPES.items()}
            self._w.add_metadata(METADATA_NAME, info.metadata(index))
            t0 = info.origin_unix_ns
            self._w.add_attachment(t0, t0, VEHICLE_ATTACHMENT, "application/yaml",
                                   info.vehicle_text.encode())
            self._w.add_attachment(t0, t0, PROFILE_ATTACHMENT, "application/yaml",
                                   info.profile_text.encode())
            self.flush()
        except BaseException:
            self._stream.close()
            raise
        self.messages = 0
        self._closed = False

    def write(self, topic: str, log_time_ns: int, data: bytes, sequence: int = 0) -> None:
        """One message (``log_time_ns``: Unix ns). Raises OSError (disk full...)."""
        self._w.add_message(self.channels[topic], log_time_ns, data, log_time_ns, sequence)
        self.messages += 1

    def flush(self) -> None:
        """Finish the chunk in progress and write it (fsynced if asked). Raises OSError."""
        self._w.flush()
        if self._fsync:
            os.fsync(self._stream.fileno())

    def size(self) -> int:
        """Bytes written so far."""
        return int(self._stream.tell())

    def close(self) -> None:
        """Write the summary and close (safe to call twice). Raises OSError."""
        if self._closed:
            return
        self._closed = True
        try:
            self._w.finish()
            self._stream.flush()
            if self._fsync:
                os.fsync(self._stream.fileno())
        finally:
            self._stream.close()

    def abandon(self) -> None:
        """Close without a summary (after a failed write: what was written stays readable)."""
        if self._closed:
            return
        self._closed = True
        try:
            self._stream.close()
        except OSError:
            pass


def _open(path: Path) -> Any:
    return path.open("wb")


__all__ = ["LIBRARY", "McapFile"]
