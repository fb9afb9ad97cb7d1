"""The recorder's files on disk: names, the session's metadata, the disk budget.

A recording is a set of MCAP files in one folder, ``qolo_<UTC start>_<session>_<index>.mcap``
(``index`` counts the files of one run from 0; a run's files replay together). The
disk budget covers every recording file in the folder: beyond it the oldest go
first (by modification time, then name), never the file being written.
"""

from __future__ import annotations

import hashlib
import logging
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

log = logging.getLogger("qolo.recorder")

#: the file format this recorder writes (metadata ``qolo.format``); a reader refuses others
FORMAT = "qolo-flight-recorder 1"
#: the MCAP metadata record holding the session's description
METADATA_NAME = "qolo"
VEHICLE_ATTACHMENT = "vehicle.yaml"
PROFILE_ATTACHMENT = "profile.yaml"
PREFIX = "qolo_"
SUFFIX = ".mcap"


def sha256_text(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


@dataclass(frozen=True)
class SessionInfo:
    """What every file of one run carries (metadata and attachments).

    Attributes:
        session_id: unique per run (hex).
        origin_unix_ns: Unix ns of the run's time 0 (a message's log time is this
            plus run time).
        vehicle_name, vehicle_text: the vehicle file in force, as read.
        profile_text, rider: the rider profile in force, as read.
        channels: the ADC channel names, the order of ``/qolo/adc`` values.
        program: what recorded (``qolo-controller 0.1.0``, ``hil export``).
        extra: further metadata (strings).
    """

    session_id: str
    origin_unix_ns: int
    vehicle_name: str
    vehicle_text: str
    profile_text: str
    rider: str
    channels: tuple[str, ...]
    motion_rate_hz: int
    intent_rate_hz: int
    program: str
    extra: dict[str, str] = field(default_factory=dict)

    def metadata(self, index: int) -> dict[str, str]:
        """The ``qolo`` metadata record of file ``index``."""
        return {"format": FORMAT, "session_id": self.session_id, "file_index": str(index),
                "origin_unix_ns": str(self.origin_unix_ns), "program": self.program,
                "vehicle": self.vehicle_name, "vehicle_sha256": sha256_text(self.vehicle_text),
                "rider": self.rider, "profile_sha256": sha256_text(self.profile_text),
                "adc_channels": ",".join(self.channels),
                "motion_rate_hz": str(self.motion_rate_hz),
                "intent_rate_hz": str(self.intent_rate_hz), **self.extra}


def file_name(info: SessionInfo, index: int) -> str:
    """The name of file ``index`` of a session (sorts by start time)."""
    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime(info.origin_unix_ns / 1e9))
    return f"{PREFIX}{stamp}_{info.session_id[:8]}_{index:03d}{SUFFIX}"


def recording_files(folder: Path) -> list[Path]:
    """The recording files in ``folder``, oldest first (mtime, then name)."""
    try:
        found = [p for p in folder.iterdir() if p.name.startswith(PREFIX)
                 and p.name.endswith(SUFFIX) and p.is_file()]
    except OSError:
        return []

    def key(p: Path) -> tuple[float, str]:
        try:
            return (p.stat().st_mtime, p.name)
        except OSError:
            return (0.0, p.name)
    return sorted(found, key=key)


def _size(p: Path) -> int:
    try:
        return p.stat().st_size
    except OSError:
        return 0


def enforce_budget(folder: Path, budget_bytes: int, keep: Path | None,
                   on_delete: Callable[[Path, int], None] | None = None) -> int:
    """Delete the oldest recording files until all fit ``budget_bytes`` (never ``keep``).

    Returns:
        the bytes the remaining files take.
    """
    files = recording_files(folder)
    total = sum(_size(p) for p in files)
    for p in files:
        if total <= budget_bytes:
            break
        if keep is not None and p == keep:
            continue
        size = _size(p)
        if delete_oldest_one(p):
            total -= size
            if on_delete is not None:
                on_delete(p, size)
    return total


def delete_oldest_one(p: Path) -> bool:
    """Remove one file (a vanished file counts as removed)."""
    try:
        p.unlink()
    except FileNotFoundError:
        return True
    except OSError as err:
        log.warning("recorder: cannot delete %s: %s", p, err)
        return False
    return True


def free_oldest(folder: Path, keep: Path | None) -> Path | None:
    """Delete the oldest recording file other than ``keep`` (a full disk); its path."""
    for p in recording_files(folder):
        if p != keep and delete_oldest_one(p):
            return p
    return None


def fsync_dir(folder: Path) -> None:
    """fsync a folder (a new or removed name survives a power cut), where possible."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


__all__ = ["FORMAT", "METADATA_NAME", "PROFILE_ATTACHMENT", "VEHICLE_ATTACHMENT", "SessionInfo",
           "enforce_budget", "file_name", "free_oldest", "fsync_dir", "recording_files",
           "sha256_text"]
