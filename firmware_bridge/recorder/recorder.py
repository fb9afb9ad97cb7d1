"""The flight recorder: the control thread's taps, and the writer they feed.

The program wraps its tasks with the taps (:meth:`FlightRecorder.tap_intent`,
:meth:`~FlightRecorder.tap_motion`) and hands :meth:`~FlightRecorder.on_transition`
and :meth:`~FlightRecorder.on_frame` to the controller and the link. On the control
thread each tap packs its record straight into a ring of shared memory
(:mod:`.ring`, :mod:`.wire`: one ``struct.pack_into`` at a reserved offset, then an
8-byte store that publishes it; no bytes object for the common records, nothing
pickled, no lock, no system call) and returns; every :data:`HAND_OVER_TICKS` motion
ticks the ring's index goes to the writer through a non-blocking pipe (one 8-byte
``write``). A ring without room (the writer behind by about
``recorder.queue_records`` records) drops the record and counts it (``dropped``),
never waits; the first record after drops is preceded by a ``/qolo/log`` note
(:data:`DROPPED_NOTE`: a replay stops there).

The writer (:class:`~firmware_bridge.recorder.writer.RecordWriter`: decoding the
records, encoding, rotation, the disk budget, a full disk) runs in a process of its
own (:class:`~firmware_bridge.recorder.host.ProcessHost`, SCHED_OTHER), so the control
loop never waits for it, not even for the interpreter; it ends when the pipe ends,
that is when the program closes it or dies (then it takes every record published).
Nothing here ever stops the vehicle.
"""

from __future__ import annotations

import logging
import os
import struct
import time
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

from firmware_bridge.can.drive_state import DriveSide
from firmware_bridge.config import GeometryConfig, RecorderConfig
from firmware_bridge.recorder import wire
from firmware_bridge.recorder.files import SessionInfo
from firmware_bridge.recorder.host import ProcessHost, ThreadHost
from firmware_bridge.recorder.ring import RingProducer
from firmware_bridge.recorder.writer import (
    CPU_NS,
    DELETED,
    FILES,
    LOST,
    SERVING,
    WRITE_ERRORS,
    WRITTEN,
)

log = logging.getLogger("qolo.recorder")

#: the ``/qolo/log`` note of records lost to a full queue, then the run time of the
#: first of them: the recording is incomplete from there (a replay stops at it)
DROPPED_NOTE = "recorder: records dropped from run time"
#: the ring's index goes to the writer every this many motion ticks (and at close)
HAND_OVER_TICKS = 16

_INTENT_REC, _SAMPLE_HEAD, _MOTION_REC = wire.INTENT_REC, wire.SAMPLE_HEAD, wire.MOTION_REC
_FRAME8, _FRAME8_SIZE = wire.FRAME8_REC.pack_into, wire.FRAME8_REC.size
_TX, _RX, _INTENT, _MOTION = wire.TX, wire.RX, wire.INTENT, wire.MOTION
_INDEX = struct.Struct("<q")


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
        self._ring = RingProducer(self._host.ring)
        self._fd: int | None = None  # the hand-over pipe's write end
        self._gone = False
        self._drop_from_ns: int | None = None  # the first record dropped since the last note
        self._drops_noted = 0
        #: records dropped (queue full, or the writer gone)
        self.dropped = 0
        #: the files begun and those deleted (the budget, a full disk): known after close
        self.files: list[str] = []
        self.deleted: list[str] = []
        #: each CAN frame sent (``is_rx`` False) or received (a ``can.Message``, stamped
        #: with run time, s): the link's log tap
        self.on_frame: Callable[[Any], None] = self._frame_tap()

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

    # -- the control thread's taps: pack into the ring, return -----------------------------
    # Each tap inlines the ring's hot path (firmware_bridge.recorder.ring.RingProducer):
    # pos = [W reserved, room until]; a record of n bytes at w & mask when it fits
    # before the ring's end and the room, else where _make_room says (-1: dropped).
    def _make_room(self, n: int) -> int:
        """The ring's slow path: the drop note first after drops, then the room for an
        ``n``-byte record (its offset, or -1)."""
        ring = self._ring
        if self._gone:
            return -1
        t_drop = self._drop_from_ns
        if t_drop is not None:
            if not self._put_drop_note(t_drop):
                ring.pos[1] = -1  # still full: every record comes here
                return -1
            self._drop_from_ns = None
        return ring.make_room(n)

    def _put_drop_note(self, t_drop: int) -> bool:
        """The note of the drops since the last one (from ``t_drop``), if it fits."""
        n = self.dropped - self._drops_noted
        if not self._ring.put(wire.note(t_drop, f"{DROPPED_NOTE} {t_drop} ns: {n} record(s) "
                                        "(the queue was full)")):
            return False
        self._drops_noted = self.dropped
        return True

    def _drop(self, t_ns: int) -> None:
        """A record lost at run time ``t_ns`` (the first of a run of them is noted in the
        file: a replay stops there)."""
        self.dropped += 1
        self._ring.pos[1] = -1  # the next record takes the slow path (the note first)
        if self._drop_from_ns is None and not self._gone:
            self._drop_from_ns = t_ns

    def _hand_over(self) -> None:
        """Publish the ring's records and tell the writer how far they go (never waits)."""
        ring = self._ring
        ring.publish()
        fd = self._fd
        if fd is None:
            return
        try:
            os.write(fd, _INDEX.pack(ring.pos[0]))
        except BlockingIOError:
            pass  # the pipe is full: the writer is behind; the next hand-over says more
        except OSError as err:  # the writer is gone
            self._writer_gone(err)

    def _writer_gone(self, err: OSError) -> None:
        self._gone = True
        self._ring.pos[1] = -1
        fd, self._fd = self._fd, None
        if fd is not None:
            os.close(fd)
        log.warning("recorder: the writer ended (%s); recording stopped (the controller "
                    "goes on)", err, extra={"fields": {"event": "recorder",
                                                       "step": "writer_gone"}})

    def tap_intent(self, c: Any, task: Callable[[int], None] | None = None,
                   ) -> Callable[[int], None]:
        """Controller ``c``'s intent task (``task``: the one the program schedules, the
        sample-driven trigger's step; default ``c.intent_task``) followed by its record:
        the intent, the references, the thumb pads, and the ADC sample when it is new."""
        task = c.intent_task if task is None else task
        ring = self._ring
        pos, data, mask, size = ring.pos, ring.data, ring.mask, ring.size
        make_room, drop = self._make_room, self._drop
        pack, n_plain = _INTENT_REC.pack_into, _INTENT_REC.size
        last: object = None
        n_vals, pack_s, n_s = -1, pack, 0  # the record with a sample of n_vals values

        def intent(t_ns: int) -> None:
            nonlocal last, n_vals, pack_s, n_s
            task(t_ns)
            it, th, sample = c.intent, c.thumbs, c.sample
            w = pos[0]
            at = w & mask
            if sample is not last and sample is not None:
                last = sample
                vals = sample.values
                if len(vals) != n_vals:
                    n_vals = len(vals)
                    st = struct.Struct(f"{_INTENT_REC.format}{_SAMPLE_HEAD.format[1:]}"
                                       f"{n_vals}d")
                    pack_s, n_s = st.pack_into, st.size
                n = n_s
                if w + n > pos[1] or at > size - n:
                    at = make_room(n)
                    if at < 0:
                        drop(t_ns)
                        return
                pack_s(data, at, n, _INTENT, t_ns, it.pressure, it.cop, c.v_ref_mps,
                       c.omega_ref_radps, th[0], th[1], it.active, c.neutral, c.gate_open,
                       True, sample.t_ns, n_vals, *vals)
            else:
                last = sample
                n = n_plain
                if w + n > pos[1] or at > size - n:
                    at = make_room(n)
                    if at < 0:
                        drop(t_ns)
                        return
                pack(data, at, n, _INTENT, t_ns, it.pressure, it.cop, c.v_ref_mps,
                     c.omega_ref_radps, th[0], th[1], it.active, c.neutral, c.gate_open,
                     False)
            pos[0] += n  # published with the motion tick's record
        return intent

    def tap_motion(self, c: Any) -> Callable[[int], None]:
        """Controller ``c``'s motion task followed by its record (the state, the command,
        the drives' measured wheel speeds, rad/s, read from their feedback objects); the
        tick's records published; every :data:`HAND_OVER_TICKS` ticks the ring's index
        goes to the writer."""
        task, pack, n = c.motion_task, _MOTION_REC.pack_into, _MOTION_REC.size
        ring = self._ring
        pos, data, mask, index = ring.pos, ring.data, ring.mask, ring.index
        last_at = ring.size - n
        make_room, hand_over = self._make_room, self._hand_over
        fl, fr = c.drives.feedback(DriveSide.LEFT), c.drives.feedback(DriveSide.RIGHT)
        ticks = HAND_OVER_TICKS

        def motion(t_ns: int) -> None:
            nonlocal ticks
            task(t_ns)
            cmd, (nl, nr) = c.cmd, c.cmd_frames
            w = pos[0]
            at = w & mask
            if w + n > pos[1] or at > last_at:
                at = make_room(n)
            if at < 0:
                self._drop(t_ns)
            else:
                pack(data, at, n, _MOTION, t_ns, c.state, cmd.v_mps, cmd.omega_radps,
                     cmd.left_radps, cmd.right_radps, fl.wheel_radps, fr.wheel_radps, nl, nr)
                pos[0] += n
            ticks -= 1
            if ticks:
                index[0] = pos[0]  # the tick's records published (what a SIGKILL leaves)
            else:
                ticks = HAND_OVER_TICKS
                hand_over()
        return motion

    def _put(self, rec: bytes, t_ns: int) -> None:
        """A record packed elsewhere (a note, a transition, a long frame), published."""
        n, ring = len(rec), self._ring
        pos = ring.pos
        w = pos[0]
        at = w & ring.mask
        if w + n > pos[1] or at > ring.size - n:
            at = self._make_room(n)
            if at < 0:
                self._drop(t_ns)
                return
        ring.data[at:at + n] = rec
        pos[0] += n
        ring.publish()

    def _frame_tap(self) -> Callable[[Any], None]:
        ring = self._ring
        pos, data, mask, last_at = ring.pos, ring.data, ring.mask, ring.size - _FRAME8_SIZE
        make_room, put, pack, n = self._make_room, self._put, _FRAME8, _FRAME8_SIZE

        def on_frame(msg: Any) -> None:
            """Each CAN frame sent (``is_rx`` False) or received, stamped with run time
            (s); published with the motion tick's record."""
            payload = msg.data
            dlc = len(payload)
            if dlc > 8:  # CAN FD
                put(wire.frame(msg.timestamp, msg.arbitration_id, msg.is_remote_frame,
                               msg.is_extended_id, msg.is_error_frame, bytes(payload),
                               msg.is_rx), round(msg.timestamp * 1e9))
                return
            w = pos[0]
            at = w & mask
            if w + n > pos[1] or at > last_at:
                at = make_room(n)
                if at < 0:
                    self._drop(round(msg.timestamp * 1e9))
                    return
            pack(data, at, n, _RX if msg.is_rx else _TX, msg.timestamp, msg.arbitration_id,
                 msg.is_remote_frame, msg.is_extended_id, msg.is_error_frame, dlc, payload)
            pos[0] += n
        return on_frame

    def on_tx(self, msg: Any) -> None:
        """A frame the controller sent that does not say so itself (the status frame)."""
        self._put(wire.frame(msg.timestamp, msg.arbitration_id, msg.is_remote_frame,
                             msg.is_extended_id, msg.is_error_frame, bytes(msg.data), False),
                  round(msg.timestamp * 1e9))

    def on_transition(self, tr: Any) -> None:
        """Each state change (a :class:`~firmware_bridge.transitions.Transition`)."""
        self._put(wire.transition(tr), tr.t_ns)

    def note(self, t_ns: int, text: str) -> None:
        """A line on ``/qolo/log`` (calibration prompts, the recorder's own notes)."""
        self._put(wire.note(t_ns, text), t_ns)

    # -- life ----------------------------------------------------------------------------
    def start(self) -> None:
        """Start the writer and wait (up to ``recorder.start_timeout_s``) until it serves
        (it opens the first file; a failure is a warning)."""
        r, w = os.pipe()
        os.set_blocking(w, False)
        try:
            self._host.start(r)
        except OSError as err:
            os.close(w)
            self._writer_gone(err)
            return
        self._fd = w
        self._hand_over()
        # the loop starts once the writer runs
        deadline = time.monotonic() + self.cfg.start_timeout_s
        while not self._n.get(SERVING) and time.monotonic() < deadline:
            time.sleep(0.005)
        if not self._n.get(SERVING) and self._host.alive():
            log.warning("recorder: the writer does not serve yet after %g s "
                        "(recorder.start_timeout_s): the loop starts, the queue holds "
                        "the records until it does", self.cfg.start_timeout_s,
                        extra={"fields": {"event": "recorder", "step": "start_wait",
                                          "timeout_s": self.cfg.start_timeout_s}})

    def close(self) -> None:
        """Note the drops not yet noted, hand the writer the ring's index, close the pipe
        (the writer takes the rest and closes its file, summary included), wait up to
        ``recorder.close_timeout_s`` for it."""
        deadline = time.monotonic() + self.cfg.close_timeout_s
        t_drop = self._drop_from_ns
        if t_drop is not None and not self._gone:  # drops not yet noted: the note goes last
            while not self._put_drop_note(t_drop) and self._fd is not None \
                    and self._host.alive() and time.monotonic() < deadline:
                self._hand_over()
                time.sleep(0.005)
            self._drop_from_ns = None
        self._hand_over()
        fd, self._fd = self._fd, None
        if fd is not None:
            os.close(fd)
        self.files, self.deleted = self._host.join(max(1.0, deadline - time.monotonic()))

    @property
    def backlog(self) -> int:
        """Records in the ring not yet taken by the writer (the index is handed over)."""
        self._hand_over()
        return self._ring.backlog()

    def figures(self) -> dict[str, Any]:
        """The recorder's counts (for the program's summary line)."""
        written, lost = self.written, self.lost
        return {"records": written + lost + self.backlog, "dropped": self.dropped,
                "lost": lost, "written": written, "files": self._n.get(FILES),
                "deleted": self._n.get(DELETED), "write_errors": self.write_errors,
                "folder": str(self.folder)}


__all__ = ["DROPPED_NOTE", "HAND_OVER_TICKS", "FlightRecorder"]
