"""The flight recorder: every run of ``qolo-controller`` recorded as MCAP (docs/recorder.md).

:class:`~firmware_bridge.recorder.recorder.FlightRecorder` takes the program's taps
on the control thread and feeds the writer, a process of its own
(:mod:`~firmware_bridge.recorder.writer`, :mod:`~firmware_bridge.recorder.host`);
:mod:`~firmware_bridge.recorder.schemas` holds the topics and their ROS 2 types;
:mod:`~firmware_bridge.recorder.reader` reads a run back (also one cut short by a
crash). :func:`open_recorder` builds the recorder of one program start.
"""

from __future__ import annotations

import logging
import time
import uuid
from pathlib import Path
from typing import TYPE_CHECKING, Any

from firmware_bridge import __version__
from firmware_bridge.recorder.files import SessionInfo

if TYPE_CHECKING:
    from firmware_bridge.config import VehicleConfig
    from firmware_bridge.recorder.recorder import FlightRecorder

log = logging.getLogger("qolo.recorder")


def __getattr__(name: str) -> Any:
    """``FlightRecorder`` on first use: the writer process imports this package (for
    :mod:`~firmware_bridge.recorder.host`) and must not pay for the program's side (the
    config's validation, the CAN protocol)."""
    if name == "FlightRecorder":
        from firmware_bridge.recorder.recorder import FlightRecorder

        return FlightRecorder
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def open_recorder(vehicle: VehicleConfig, vehicle_text: str, profile_text: str, rider: str,
                  *, run_now_ns: int, folder: Path | None = None,
                  program: str = f"qolo-controller {__version__}",
                  extra: dict[str, str] | None = None) -> FlightRecorder | None:
    """The started recorder of one run, or None when ``recorder.enabled`` is false.

    Args:
        vehicle, vehicle_text: the vehicle file in force and its text as read.
        profile_text, rider: the profile in force, as read, and its rider.
        run_now_ns: the run clock now (ns): run time 0 is mapped to Unix time with it.
        folder: where to write (default ``recorder.directory``).

    Never raises for the disk: a folder that cannot be written is a logged warning
    (the recorder retries and counts what it loses).
    """
    from firmware_bridge.recorder.recorder import FlightRecorder

    cfg = vehicle.recorder
    if not cfg.enabled:
        return None
    info = SessionInfo(
        session_id=uuid.uuid4().hex, origin_unix_ns=time.time_ns() - run_now_ns,
        vehicle_name=vehicle.name, vehicle_text=vehicle_text, profile_text=profile_text,
        rider=rider, channels=tuple(vehicle.channels), motion_rate_hz=vehicle.motion.rate_hz,
        intent_rate_hz=vehicle.intent.rate_hz, program=program, extra=dict(extra or {}))
    rec = FlightRecorder(cfg, Path(folder or cfg.directory), info, vehicle.geometry)
    rec.start()
    return rec


__all__ = ["FlightRecorder", "SessionInfo", "open_recorder"]
