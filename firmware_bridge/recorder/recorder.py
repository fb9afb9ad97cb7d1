"""The flight recorder: the control thread's taps, and the thread that writes MCAP.

The program wraps its tasks with the taps (:meth:`FlightRecorder.tap_intent`,
:meth:`~FlightRecorder.tap_motion`) and hands :meth:`~FlightRecorder.on_transition`
and :meth:`~FlightRecorder.on_frame` to the controller and the link; on its own thread
after each tick each appends one tuple of references (immutable values: the sample,
the intent, the command) to a bounded queue and returns: no encoding, no I/O, no lock,
never an exception, never a wait. A full queue drops the record and counts it
(``dropped``). The writer thread takes the records in small
slices (:data:`SLICE_RECORDS`, then it sleeps, handing the interpreter back: the
control thread never waits long for it), encodes them (:mod:`.schemas`) and writes
them (:class:`~firmware_bridge.recorder.mcapfile.McapFile`).

Files rotate at ``recorder.max_file_bytes`` or ``max_file_age_s``; after each file
the folder is brought within ``disk_budget_bytes`` (oldest first). A write that
fails (a full disk) abandons the file (what it holds stays readable), deletes the
oldest file and starts the next; a recorder that cannot write at all logs one
warning, counts what it loses and tries again every :data:`RETRY_S` s. Nothing
here ever stops the vehicle. The writer thread leaves the program's real-time class
(SCHED_OTHER): the control loop preempts it.
"""

from __future__ import annotations

import logging
import math
import os
import threading
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

from firmware_bridge.can.drive_state import DriveSide
from firmware_bridge.config import GeometryConfig, RecorderConfig
from firmware_bridge.kinematics import body_speeds
from firmware_bridge.recorder import schemas as sc
from firmware_bridge.recorder.files import (
    SessionInfo,
    enforce_budget,
    file_name,
    free_oldest,
    fsync_dir,
)
from firmware_bridge.recorder.mcapfile import McapFile

log = logging.getLogger("qolo.recorder")

#: records the writer encodes before it sleeps (and so releases the interpreter)
SLICE_RECORDS = 8
#: the writer's pause between slices while records wait, s
SLICE_PAUSE_S = 0.0002
#: the writer's pause when the queue is empty, s
IDLE_PAUSE_S = 0.02
#: after a failure to open a file, the next try this much later, s
RETRY_S = 5.0
#: the ``/qolo/log`` note of records lost to a full queue, then the run time of the
#: first of them: the recording is incomplete from there (a replay stops at it)
DROPPED_NOTE = "recorder: records dropped from run time"

_INTENT, _MOTION, _TX, _TRANSITION, _NOTE = range(5)


def _leave_real_time() -> None:
    """The calling thread (the writer) at SCHED_OTHER. It inherits the program's
    SCHED_FIFO from the control thread that starts it; at the same FIFO priority on the
    same CPU the control loop could not preempt it while it compresses and writes
    without the interpreter lock. Where the class cannot be changed, it stays."""
    try:
        if os.sched_getscheduler(0) != os.SCHED_OTHER:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except (OSError, AttributeError):  # not Linux, or not permitted
        pass


class FlightRecorder:
    """Records one run of the controller into rotating MCAP files.

    Args:
        cfg: the vehicle file's ``recorder:`` bounds.
        folder: where the files go (created).
        info: the session (vehicle, profile, channels, time origin).
        geometry: for the odometry (wheel radius, track).
        opener: opens a file for writing (default ``open``; a test's full disk).
        clock_s: the monotonic clock of file ages (s).
    """

    def __init__(self, cfg: RecorderConfig, folder: Path, info: SessionInfo,
                 geometry: GeometryConfig, *,
                 opener: Callable[[Path], IO[bytes]] | None = None,
                 clock_s: Callable[[], float] = time.monotonic) -> None:
        self.cfg, self.folder, self.info, self.geometry = cfg, folder, info, geometry
        self._opener, self._clock_s = opener, clock_s
        self._q: deque[Any] = deque()
        self._cap = cfg.queue_records
        self._origin = info.origin_unix_ns
        self._last_sample: object = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._file: McapFile | None = None
        self._file_t0_s = 0.0
        self._last_flush_s = 0.0
        self._retry_at_s = 0.0
        self._index = 0
        self._seq = 0
        self._odo = (0.0, 0.0, 0.0, -1)  # x, y, heading, last motion t_ns
        self._odo_every_ns = 1_000_000_000 // cfg.odometry_rate_hz
        self._odo_next_ns = 0
        self._warned = False
        self._drop_from_ns: int | None = None  # the first record dropped since the last note
        self._drops_noted = 0
        #: figures: records dropped (queue full), lost (not written), written; files
        #: begun, files deleted for the budget, write errors
        self.dropped = self.lost = self.written = 0
        self.files: list[str] = []
        self.deleted: list[str] = []
        self.write_errors = 0

    # -- the control thread's taps: append and return ---------------------------------
    def tap_intent(self, c: Any, task: Callable[[int], None] | None = None,
                   ) -> Callable[[int], None]:
        """Controller ``c``'s intent task (``task``: the one the program schedules, the
        sample-driven trigger's step; default ``c.intent_task``) followed by its record:
        one tuple of references appended (the sample, the intent and the command are
        immutable), all reading and encoding on the writer thread."""
        task = c.intent_task if task is None else task
        q, cap = self._q, self._cap

        def intent(t_ns: int) -> None:
            task(t_ns)
            if len(q) < cap:
                q.append((_INTENT, t_ns, c.intent, c.v_ref_mps, c.omega_ref_radps, c.thumbs,
                          c.neutral, c.gate_open, c.sample))
            else:
                self._drop(t_ns)
        return intent

    def tap_motion(self, c: Any) -> Callable[[int], None]:
        """Controller ``c``'s motion task followed by its record (the state, the command,
        the drives' measured wheel speeds, rad/s, read from their feedback objects)."""
        task, q, cap = c.motion_task, self._q, self._cap
        fl, fr = c.drives.feedback(DriveSide.LEFT), c.drives.feedback(DriveSide.RIGHT)

        def motion(t_ns: int) -> None:
            task(t_ns)
            if len(q) < cap:
                q.append((_MOTION, t_ns, c.state, c.cmd, fl.wheel_radps, fr.wheel_radps,
                          c.cmd_frames))
            else:
                self._drop(t_ns)
        return motion

    def _drop(self, t_ns: int) -> None:
        """A record lost to a full queue at run time ``t_ns`` (the first of a run of them
        is noted in the file: a replay stops there)."""
        self.dropped += 1
        if self._drop_from_ns is None:
            self._drop_from_ns = t_ns

    def _put(self, rec: tuple[Any, ...]) -> None:
        if len(self._q) < self._cap:
            self._q.append(rec)
        else:
            self._drop(rec[1] if type(rec[1]) is int else round(rec[1] * 1e9))

    def on_transition(self, tr: Any) -> None:
        """Each state change (a :class:`~firmware_bridge.transitions.Transition`)."""
        self._put((_TRANSITION, tr.t_ns, tr))

    def on_frame(self, msg: Any) -> None:
        """Each CAN frame sent (``is_rx`` False) or received, stamped with run time (s).
        A received frame is kept as it is (nothing changes it after it is handled); a
        sent one is copied (a protocol may reuse its frames from tick to tick)."""
        q = self._q
        if len(q) >= self._cap:
            self._drop(round(msg.timestamp * 1e9))
        elif msg.is_rx:
            q.append(msg)
        else:
            q.append((_TX, msg.timestamp, msg.arbitration_id, bytes(msg.data),
                      msg.is_remote_frame, msg.is_extended_id, msg.is_error_frame))

    def on_tx(self, msg: Any) -> None:
        """A frame the controller sent that does not say so itself (the status frame)."""
        self._put((_TX, msg.timestamp, msg.arbitration_id, bytes(msg.data),
                   msg.is_remote_frame, msg.is_extended_id, msg.is_error_frame))

    def note(self, t_ns: int, text: str) -> None:
        """A line on ``/qolo/log`` (calibration prompts, the recorder's own notes)."""
        self._put((_NOTE, t_ns, text))

    # -- life ----------------------------------------------------------------------------
    def start(self) -> None:
        """Open the first file and start the writer thread (a failure is a warning)."""
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            self._warn(f"cannot create {self.folder}: {err}")
        self._open_next()
        self._thread = threading.Thread(target=self._run, name="qolo-recorder", daemon=True)
        self._thread.start()

    def close(self, timeout_s: float = 10.0) -> None:
        """Write what is queued, close the file (its summary), stop the thread."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout_s)
            self._thread = None
        self._close_file()

    @property
    def backlog(self) -> int:
        """Records queued and not yet taken by the writer thread."""
        return len(self._q)

    def figures(self) -> dict[str, Any]:
        """The recorder's counts (for the program's summary line)."""
        return {"records": self.written + self.lost + len(self._q), "dropped": self.dropped,
                "lost": self.lost, "written": self.written, "files": len(self.files),
                "deleted": len(self.deleted), "write_errors": self.write_errors,
                "folder": str(self.folder)}

    # -- the writer thread --------------------------------------------------------------
    def _run(self) -> None:
        _leave_real_time()
        q, slice_n = self._q, SLICE_RECORDS
        while True:
            if not q:
                if self._stop.is_set():
                    return
                self._housekeeping()
                self._stop.wait(IDLE_PAUSE_S)
                continue
            for _ in range(slice_n):
                if not q:
                    break
                self._handle(q.popleft())
            self._housekeeping()
            if not self._stop.is_set():
                time.sleep(SLICE_PAUSE_S)

    def _housekeeping(self) -> None:
        now = self._clock_s()
        f = self._file
        t_drop = self._drop_from_ns
        if t_drop is not None and f is not None:
            self._drop_from_ns = None
            n, self._drops_noted = self.dropped - self._drops_noted, self.dropped
            text = f"{DROPPED_NOTE} {t_drop} ns: {n} record(s) (the queue was full)"
            self._handle((_NOTE, t_drop, text))
            f = self._file
        if f is None:
            if now >= self._retry_at_s:
                self._open_next()
            return
        if now - self._last_flush_s >= self.cfg.flush_period_s:
            self._last_flush_s = now
            self._guard(f.flush)
        f = self._file
        if f is not None and (f.size() >= self.cfg.max_file_bytes
                              or now - self._file_t0_s >= self.cfg.max_file_age_s):
            self._close_file()
            self._open_next()

    def _handle(self, rec: Any) -> None:
        f = self._file
        if f is None:
            self.lost += 1
            return
        self._seq += 1
        try:
            self._encode(f, rec)
            self.written += 1
        except OSError as err:
            self.lost += 1
            self._write_failed(err)

    def _encode(self, f: McapFile, rec: Any) -> None:
        seq, origin = self._seq, self._origin
        if type(rec) is not tuple:  # a received frame, as it came
            t = round(rec.timestamp * 1e9) + origin
            f.write("/can/rx", t, sc.encode_frame(t, rec.arbitration_id, rec.is_remote_frame,
                                                  rec.is_extended_id, rec.is_error_frame,
                                                  bytes(rec.data)), seq)
            return
        kind = rec[0]
        if kind == _MOTION:
            _, t_run, state, cmd, wl, wr, (fl, fr) = rec
            t = t_run + origin
            v, w = cmd.v_mps, cmd.omega_radps
            f.write("/qolo/motion", t, sc.encode_motion(t, int(state), v, w, cmd.left_radps,
                                                        cmd.right_radps, wl, wr, fl, fr), seq)
            f.write("/cmd_vel", t, sc.encode_twist(v, w), seq)
            self._odometry(f, t_run, t, wl, wr, seq)
        elif kind == _INTENT:
            _, t_run, it, v_ref, w_ref, thumbs, neutral, gate, sample = rec
            t = t_run + origin
            new = sample is not self._last_sample
            if new:
                self._last_sample = sample
                if sample is not None:
                    f.write("/qolo/adc", t, sc.encode_adc(sample.t_ns + origin, sample.values),
                            seq)
            f.write("/qolo/intent", t, sc.encode_intent(
                t, it.pressure, it.cop, v_ref, w_ref, thumbs[0], thumbs[1], it.active,
                neutral, gate, new and sample is not None), seq)
        elif kind == _TX:
            _, t_s, fid, data, rtr, ext, err = rec
            t = round(t_s * 1e9) + origin
            f.write("/can/tx", t, sc.encode_frame(t, fid, rtr, ext, err, data), seq)
        elif kind == _TRANSITION:
            tr = rec[2]
            t = rec[1] + origin
            fault = tr.fault
            f.write("/qolo/transition", t, sc.encode_transition(
                t, tr.src.name, tr.dst.name, tr.reason,
                "" if fault is None else fault.kind.name, 0 if fault is None else int(fault.kind),
                "" if fault is None else fault.subject, "" if fault is None else fault.detail),
                seq)
        else:
            t = rec[1] + origin
            f.write("/qolo/log", t, sc.encode_string(rec[2]), seq)

    def _odometry(self, f: McapFile, t_run_ns: int, t_unix_ns: int, wl: float, wr: float,
                  seq: int) -> None:
        x, y, h, last = self._odo
        v, w = body_speeds(wl, wr, self.geometry)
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
                self.write_errors += 1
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
        log.info("recorder: writing %s", path, extra={"fields": {
            "event": "recorder", "step": "file", "path": str(path)}})
        enforce_budget(self.folder, self.cfg.disk_budget_bytes, path, self._deleted)
        fsync_dir(self.folder)

    def _make_room(self, keep: Path, err: OSError) -> bool:
        """A full disk (or any write error): delete the oldest file; True if one went."""
        gone = free_oldest(self.folder, keep)
        if gone is None:
            return False
        self._deleted(gone, 0)
        log.warning("recorder: %s writing %s: deleted the oldest recording %s", err, keep,
                    gone.name, extra={"fields": {"event": "recorder", "step": "disk_full",
                                                 "deleted": str(gone)}})
        return True

    def _deleted(self, p: Path, size: int) -> None:
        self.deleted.append(str(p))
        log.info("recorder: disk budget: deleted %s (%d bytes)", p.name, size,
                 extra={"fields": {"event": "recorder", "step": "budget", "deleted": str(p)}})

    def _guard(self, op: Callable[[], None]) -> None:
        try:
            op()
        except OSError as err:
            self._write_failed(err)

    def _write_failed(self, err: OSError) -> None:
        f = self._file
        self.write_errors += 1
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
            self.write_errors += 1
            self._warn(f"cannot finish {f.path}: {err} (the chunks written are readable)")

    def _warn(self, text: str) -> None:
        if not self._warned:
            self._warned = True
            log.warning("recorder: %s (the controller goes on)", text,
                        extra={"fields": {"event": "recorder", "step": "warning"}})
        else:
            log.info("recorder: %s", text)


__all__ = ["DROPPED_NOTE", "SLICE_RECORDS", "FlightRecorder"]
