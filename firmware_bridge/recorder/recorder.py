"""The flight recorder: the control thread's taps, and the writer they feed.

The program wraps its tasks with the taps (:meth:`FlightRecorder.tap_intent`,
:meth:`~FlightRecorder.tap_motion`) and hands :meth:`~FlightRecorder.on_transition`
and :meth:`~FlightRecorder.on_frame` to the controller and the link. On the control
thread each tap packs its record into raw bytes (:mod:`.wire`: a ``struct`` each, no
object kept, nothing pickled) and appends them to a batch; the tick's taps write the
batch to a non-blocking pipe, one ``write`` a tick, and return: no encoding, no file
I/O, no lock, never an exception, never a wait. More than ``recorder.queue_records``
records not yet taken by the writer (or a pipe that is full) and the record is
kept back, then dropped and counted (``dropped``); the first record after drops is
preceded by a ``/qolo/log`` note (:data:`DROPPED_NOTE`: a replay stops there).

The writer (:class:`~firmware_bridge.recorder.writer.RecordWriter`: encoding,
rotation, the disk budget, a full disk) runs in a process of its own
(:class:`~firmware_bridge.recorder.host.ProcessHost`, SCHED_OTHER), so the control
loop never waits for it, not even for the interpreter; it ends when the pipe ends,
that is when the program closes it or dies. Nothing here ever stops the vehicle.
"""

from __future__ import annotations

import fcntl
import logging
import os
import select
import struct
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

from firmware_bridge.can.drive_state import DriveSide
from firmware_bridge.config import GeometryConfig, RecorderConfig
from firmware_bridge.recorder import wire
from firmware_bridge.recorder.files import SessionInfo
from firmware_bridge.recorder.host import ProcessHost, ThreadHost
from firmware_bridge.recorder.writer import (
    CPU_NS,
    DELETED,
    FILES,
    LOST,
    SERVING,
    TAKEN,
    WRITE_ERRORS,
    WRITTEN,
)

log = logging.getLogger("qolo.recorder")

#: the ``/qolo/log`` note of records lost to a full queue, then the run time of the
#: first of them: the recording is incomplete from there (a replay stops at it)
DROPPED_NOTE = "recorder: records dropped from run time"
#: a batch is written once it holds this many bytes (else at the end of the tick)
BATCH_BYTES = 4096
#: how long :meth:`FlightRecorder.start` waits for the writer to serve, s
START_WAIT_S = 10.0
#: the pipe's size asked for (Linux grants up to /proc/sys/fs/pipe-max-size), bytes
PIPE_BYTES = 1 << 20

_INTENT_REC, _SAMPLE_HEAD, _MOTION_REC = wire.INTENT_REC, wire.SAMPLE_HEAD, wire.MOTION_REC


class FlightRecorder:
    """Records one run of the controller into rotating MCAP files.

    Args:
        cfg: the vehicle file's ``recorder:`` bounds.
        folder: where the files go (created).
        info: the session (vehicle, profile, channels, time origin).
        geometry: for the odometry (wheel radius, track).
        in_process: the writer on a thread of this process (it then shares the
            interpreter with the taps); default, a process of its own.
        opener: opens a file for writing (default ``open``; a test's full disk).
        clock_s: the monotonic clock of file ages (s). ``opener`` and ``clock_s``
            need ``in_process`` (a function does not cross to another process).

    Raises:
        ValueError: ``opener`` or ``clock_s`` without ``in_process``.
    """

    def __init__(self, cfg: RecorderConfig, folder: Path, info: SessionInfo,
                 geometry: GeometryConfig, *, in_process: bool = False,
                 opener: Callable[[Path], IO[bytes]] | None = None,
                 clock_s: Callable[[], float] | None = None) -> None:
        if not in_process and (opener is not None or clock_s is not None):
            raise ValueError("FlightRecorder: opener and clock_s need in_process=True")
        self.cfg, self.folder, self.info = cfg, folder, info
        self._host: ThreadHost | ProcessHost = (
            ThreadHost(cfg, folder, info, geometry, opener=opener,
                       clock_s=clock_s or time.monotonic)
            if in_process else ProcessHost(cfg, folder, info, geometry))
        self._n = self._host.counters
        self._cap = cfg.queue_records
        self._pending = bytearray()       # this tick's batch
        self._out: deque[bytes] = deque()  # batches the pipe had no room for
        self._fd: int | None = None
        self._gone = False
        self._accepted = self._taken_seen = 0
        self._last_sample: object = None
        self._values: dict[int, struct.Struct] = {}
        self._drop_from_ns: int | None = None  # the first record dropped since the last note
        self._drops_noted = 0
        #: records dropped (queue full, or the writer gone)
        self.dropped = 0
        #: the files begun and those deleted (the budget, a full disk): known after close
        self.files: list[str] = []
        self.deleted: list[str] = []

    # -- figures the writer keeps -----------------------------------------------------
    @property
    def written(self) -> int:
        return self._n.get(WRITTEN)

    @property
    def lost(self) -> int:
        """Records taken by the writer and not written (no file open)."""
        return self._n.get(LOST)

    @property
    def write_errors(self) -> int:
        return self._n.get(WRITE_ERRORS)

    @property
    def writer_cpu_ns(self) -> int:
        """The writer's CPU time since it began serving, ns."""
        return self._n.get(CPU_NS)

    @property
    def writer_pid(self) -> int | None:
        """The writer process's id (None: in process, or not started)."""
        return self._host.pid

    # -- the control thread's taps: pack, append, write the tick's batch, return ---------
    def _accept(self, rec: bytes) -> bool:
        """``rec`` appended to the batch; False when it is dropped (counted by the caller)."""
        if self._gone:
            return False
        if self._accepted - self._taken_seen >= self._cap:
            self._taken_seen = self._n.get(TAKEN)
            if self._accepted - self._taken_seen >= self._cap:
                return False
        t_drop = self._drop_from_ns
        if t_drop is not None:
            self._drop_from_ns = None
            n, self._drops_noted = self.dropped - self._drops_noted, self.dropped
            self._pending += wire.note(t_drop, f"{DROPPED_NOTE} {t_drop} ns: {n} record(s) "
                                       "(the queue was full)")
            self._accepted += 1
        self._pending += rec
        self._accepted += 1
        return True

    def _drop(self, t_ns: int) -> None:
        """A record lost at run time ``t_ns`` (the first of a run of them is noted in the
        file: a replay stops there)."""
        self.dropped += 1
        if self._drop_from_ns is None:
            self._drop_from_ns = t_ns

    def _push(self) -> None:
        """Write what is batched to the pipe, as far as it takes it (never waits)."""
        fd, out, pending = self._fd, self._out, self._pending
        if fd is None:
            return
        try:
            while out:
                n = os.write(fd, out[0])
                if n < len(out[0]):
                    out[0] = out[0][n:]
                    break
                out.popleft()
            if pending and not out:
                n = os.write(fd, pending)
                if n == len(pending):
                    pending.clear()
                    return
                del pending[:n]
        except BlockingIOError:
            pass
        except OSError as err:  # the writer is gone
            self._writer_gone(err)
            return
        if pending:
            out.append(bytes(pending))
            pending.clear()

    def _writer_gone(self, err: OSError) -> None:
        self._gone = True
        fd, self._fd = self._fd, None
        if fd is not None:
            os.close(fd)
        self._out.clear()
        self._pending.clear()
        log.warning("recorder: the writer ended (%s); recording stopped (the controller "
                    "goes on)", err, extra={"fields": {"event": "recorder",
                                                       "step": "writer_gone"}})

    def tap_intent(self, c: Any, task: Callable[[int], None] | None = None,
                   ) -> Callable[[int], None]:
        """Controller ``c``'s intent task (``task``: the one the program schedules, the
        sample-driven trigger's step; default ``c.intent_task``) followed by its record:
        the intent, the references, the thumb pads, and the ADC sample when it is new."""
        task = c.intent_task if task is None else task
        pack, head = _INTENT_REC.pack, _SAMPLE_HEAD.pack
        size = _INTENT_REC.size

        def intent(t_ns: int) -> None:
            task(t_ns)
            it, th, sample = c.intent, c.thumbs, c.sample
            if sample is not self._last_sample and sample is not None:
                vals = sample.values
                st = self._values.get(len(vals))
                if st is None:
                    st = self._values[len(vals)] = struct.Struct(f"<{len(vals)}d")
                tail = head(sample.t_ns, len(vals)) + st.pack(*vals)
                rec = pack(size + len(tail), wire.INTENT, t_ns, it.pressure, it.cop,
                           c.v_ref_mps, c.omega_ref_radps, th[0], th[1], it.active,
                           c.neutral, c.gate_open, True) + tail
            else:
                rec = pack(size, wire.INTENT, t_ns, it.pressure, it.cop, c.v_ref_mps,
                           c.omega_ref_radps, th[0], th[1], it.active, c.neutral,
                           c.gate_open, False)
            self._last_sample = sample
            if not self._accept(rec):
                self._drop(t_ns)
            self._push()
        return intent

    def tap_motion(self, c: Any) -> Callable[[int], None]:
        """Controller ``c``'s motion task followed by its record (the state, the command,
        the drives' measured wheel speeds, rad/s, read from their feedback objects);
        the tick's batch (its frames too) goes to the writer here."""
        task, pack, size = c.motion_task, _MOTION_REC.pack, _MOTION_REC.size
        fl, fr = c.drives.feedback(DriveSide.LEFT), c.drives.feedback(DriveSide.RIGHT)

        def motion(t_ns: int) -> None:
            task(t_ns)
            cmd, (nl, nr) = c.cmd, c.cmd_frames
            if not self._accept(pack(size, wire.MOTION, t_ns, int(c.state), cmd.v_mps,
                                     cmd.omega_radps, cmd.left_radps, cmd.right_radps,
                                     fl.wheel_radps, fr.wheel_radps, nl, nr)):
                self._drop(t_ns)
            self._push()
        return motion

    def _put(self, rec: bytes, t_ns: int) -> None:
        if not self._accept(rec):
            self._drop(t_ns)
        if len(self._pending) >= BATCH_BYTES:
            self._push()

    def on_transition(self, tr: Any) -> None:
        """Each state change (a :class:`~firmware_bridge.transitions.Transition`)."""
        self._put(wire.transition(tr), tr.t_ns)

    def on_frame(self, msg: Any) -> None:
        """Each CAN frame sent (``is_rx`` False) or received, stamped with run time (s)."""
        self._put(wire.frame(msg.timestamp, msg.arbitration_id, msg.is_remote_frame,
                             msg.is_extended_id, msg.is_error_frame, bytes(msg.data),
                             msg.is_rx), round(msg.timestamp * 1e9))

    def on_tx(self, msg: Any) -> None:
        """A frame the controller sent that does not say so itself (the status frame)."""
        self._put(wire.frame(msg.timestamp, msg.arbitration_id, msg.is_remote_frame,
                             msg.is_extended_id, msg.is_error_frame, bytes(msg.data), False),
                  round(msg.timestamp * 1e9))

    def note(self, t_ns: int, text: str) -> None:
        """A line on ``/qolo/log`` (calibration prompts, the recorder's own notes)."""
        self._put(wire.note(t_ns, text), t_ns)

    # -- life ----------------------------------------------------------------------------
    def start(self) -> None:
        """Start the writer and wait (up to :data:`START_WAIT_S`) until it serves (it
        opens the first file; a failure is a warning)."""
        r, w = os.pipe()
        try:
            fcntl.fcntl(w, fcntl.F_SETPIPE_SZ, PIPE_BYTES)
        except (OSError, AttributeError):
            pass  # the default size (64 KiB)
        os.set_blocking(w, False)
        try:
            self._host.start(r)
        except OSError as err:
            os.close(w)
            self._writer_gone(err)
            return
        self._fd = w
        self._push()
        deadline = time.monotonic() + START_WAIT_S  # the loop starts once the writer runs
        while not self._n.get(SERVING) and time.monotonic() < deadline:
            time.sleep(0.005)

    def close(self, timeout_s: float = 10.0) -> None:
        """Hand the writer what is batched, close the pipe (the writer writes the rest and
        closes its file, summary included), wait up to ``timeout_s`` for it."""
        deadline = time.monotonic() + timeout_s
        t_drop = self._drop_from_ns
        if t_drop is not None and not self._gone:  # drops not yet noted: the note goes last
            self._drop_from_ns = None
            n = self.dropped - self._drops_noted
            self._pending += wire.note(t_drop, f"{DROPPED_NOTE} {t_drop} ns: {n} record(s) "
                                       "(the queue was full)")
            self._accepted += 1
        while self._fd is not None and (self._out or self._pending):
            self._push()
            left = deadline - time.monotonic()
            if self._fd is None or not (self._out or self._pending) or left <= 0:
                break
            select.select([], [self._fd], [], left)
        fd, self._fd = self._fd, None
        if fd is not None:
            os.close(fd)
        self.files, self.deleted = self._host.join(max(1.0, deadline - time.monotonic()))

    @property
    def backlog(self) -> int:
        """Records handed over and not yet taken by the writer (the batch is sent first)."""
        self._push()
        return self._accepted - self._n.get(TAKEN)

    def figures(self) -> dict[str, Any]:
        """The recorder's counts (for the program's summary line)."""
        written, lost = self.written, self.lost
        return {"records": written + lost + self.backlog, "dropped": self.dropped,
                "lost": lost, "written": written, "files": self._n.get(FILES),
                "deleted": self._n.get(DELETED), "write_errors": self.write_errors,
                "folder": str(self.folder)}


__all__ = ["BATCH_BYTES", "DROPPED_NOTE", "FlightRecorder"]
