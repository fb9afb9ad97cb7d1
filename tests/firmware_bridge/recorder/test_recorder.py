"""The flight recorder on its own: rotation by size and age, the disk budget (oldest
first), a full disk, the taps never blocking (a full queue drops and counts), and the
reader's recovery and refusals (cut short, corrupt, foreign, another run)."""

from __future__ import annotations

import errno
import io
import os
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import IO

import pytest
from mcap_ros2.writer import Writer as Ros2Writer

from firmware_bridge.config import load_vehicle
from firmware_bridge.errors import ConfigError
from firmware_bridge.recorder import FlightRecorder, SessionInfo
from firmware_bridge.recorder.files import recording_files
from firmware_bridge.recorder.reader import open_recording
from tests.support.processes import realtime_here

VEHICLE = load_vehicle("qolo")
MiB = 1 << 20


def info(session: str = "ab" * 16, origin: int = 10**18) -> SessionInfo:
    return SessionInfo(session_id=session, origin_unix_ns=origin, vehicle_name="qolo",
                       vehicle_text="name: qolo\n", profile_text="rider: r\n", rider="r",
                       channels=tuple(VEHICLE.channels), motion_rate_hz=500,
                       intent_rate_hz=150, program="tests")


class Frame:
    """A frame as the drive protocol hands it to the recorder."""

    def __init__(self, t_s: float, payload: bytes, is_rx: bool) -> None:
        self.timestamp, self.data, self.is_rx = t_s, payload, is_rx
        self.arbitration_id, self.is_remote_frame = 0x0D, False
        self.is_extended_id = self.is_error_frame = False


def recorder(folder: Path, opener: object = None, **cfg: object) -> FlightRecorder:
    """A recorder; with ``opener`` (a faked disk) its writer runs on a thread of this
    process (a function does not cross to the writer process)."""
    c = VEHICLE.recorder.model_copy(update={"fsync": False, "flush_period_s": 0.05, **cfg})
    return FlightRecorder(c, folder, info(), VEHICLE.geometry,  # type: ignore[arg-type]
                          in_process=opener is not None, opener=opener)


def feed(rec: FlightRecorder, n: int, t0: int = 0) -> None:
    for k in range(n):
        rec.on_frame(Frame((t0 + k) * 2e-3, bytes((k * 7 + j) & 0xFF for j in range(8)),
                           bool(k % 2)))


def test_frames_round_trip_in_order(tmp_path: Path) -> None:
    rec = recorder(tmp_path)
    rec.start()
    feed(rec, 1000)
    rec.close()
    got = list(open_recording(recording_files(tmp_path)).records())
    assert [r.t_ns for r in got] == [k * 2_000_000 for k in range(1000)]
    assert [r.topic for r in got[:2]] == ["/can/tx", "/can/rx"]
    assert got[3].fields[5] == bytes((21 + j) & 0xFF for j in range(8))
    assert rec.figures()["dropped"] == 0 and rec.figures()["written"] == 1000


def test_files_rotate_by_size_and_the_budget_deletes_the_oldest(tmp_path: Path) -> None:
    rec = recorder(tmp_path, max_file_bytes=MiB, disk_budget_bytes=2 * MiB,
                   chunk_bytes=64 << 10, compression="none")
    rec.start()
    for i in range(14):  # ~40 bytes a frame uncompressed: about 5 MiB in all
        feed(rec, 10_000, i * 10_000)
        while rec.figures()["written"] < (i + 1) * 10_000:
            import time
            time.sleep(0.01)
    rec.close()
    files = recording_files(tmp_path)
    assert len(rec.files) >= 4 and rec.deleted  # several files, the oldest gone
    assert sum(p.stat().st_size for p in files) <= 2 * MiB + MiB  # budget + the last one
    assert Path(rec.deleted[0]).name == Path(rec.files[0]).name  # the oldest first
    indexes = [int(p.stem.rsplit("_", 1)[1]) for p in files]
    assert indexes == sorted(indexes) and indexes[0] != 0
    with pytest.raises(ConfigError, match="replay from the run's first file"):
        open_recording(files)


def test_files_rotate_by_age(tmp_path: Path) -> None:
    now = [0.0]
    c = VEHICLE.recorder.model_copy(update={"fsync": False, "max_file_age_s": 10.0})
    rec = FlightRecorder(c, tmp_path, info(), VEHICLE.geometry, in_process=True,
                         clock_s=lambda: now[0])
    rec.start()
    for i in range(3):
        feed(rec, 10, i * 10)
        import time
        time.sleep(0.1)
        now[0] += 11.0
        time.sleep(0.1)
    rec.close()
    files = sorted(recording_files(tmp_path))
    assert len(files) >= 3
    got = [r.t_ns for r in open_recording(files).records()]
    assert got == sorted(got) and len(got) == 30


def test_a_full_disk_drops_the_oldest_file_and_never_raises(tmp_path: Path) -> None:
    old = tmp_path / "qolo_20000101T000000Z_old00000_000.mcap"
    old.write_bytes(b"x" * 1000)
    calls = [0]

    def opener(path: Path) -> IO[bytes]:
        calls[0] += 1
        if calls[0] == 1:
            raise OSError(errno.ENOSPC, "No space left on device")
        return path.open("wb")
    rec = recorder(tmp_path, opener=opener)
    rec.start()
    feed(rec, 100)
    rec.close()
    assert not old.exists() and str(old) in rec.deleted and rec.write_errors == 1
    assert len(list(open_recording(recording_files(tmp_path)).records())) == 100


def test_a_recorder_that_cannot_write_is_a_warning_and_counts_its_losses(
        tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    def opener(path: Path) -> IO[bytes]:
        raise OSError(errno.EACCES, "Permission denied")
    rec = recorder(tmp_path / "ro", opener=opener)
    rec.start()
    feed(rec, 50)
    rec.close()
    assert rec.figures()["lost"] == 50 and rec.figures()["files"] == 0
    assert "controller goes on" in caplog.text


def test_a_writer_slow_to_start_is_waited_for_start_timeout_s_then_catches_up(
        tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    """recorder.start_timeout_s bounds the program's wait for its writer (a writer's
    Python start-up under emulation took 21 s); past it the loop goes on with a warning,
    the queue holds the records, and the writer writes them all once it serves, within
    recorder.close_timeout_s of the close."""
    gate = threading.Event()

    def opener(path: Path) -> IO[bytes]:
        assert gate.wait(30.0), "the test never let the writer start"
        return path.open("wb")
    rec = recorder(tmp_path, opener=opener, start_timeout_s=0.1, close_timeout_s=30.0)
    t0 = time.monotonic()
    rec.start()
    waited = time.monotonic() - t0
    assert 0.1 <= waited < 10.0                       # the bound, not the writer
    assert "does not serve yet after 0.1 s (recorder.start_timeout_s)" in caplog.text
    feed(rec, 300)                                    # taken while the writer starts
    gate.set()
    rec.close()
    assert rec.figures()["written"] == 300 and rec.figures()["dropped"] == 0
    assert len(list(open_recording(recording_files(tmp_path)).records())) == 300


def test_close_waits_at_most_close_timeout_s_for_a_stuck_writer(tmp_path: Path) -> None:
    gate = threading.Event()

    def opener(path: Path) -> IO[bytes]:
        gate.wait(30.0)
        return path.open("wb")
    rec = recorder(tmp_path, opener=opener, start_timeout_s=0.05, close_timeout_s=0.2)
    rec.start()
    feed(rec, 10)
    t0 = time.monotonic()
    rec.close()
    took = time.monotonic() - t0
    gate.set()
    assert 0.2 <= took < 10.0 and rec.figures()["written"] == 0


@pytest.mark.parametrize("key", ["start_timeout_s", "close_timeout_s"])
@pytest.mark.parametrize("bad", [0.0, -1.0, 601.0, float("nan"), "10"])
def test_the_writer_timeouts_are_bounded(key: str, bad: object) -> None:
    from firmware_bridge.config.recorder import RecorderConfig

    with pytest.raises(ValueError, match=key):
        RecorderConfig.model_validate({key: bad}, strict=True)   # as a vehicle file is read


def test_a_full_queue_drops_and_counts_without_waiting(tmp_path: Path) -> None:
    rec = recorder(tmp_path, queue_records=1024)  # not started: nothing drains the ring
    feed(rec, 5000)  # 29 bytes a frame record; the ring: 1024 records of 64 bytes
    kept = 1024 * 64 // 29
    assert rec.figures()["records"] == kept and rec.figures()["dropped"] == 5000 - kept


def test_the_writer_process_follows_the_ring_round_many_times(tmp_path: Path) -> None:
    """A 64 KiB ring (1024 records), 30,000 frames (about 13 laps), handed over in
    bursts: every frame in the file, in order, none dropped."""
    rec = recorder(tmp_path, queue_records=1024)
    rec.start()
    for i in range(30):
        feed(rec, 1000, i * 1000)
        deadline = time.monotonic() + 30.0
        while rec.backlog > 500 and time.monotonic() < deadline:
            time.sleep(0.005)
    rec.close()
    got = [r.t_ns for r in open_recording(recording_files(tmp_path)).records()]
    assert rec.dropped == 0 and got == [k * 2_000_000 for k in range(30_000)]


def test_drops_are_noted_where_they_began(tmp_path: Path) -> None:
    rec = recorder(tmp_path, queue_records=1024)
    feed(rec, 3000)  # not started: the ring fills, the rest is dropped
    kept = 1024 * 64 // 29
    rec.start()
    deadline = time.monotonic() + 30.0
    while rec.backlog and time.monotonic() < deadline:
        time.sleep(0.005)
    feed(rec, 10, 5000)  # after the writer took the ring: the note, then these
    rec.close()
    got = list(open_recording(recording_files(tmp_path)).records())
    note = next(r for r in got if r.topic == "/qolo/log")
    assert rec.dropped == 3000 - kept and note.t_ns == kept * 2_000_000
    assert f"{3000 - kept} record(s)" in str(note.fields)
    assert [r.t_ns for r in got if r.topic != "/qolo/log"][-10:] == [
        (5000 + k) * 2_000_000 for k in range(10)]


def _one_file(tmp_path: Path, n: int = 3000) -> Path:
    rec = recorder(tmp_path, chunk_bytes=4096)
    rec.start()
    feed(rec, n)
    rec.close()
    return recording_files(tmp_path)[0]


@pytest.mark.parametrize("keep", [0.35, 0.7, 0.99])
def test_a_file_cut_short_keeps_every_whole_chunk(tmp_path: Path, keep: float) -> None:
    p = _one_file(tmp_path)
    data = p.read_bytes()
    p.write_bytes(data[:int(len(data) * keep)])
    rec = open_recording([p])
    t = [r.t_ns for r in rec.records()]
    assert rec.notes and 0 < len(t) <= 3000 and t == [k * 2_000_000 for k in range(len(t))]
    assert len(t) < 3000 or keep > 0.9  # a cut in the summary loses no message


def test_a_corrupt_byte_anywhere_is_read_or_refused_in_one_line(tmp_path: Path) -> None:
    """Eight bytes flipped at each of 49 places (length fields, chunk data, the summary):
    the file reads, or is refused with a ConfigError; never another error, never a
    read sized by a corrupt length field (that was a MemoryError)."""
    data = _one_file(tmp_path).read_bytes()
    bad = tmp_path / "bad.mcap"
    refused = 0
    for at in range(8, len(data) - 8, max(1, (len(data) - 16) // 48)):
        bad.write_bytes(data[:at] + bytes(b ^ 0xFF for b in data[at:at + 8]) + data[at + 8:])
        try:
            list(open_recording([bad]).records())
        except ConfigError as err:
            refused += 1
            assert "\n" not in str(err)
    assert refused > 24  # most places hold something a reader checks


def test_corrupt_truncated_to_nothing_foreign_and_mixed_files_are_refused(tmp_path: Path) -> None:
    p = _one_file(tmp_path)
    data = bytearray(p.read_bytes())
    corrupt = tmp_path / "corrupt.mcap"
    mid = len(data) // 2
    corrupt.write_bytes(bytes(data[:mid]) + bytes(b ^ 0x5A for b in data[mid:mid + 4096])
                        + bytes(data[mid + 4096:]))
    with pytest.raises(ConfigError, match="corrupt"):
        list(open_recording([corrupt]).records())
    short = tmp_path / "short.mcap"
    short.write_bytes(bytes(data[:200]))
    with pytest.raises(ConfigError, match="truncated before its metadata"):
        open_recording([short])
    for n in (0, 5):  # nothing, or a part of the magic: a file cut short at once
        short.write_bytes(bytes(data[:n]))
        with pytest.raises(ConfigError, match="truncated before its metadata"):
            open_recording([short])
    tiny = tmp_path / "tiny.mcap"
    tiny.write_bytes(b"foo")
    with pytest.raises(ConfigError, match="not an MCAP file"):
        open_recording([tiny])
    buf = io.BytesIO()
    w = Ros2Writer(buf)
    w.finish()
    foreign = tmp_path / "foreign.mcap"
    foreign.write_bytes(buf.getvalue())
    with pytest.raises(ConfigError, match="not a qolo flight recording"):
        open_recording([foreign])
    other = tmp_path / "other"
    other.mkdir()
    c = VEHICLE.recorder.model_copy(update={"fsync": False})
    r2 = FlightRecorder(c, other, info(session="cd" * 16), VEHICLE.geometry)
    r2.start()
    feed(r2, 10)
    r2.close()
    with pytest.raises(ConfigError, match="from another run"):
        open_recording([p, recording_files(other)[0]])
    with pytest.raises(ConfigError, match="not found"):
        open_recording([tmp_path / "missing.mcap"])


def _policy_settles(tid: int) -> int:
    deadline = time.monotonic() + 5.0
    while os.sched_getscheduler(tid) != os.SCHED_OTHER and time.monotonic() < deadline:
        time.sleep(0.01)
    return os.sched_getscheduler(tid)


@pytest.mark.parametrize("in_process", [False, True])
def test_the_writer_leaves_the_programs_real_time_class(tmp_path: Path, in_process: bool) -> None:
    with realtime_here(5) as granted:
        if not granted:
            pytest.skip("SCHED_FIFO is not permitted here")
        c = VEHICLE.recorder.model_copy(update={"fsync": False})
        rec = FlightRecorder(c, tmp_path, info(), VEHICLE.geometry, in_process=in_process)
        rec.start()  # started from a SCHED_FIFO thread, as the program starts it
        try:
            if in_process:
                writer = next(t for t in threading.enumerate() if t.name == "qolo-recorder")
                assert writer.native_id is not None
                tid = writer.native_id
            else:
                assert rec.writer_pid is not None and rec.writer_pid != os.getpid()
                tid = rec.writer_pid
            assert _policy_settles(tid) == os.SCHED_OTHER
            assert os.sched_getscheduler(0) == os.SCHED_FIFO  # the control thread stays
        finally:
            rec.close()


_KILLED = """
import sys, time
from pathlib import Path
from firmware_bridge.config import load_vehicle
from firmware_bridge.recorder import FlightRecorder, SessionInfo
v = load_vehicle("qolo")
info = SessionInfo(session_id="ef" * 16, origin_unix_ns=10**18, vehicle_name="qolo",
                   vehicle_text="", profile_text="", rider="r", channels=tuple(v.channels),
                   motion_rate_hz=500, intent_rate_hz=150, program="tests")
cfg = v.recorder.model_copy(update={"fsync": False, "flush_period_s": 30.0})
rec = FlightRecorder(cfg, Path(sys.argv[1]), info, v.geometry)
rec.start()
n = int(sys.argv[2])
for k in range(n):
    rec.note(k * 2_000_000, f"line {k}")
rec.backlog  # the last batch handed over
print(rec.writer_pid, flush=True)
time.sleep(600)
"""


def _gone(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return True
    return stat[stat.rindex(")") + 2] in "ZX"


def test_a_program_killed_leaves_no_writer_and_a_whole_file(tmp_path: Path) -> None:
    """SIGKILL of the program (no close, the chunk in progress never flushed by it): the
    writer process reads to the pipe's end, writes every record, closes the file with
    its summary and exits (no orphan)."""
    import signal
    import subprocess
    import sys

    from tests.support import processes
    root = Path(__file__).resolve().parents[3]
    n = 20000
    proc = processes.start([sys.executable, "-c", _KILLED, str(tmp_path), str(n)], cwd=root,
                           stdout=subprocess.PIPE)
    try:
        assert proc.stdout is not None
        pid = int(proc.stdout.readline())
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
        deadline = time.monotonic() + 30.0
        while not _gone(pid) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert _gone(pid), "the writer outlived the program by 30 s"
    finally:
        processes.end(proc, signal.SIGKILL)
    rec = open_recording(recording_files(tmp_path))
    got = [r.t_ns for r in rec.records()]
    assert got == [k * 2_000_000 for k in range(n)]
    assert not rec.notes  # closed with its summary: nothing read chunk by chunk


def test_the_writer_process_imports_no_config_validation() -> None:
    # the writer's start-up is its own Python's and the MCAP library's: it gets plain
    # bounds (WriterBounds), not the config models, so neither pydantic nor the CAN
    # side is imported (in the emulated guest that import took most of 8.6-41 s)
    code = ("import sys; from firmware_bridge.recorder.host import child_main; "
            "print(sorted(m for m in ('pydantic', 'can', 'firmware_bridge.config', "
            "'firmware_bridge.recorder.recorder') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=60).stdout
    assert out.strip() == "[]", out
