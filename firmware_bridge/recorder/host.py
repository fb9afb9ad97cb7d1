"""Where the recorder's writer runs: a process of its own, or (tests) a thread.

:class:`ProcessHost` starts ``python -c`` :func:`child_main` with two descriptors: the
read end of the hand-over pipe and a ``memfd`` holding the shared counters
(:class:`~firmware_bridge.recorder.writer.Counters`) and the records' ring
(:mod:`~firmware_bridge.recorder.ring`); its setup (the bounds as plain
:class:`~firmware_bridge.recorder.writer.WriterBounds`, the folder, the session) comes
pickled on its standard input, once (the child imports no config validation: its
start-up is its Python's and the MCAP library's); its log lines and,
at its end, the names of the files it wrote and deleted come back as JSON lines on
its standard output, read by a thread of the program that sleeps in ``read`` (it
wakes for a log line, a few a file). The child ignores SIGINT and SIGTERM (a Ctrl-C
or a service stop reaches the whole process group: the program stops the vehicle
first, then closes the pipe) and ends at the pipe's end of file: when the program
closes it, or when the program dies (SIGKILL too: the kernel closes its end), after
writing what it had and closing the file. It also ends if it finds itself
reparented. It is started at SCHED_OTHER (from a helper thread that leaves the
program's real-time class first), so it never competes with the control loop at
its priority, and it shares no interpreter with it.

:class:`ThreadHost` runs the same :class:`~firmware_bridge.recorder.writer.RecordWriter`
on a thread of the program: for a test that fakes the disk or the clock, and for
the benchmark's comparison.
"""

from __future__ import annotations

import json
import logging
import mmap
import os
import pickle
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

from firmware_bridge.recorder.files import SessionInfo
from firmware_bridge.recorder.ring import RingConsumer, block_bytes
from firmware_bridge.recorder.writer import (
    COUNTERS_BYTES,
    Counters,
    RecordWriter,
    WriterBounds,
    leave_real_time,
)

if TYPE_CHECKING:   # the child gets plain WriterBounds: it never imports the config
    from firmware_bridge.config import GeometryConfig, RecorderConfig

log = logging.getLogger("qolo.recorder")

_CHILD = "from firmware_bridge.recorder.host import child_main; child_main()"
#: the files written and deleted, as the writer reports them at its end
Report = tuple[list[str], list[str]]


def _log(level: int, msg: str, fields: dict[str, Any]) -> None:
    log.log(level, msg, extra={"fields": fields} if fields else None)


class ThreadHost:
    """The writer on a thread of this process (shares the interpreter with the caller)."""

    def __init__(self, cfg: RecorderConfig, folder: Path, info: SessionInfo,
                 geometry: GeometryConfig, *,
                 opener: Callable[[Path], IO[bytes]] | None = None,
                 clock_s: Callable[[], float] = time.monotonic) -> None:
        shared = memoryview(bytearray(COUNTERS_BYTES + block_bytes(cfg.queue_records)))
        self.counters = Counters(shared[:COUNTERS_BYTES])
        #: the records' ring (:mod:`.ring`), shared with the writer
        self.ring = shared[COUNTERS_BYTES:]
        self._writer = RecordWriter(WriterBounds.of(cfg, geometry), folder, info, self.counters,
                                    _log,
                                    opener=opener, clock_s=clock_s,
                                    cpu_ns=time.thread_time_ns)
        self._thread: threading.Thread | None = None
        self.pid: int | None = None

    def start(self, read_fd: int) -> None:
        """Serve the pipe's read end ``read_fd`` (closed at the end)."""
        def run() -> None:
            leave_real_time()
            try:
                self._writer.serve(read_fd, RingConsumer(self.ring))
            finally:
                os.close(read_fd)
        self._thread = threading.Thread(target=run, name="qolo-recorder", daemon=True)
        self._thread.start()

    def alive(self) -> bool:
        """The writer serves (started and not ended)."""
        return self._thread is not None and self._thread.is_alive()

    def join(self, timeout_s: float) -> Report:
        """Wait for the writer's end (after the pipe is closed); what it wrote."""
        if self._thread is not None:
            self._thread.join(timeout_s)
        return list(self._writer.files), list(self._writer.deleted)


class ProcessHost:
    """The writer in a child process (see the module docstring)."""

    def __init__(self, cfg: RecorderConfig, folder: Path, info: SessionInfo,
                 geometry: GeometryConfig) -> None:
        #: what the child gets on its stdin (plain values: no config models to unpickle)
        self._setup = (WriterBounds.of(cfg, geometry), folder, info)
        size = COUNTERS_BYTES + block_bytes(cfg.queue_records)
        self._memfd = os.memfd_create("qolo-recorder", os.MFD_CLOEXEC)
        os.ftruncate(self._memfd, size)
        self._mm = mmap.mmap(self._memfd, size)
        self.counters = Counters(self._mm)
        #: the records' ring (:mod:`.ring`), shared with the writer process
        self.ring = memoryview(self._mm)[COUNTERS_BYTES:]
        self._proc: subprocess.Popen[bytes] | None = None
        self._reader: threading.Thread | None = None
        self._report: Report = ([], [])
        self.pid: int | None = None

    def start(self, read_fd: int) -> None:
        """Start the child on ``read_fd`` (this process's copy is closed). Raises
        OSError when the child cannot be started."""
        err: list[BaseException] = []

        def spawn() -> None:  # from a thread at SCHED_OTHER: the child is born there
            leave_real_time()
            try:
                self._proc = subprocess.Popen(
                    [sys.executable, "-c", _CHILD], stdin=subprocess.PIPE,
                    stdout=subprocess.PIPE, pass_fds=(read_fd, self._memfd))
            except (OSError, ValueError) as e:  # handed to the caller's thread
                err.append(e)
        t = threading.Thread(target=spawn, name="qolo-recorder-spawn")
        t.start()
        t.join()
        os.close(read_fd)
        os.close(self._memfd)
        if err:
            raise OSError(f"recorder: cannot start the writer: {err[0]}") from err[0]
        proc = self._proc
        assert proc is not None and proc.stdin is not None
        self.pid = proc.pid
        try:
            proc.stdin.write(pickle.dumps((*self._setup, read_fd, self._memfd)))
            proc.stdin.close()
        except OSError:
            pass  # the child is gone: the pipe says so to the taps
        self._reader = threading.Thread(target=self._read, name="qolo-recorder-log",
                                        daemon=True)
        self._reader.start()

    def alive(self) -> bool:
        """The writer process runs (started and not ended)."""
        return self._proc is not None and self._proc.poll() is None

    def _read(self) -> None:
        proc = self._proc
        assert proc is not None and proc.stdout is not None
        for line in proc.stdout:
            try:
                msg = json.loads(line)
            except ValueError:
                continue
            if "report" in msg:
                self._report = (list(msg["report"]["files"]), list(msg["report"]["deleted"]))
            else:
                _log(int(msg["level"]), str(msg["msg"]), dict(msg["fields"]))

    def join(self, timeout_s: float) -> Report:
        """Wait up to ``timeout_s`` for the child's end (after the pipe is closed),
        then kill it (what it wrote of its last chunk is lost); what it wrote."""
        proc = self._proc
        if proc is not None:
            try:
                proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                log.warning("recorder: the writer did not finish within %g s: killed",
                            timeout_s)
                proc.kill()
                proc.wait()
            if self._reader is not None:
                self._reader.join(timeout_s)
            if proc.stdout is not None:
                proc.stdout.close()
            self._proc = None
        return self._report


def child_main() -> None:
    """The writer process: setup from stdin, records from the ring, JSON lines out."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    leave_real_time()
    cfg, folder, info, fd, memfd = pickle.load(sys.stdin.buffer)
    mm = mmap.mmap(memfd, COUNTERS_BYTES + block_bytes(cfg.queue_records))
    out = sys.stdout
    parent = os.getppid()

    def emit(level: int, msg: str, fields: dict[str, Any]) -> None:
        try:
            out.write(json.dumps({"level": level, "msg": msg, "fields": fields}) + "\n")
            out.flush()
        except (OSError, ValueError):  # the program is gone: nobody to tell
            pass
    writer = RecordWriter(cfg, folder, info, Counters(mm), emit)
    writer.serve(fd, RingConsumer(memoryview(mm)[COUNTERS_BYTES:]),
                 alive=lambda: os.getppid() == parent)
    try:
        out.write(json.dumps({"report": {"files": writer.files,
                                         "deleted": writer.deleted}}) + "\n")
        out.flush()
    except (OSError, ValueError):
        pass
    os._exit(0)  # the file is closed; nothing left to flush (stdout may be a broken pipe)


__all__ = ["ProcessHost", "Report", "ThreadHost", "child_main"]
