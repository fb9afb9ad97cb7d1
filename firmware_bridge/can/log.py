"""CAN traffic logs in python-can formats that other tools read.

:class:`CanLog` writes every frame it is given (the drive protocol calls it for
each frame it sends and receives) with python-can's writers, chosen by suffix:

* ``.blf`` - Vector binary logging format (:class:`can.BLFWriter`),
* ``.asc`` - Vector ASCII (:class:`can.ASCWriter`),
* ``.log`` - candump ``-L`` text (:class:`can.CanutilsLogWriter`), which
  ``cantools decode`` reads directly.

Frames are written with the timestamp they carry; the drive protocol sets it to
the run time in seconds (``now_ns / 1e9``), so a simulated run's log is the same
on every run. The ASC ``date`` header is derived from that run time too
(1970-01-01 plus the first frame's time) instead of the wall clock. Read a log
back with :class:`can.LogReader`, replay it with ``python -m can.player``,
decode it with ``cantools decode`` and the generation's ``odrive/odrive_cansimple_<gen>.dbc``.
"""

from __future__ import annotations

from datetime import datetime, timedelta
from pathlib import Path
from types import TracebackType
from typing import Any, Self

import can

from firmware_bridge.errors import CanLinkError, ConfigError

SUFFIXES = (".blf", ".asc", ".log")
#: zlib level of BLF containers: 1 writes a frame in ~1.4 µs against ~2.0 µs at
#: zlib's default (6), for a file about 12 % larger
BLF_COMPRESSION_LEVEL = 1
_EPOCH = datetime(1970, 1, 1)


class _RunTimeAscWriter(can.ASCWriter):
    """ASCWriter whose header dates come from the run time, not the wall clock."""

    def _format_header_datetime(self, dt: datetime) -> str:
        started = getattr(self, "started", 0.0) or 0.0
        return super()._format_header_datetime(_EPOCH + timedelta(seconds=started))


class CanLog(can.Listener):
    """A CAN log file; also a :class:`can.Listener` for a :class:`can.Notifier`.

    Args:
        path: the log file; its suffix picks the format (``.blf``, ``.asc``, ``.log``).
        channel: the channel number every frame is written on (ASC/BLF count
            from 1; ``.log`` writes ``can<channel-1>``). One log is one bus: each
            frame's ``channel`` is set to it, so sent and received frames (whose
            bus channel may be a name such as ``qolo``) land on the same channel.

    Raises:
        ConfigError: unsupported suffix.
        CanLinkError: the file cannot be created.
    """

    def __init__(self, path: str | Path, *, channel: int = 1) -> None:
        if channel < 1:
            raise ConfigError(str(path), "channel", "CAN log channel numbers start at 1")
        self.path = Path(path)
        suffix = self.path.suffix.lower()
        self.frames = 0
        self._stopped = False
        self._channel = channel - 1   # python-can writers add 1 to an int channel
        writer: Any
        try:
            if suffix == ".blf":
                writer = can.BLFWriter(self.path, channel=channel,
                                       compression_level=BLF_COMPRESSION_LEVEL)
            elif suffix == ".asc":
                writer = _RunTimeAscWriter(self.path, channel=channel)
            elif suffix == ".log":
                writer = can.CanutilsLogWriter(self.path)
            else:
                raise ConfigError(str(self.path), "suffix",
                                  f"CAN log must end in one of {', '.join(SUFFIXES)}")
        except OSError as err:
            raise CanLinkError(f"cannot create CAN log {self.path}: {err}") from err
        self._writer: can.io.generic.MessageWriter = writer
        self._write = writer.on_message_received   # bound once: called for every frame

    def __call__(self, msg: can.Message) -> None:
        """Write one frame (its ``timestamp`` in seconds of run time)."""
        if self._stopped:
            return
        msg.channel = self._channel
        self._write(msg)
        self.frames += 1

    def on_message_received(self, msg: can.Message) -> None:
        """Listener interface: the same as calling the log."""
        self(msg)

    def stop(self) -> None:
        """Flush and close the file; safe to call more than once."""
        if self._stopped:
            return
        self._stopped = True
        self._writer.stop()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.stop()


__all__ = ["SUFFIXES", "CanLog"]
