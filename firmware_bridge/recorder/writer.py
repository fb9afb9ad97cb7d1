"""The recorder's writer: records in (:mod:`.wire`), MCAP files out.

:class:`RecordWriter` reads the control thread's packed records from the shared
ring (:mod:`.ring`; :meth:`RecordWriter.serve`, until the hand-over pipe's end of
file), encodes them
(:mod:`.schemas`) and writes them (:class:`~firmware_bridge.recorder.mcapfile.McapFile`).
It runs in a process of its own (:mod:`.host`), so the control loop never shares
an interpreter with it; a test that fakes the disk or the clock runs it on a thread.

Files rotate at ``recorder.max_file_bytes`` or ``max_file_age_s``; after each file
the folder is brought within ``disk_budget_bytes`` (oldest first). A write that
fails (a full disk) abandons the file (what it holds stays readable), deletes the
oldest file and starts the next; a writer that cannot write at all logs one
warning, counts what it loses and tries again every :data:`RETRY_S` s. Its
figures go to a shared block of counters (:class:`Counters`) the program reads.
"""

from __future__ import annotations

import logging
import math
import os
import struct
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

from firmware_bridge.kinematics import body_speeds
from firmware_bridge.recorder import schemas as sc
from firmware_bridge.recorder import wire
from firmware_bridge.recorder.files import (
    SessionInfo,
    enforce_budget,
    file_name,
    free_oldest,
    fsync_dir,
)
from firmware_bridge.recorder.mcapfile import McapFile
from firmware_bridge.recorder.ring import RingConsumer

if TYPE_CHECKING:   # the writer process never imports the config's validation (pydantic)
    from firmware_bridge.config import GeometryConfig, RecorderConfig

#: the writer's pause between reads of the pipe (records gather there meanwhile), s
IDLE_PAUSE_S = 0.02
#: bytes read from the hand-over pipe at once (a multiple of its 8-byte messages)
READ_BYTES = 1 << 16
#: after a failure to open a file, the next try this much later, s
RETRY_S = 5.0

#: the shared counters, int64 each, in this order
TAKEN, WRITTEN, LOST, WRITE_ERRORS, FILES, DELETED, CPU_NS, SERVING = range(8)
COUNTERS_BYTES = 8 * 8
_Q = struct.Struct("<q")

#: how the writer logs: level, message, structured fields
Emit = Callable[[int, str, dict[str, Any]], None]


class Counters:
    """int64 counters in a buffer both sides map (the writer writes, the program reads)."""

    def __init__(self, buf: Any) -> None:
        self.buf = buf

    def get(self, i: int) -> int:
        return int(_Q.unpack_from(self.buf, 8 * i)[0])

    def add(self, i: int, n: int = 1) -> None:
        _Q.pack_into(self.buf, 8 * i, _Q.unpack_from(self.buf, 8 * i)[0] + n)

    def set(self, i: int, v: int) -> None:
        _Q.pack_into(self.buf, 8 * i, v)


def leave_real_time() -> None:
    """The calling thread at SCHED_OTHER. A writer started from the program's control
    thread inherits its SCHED_FIFO; at the same priority on the same CPU the control
    loop could not preempt it while it compresses and writes. Where the class cannot
    be changed, it stays."""
    try:
        if os.sched_getscheduler(0) != os.SCHED_OTHER:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except (OSError, AttributeError):  # not Linux, or not permitted
        pass


@dataclass(frozen=True)
class WriterBounds:
    """What the writer reads of the vehicle file (``recorder:`` and ``geometry:``), as
    plain values taken from the validated models (:meth:`of`): the writer process gets
    these, so it starts without importing the config's validation, which was most of
    its Python start-up (0.35 of 0.59 s here)."""

    queue_records: int
    chunk_bytes: int         # uncompressed chunk size, bytes
    flush_period_s: float
    max_file_bytes: int
    max_file_age_s: float
    disk_budget_bytes: int
    compression: str         # zstd, lz4, none
    fsync: bool
    odometry_rate_hz: int
    wheel_radius_m: float
    track_m: float

    @classmethod
    def of(cls, cfg: RecorderConfig, geometry: GeometryConfig) -> WriterBounds:
        """The bounds of ``cfg`` (``recorder:``) and the wheels of ``geometry``."""
        return cls(queue_records=cfg.queue_records, chunk_bytes=cfg.chunk_bytes,
                   flush_period_s=cfg.flush_period_s, max_file_bytes=cfg.max_file_bytes,
                   max_file_age_s=cfg.max_file_age_s, disk_budget_bytes=cfg.disk_budget_bytes,
                   compression=cfg.compression, fsync=cfg.fsync,
                   odometry_rate_hz=cfg.odometry_rate_hz,
                   wheel_radius_m=geometry.wheel_radius_m, track_m=geometry.track_m)


class RecordWriter:
    """Writes one run's records into rotating MCAP files.

    Args:
        cfg: the vehicle file's bounds (:class:`WriterBounds`: its ``recorder:``, and
            the wheels for odometry).
        folder: where the files go; ``info``: the session.
        counters: the shared figures; ``emit``: where log lines go.
        opener: opens a file for writing (default ``open``; a test's full disk).
        clock_s: the monotonic clock of file ages (s).
    """

    def __init__(self, cfg: WriterBounds, folder: Path, info: SessionInfo,
                 counters: Counters, emit: Emit, *,
                 opener: Callable[[Path], IO[bytes]] | None = None,
                 clock_s: Callable[[], float] = time.monotonic,
                 cpu_ns: Callable[[], int] = time.process_time_ns) -> None:
        self.cfg, self.folder, self.info = cfg, folder, info
        self.n, self._emit = counters, emit
        self._opener, self._clock_s, self._cpu_ns = opener, clock_s, cpu_ns
        self._origin = info.origin_unix_ns
        self._file: McapFile | None = None
        self._file_t0_s = self._last_flush_s = self._retry_at_s = 0.0
        self._index = self._seq = 0
        self._odo = (0.0, 0.0, 0.0, -1)  # x, y, heading, last motion t_ns
        self._odo_every_ns = 1_000_000_000 // cfg.odometry_rate_hz
        self._odo_next_ns = 0
        self._warned = False
        self._cpu0_ns = 0
        #: the files begun and those deleted for the budget or a full disk
        self.files: list[str] = []
        self.deleted: list[str] = []

    # -- the loop -----------------------------------------------------------------------
    def serve(self, fd: int, ring: RingConsumer,
              alive: Callable[[], bool] = lambda: True) -> None:
        """Write the records of ``ring`` up to each index handed over on pipe ``fd``
        (8 bytes each), until the pipe's end of file (the program closed it, or ended:
        SIGKILL included) or until ``alive()`` is false; then the records published
        since the last hand-over, and the file in progress is closed (its summary)."""
        self._cpu0_ns = self._cpu_ns()
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            self._warn(f"cannot create {self.folder}: {err}")
        self._open_next()
        self.n.set(SERVING, 1)
        part = b""
        until = ring.r
        ended = False
        os.set_blocking(fd, False)
        while True:
            try:
                data = os.read(fd, READ_BYTES)
                ended = not data
            except BlockingIOError:
                data = b""
                ended = not alive()
            ring.free()  # what was taken before this system call
            if data:
                data = part + data
                whole = len(data) - len(data) % _Q.size
                part = data[whole:]
                if whole:
                    (until,) = _Q.unpack_from(data, whole - _Q.size)
            if ended:  # the producer is gone: no store in flight any more
                until = ring.published()
            taken = 0
            for kind, rec in ring.take(until):
                self._handle(kind, rec)
                taken += 1
            if taken:
                self.n.add(TAKEN, taken)
            self._housekeeping()
            if ended:
                break
            if len(data) < READ_BYTES:
                # the records wait in the ring meanwhile: nothing wakes this process
                time.sleep(IDLE_PAUSE_S)
        ring.free()
        self.close()

    def close(self) -> None:
        """Close the file in progress (its summary) and publish the last figures."""
        self._close_file()
        self.n.set(CPU_NS, self._cpu_ns() - self._cpu0_ns)

    def _housekeeping(self) -> None:
        now = self._clock_s()
        self.n.set(CPU_NS, self._cpu_ns() - self._cpu0_ns)
        f = self._file
        if f is None:
            if now >= self._retry_at_s:
                self._open_next()
            return
        if now - self._last_flush_s >= self.cfg.flush_period_s:
            self._last_flush_s = now
            try:
                f.flush()
            except OSError as err:
                self._write_failed(err)
        f = self._file
        if f is not None and (f.size() >= self.cfg.max_file_bytes
                              or now - self._file_t0_s >= self.cfg.max_file_age_s):
            self._close_file()
            self._open_next()

    def _handle(self, kind: int, rec: memoryview) -> None:
        f = self._file
        if f is None:
            self.n.add(LOST)
            return
        self._seq += 1
        try:
            self._encode(f, kind, rec)
            self.n.add(WRITTEN)
        except OSError as err:
            self.n.add(LOST)
            self._write_failed(err)

    def _encode(self, f: McapFile, kind: int, rec: memoryview) -> None:
        seq, origin = self._seq, self._origin
        if kind == wire.MOTION:
            _, _, t_run, state, v, w, left, right, wl, wr, fl, fr = wire.MOTION_REC.unpack(rec)
            t = t_run + origin
            f.write("/qolo/motion", t, sc.encode_motion(t, state, v, w, left, right, wl, wr,
                                                        fl, fr), seq)
            f.write("/cmd_vel", t, sc.encode_twist(v, w), seq)
            self._odometry(f, t_run, t, wl, wr, seq)
        elif kind == wire.INTENT:
            (_, _, t_run, p, cop, v_ref, w_ref, th_l, th_r, active, neutral, gate,
             new) = wire.INTENT_REC.unpack_from(rec)
            t = t_run + origin
            if new:
                t_s, n = wire.SAMPLE_HEAD.unpack_from(rec, wire.INTENT_REC.size)
                at = wire.INTENT_REC.size + wire.SAMPLE_HEAD.size
                values = struct.unpack_from(f"<{n}d", rec, at)
                f.write("/qolo/adc", t, sc.encode_adc(t_s + origin, values), seq)
            f.write("/qolo/intent", t, sc.encode_intent(
                t, p, cop, v_ref, w_ref, th_l, th_r, active, neutral, gate, new), seq)
        elif kind in (wire.TX, wire.RX):
            _, _, t_s, fid, rtr, ext, err, dlc = wire.FRAME_REC.unpack_from(rec)
            t = round(t_s * 1e9) + origin
            data = bytes(rec[wire.FRAME_REC.size:wire.FRAME_REC.size + dlc])
            f.write("/can/rx" if kind == wire.RX else "/can/tx", t,
                    sc.encode_frame(t, fid, rtr, ext, err, data), seq)
        elif kind == wire.TRANSITION:
            _, _, t_run, code = wire.TRANSITION_REC.unpack_from(rec)
            src, dst, reason, fkind, subject, detail = wire.unpack_strings(
                rec, wire.TRANSITION_REC.size, 6)
            t = t_run + origin
            f.write("/qolo/transition", t, sc.encode_transition(
                t, src, dst, reason, fkind, code, subject, detail), seq)
        elif kind == wire.NOTE:
            (_, _, t_run) = wire.NOTE_REC.unpack_from(rec)
            text = bytes(rec[wire.NOTE_REC.size:]).decode("utf-8", "replace")
            f.write("/qolo/log", t_run + origin, sc.encode_string(text), seq)
        else:
            raise ValueError(f"recorder stream: record kind {kind}")

    def _odometry(self, f: McapFile, t_run_ns: int, t_unix_ns: int, wl: float, wr: float,
                  seq: int) -> None:
        x, y, h, last = self._odo
        v, w = body_speeds(wl, wr, self.cfg)
        if last >= 0:
            dt = (t_run_ns - last) * 1e-9
            x += v * math.cos(h) * dt
            y += v * math.sin(h) * dt
            h = math.remainder(h + w * dt, 2 * math.pi)
        self._odo = (x, y, h, t_run_ns)
        if t_run_ns >= self._odo_next_ns:
            self._odo_next_ns = t_run_ns + self._odo_every_ns
            f.write("/odom", t_unix_ns, sc.encode_odometry(t_unix_ns, x, y, h, v, w), seq)

    # -- files ------------------------------------------------------------------------------
    def _open_next(self) -> None:
        path = self.folder / file_name(self.info, self._index)
        for attempt in (0, 1):
            try:
                self._file = McapFile(path, self.info, self._index,
                                      chunk_bytes=self.cfg.chunk_bytes,
                                      compression=self.cfg.compression, fsync=self.cfg.fsync,
                                      opener=self._opener)
                break
            except OSError as err:
                self.n.add(WRITE_ERRORS)
                if attempt == 0 and self._make_room(path, err):
                    continue
                self._file = None
                self._retry_at_s = self._clock_s() + RETRY_S
                self._warn(f"cannot write {path}: {err}; recording paused, retried in "
                           f"{RETRY_S:g} s")
                return
        self._index += 1
        self._file_t0_s = self._last_flush_s = self._clock_s()
        self.files.append(str(path))
        self.n.add(FILES)
        self._emit(logging.INFO, f"recorder: writing {path}",
                   {"event": "recorder", "step": "file", "path": str(path)})
        enforce_budget(self.folder, self.cfg.disk_budget_bytes, path, self._deleted)
        fsync_dir(self.folder)

    def _make_room(self, keep: Path, err: OSError) -> bool:
        """A full disk (or any write error): delete the oldest file; True if one went."""
        gone = free_oldest(self.folder, keep)
        if gone is None:
            return False
        self._deleted(gone, 0)
        self._emit(logging.WARNING, f"recorder: {err} writing {keep}: deleted the oldest "
                   f"recording {gone.name}",
                   {"event": "recorder", "step": "disk_full", "deleted": str(gone)})
        return True

    def _deleted(self, p: Path, size: int) -> None:
        self.deleted.append(str(p))
        self.n.add(DELETED)
        self._emit(logging.INFO, f"recorder: disk budget: deleted {p.name} ({size} bytes)",
                   {"event": "recorder", "step": "budget", "deleted": str(p)})

    def _write_failed(self, err: OSError) -> None:
        f = self._file
        self.n.add(WRITE_ERRORS)
        if f is None:
            return
        f.abandon()
        self._file = None
        self._make_room(f.path, err)
        self._open_next()

    def _close_file(self) -> None:
        f, self._file = self._file, None
        if f is None:
            return
        try:
            f.close()
        except OSError as err:
            self.n.add(WRITE_ERRORS)
            self._warn(f"cannot finish {f.path}: {err} (the chunks written are readable)")

    def _warn(self, text: str) -> None:
        if not self._warned:
            self._warned = True
            self._emit(logging.WARNING, f"recorder: {text} (the controller goes on)",
                       {"event": "recorder", "step": "warning"})
        else:
            self._emit(logging.INFO, f"recorder: {text}", {})


__all__ = ["COUNTERS_BYTES", "Counters", "RecordWriter", "WriterBounds", "leave_real_time"]
