"""Reading a capture (:func:`hil.capture.frames.read_capture`): a BLF cut after its
writer closed it is refused, one its writer never closed is read as far as it goes."""

from __future__ import annotations

from pathlib import Path

import can
import pytest

from firmware_bridge.errors import ConfigError
from hil.capture.frames import BLF_BARE_HEADER_BYTES, read_capture
from hil.cli.main import main

#: frames in the test's log: several of python-can's containers at the size below
N_FRAMES = 600
#: a container size small enough that the writer flushes containers as it goes
CONTAINER_BYTES = 2048
#: the step between the cuts tried (a prime: the cuts fall at every offset in a container)
CUT_STEP_BYTES = 13


def _frames(n: int) -> list[can.Message]:
    return [can.Message(timestamp=1000.0 + 0.002 * k, arbitration_id=0x0D + (k % 2) * 0x20,
                        is_extended_id=False, data=bytes([k % 256] * 8)) for k in range(n)]


def _write_blf(path: Path, *, close: bool) -> None:
    writer = can.BLFWriter(str(path), max_container_size=CONTAINER_BYTES)
    for msg in _frames(N_FRAMES):
        writer.on_message_received(msg)
    if close:
        writer.stop()
    else:  # a run killed mid-way: the containers written so far, the header never updated
        writer.file.flush()
        writer.file.close()


def test_a_closed_blf_is_read_whole(tmp_path: Path) -> None:
    log = tmp_path / "run.blf"
    _write_blf(log, close=True)
    frames = read_capture(log)
    assert len(frames) == N_FRAMES
    assert frames.data[-1] == bytes([(N_FRAMES - 1) % 256] * 8)


def test_a_blf_cut_after_it_was_closed_is_refused_wherever_it_was_cut(tmp_path: Path) -> None:
    """Its header records the size its writer closed it at: a shorter file is part of a
    run, and judging it would judge a run that was not the one recorded. Every cut past
    the header, whether it ends between objects (python-can reads on to the cut) or
    inside one (python-can's reader fails there), is refused as cut short."""
    log = tmp_path / "run.blf"
    _write_blf(log, close=True)
    whole = log.read_bytes()
    cut = tmp_path / "cut.blf"
    for size in range(BLF_BARE_HEADER_BYTES, len(whole), CUT_STEP_BYTES):
        cut.write_bytes(whole[:size])
        with pytest.raises(ConfigError) as err:
            read_capture(cut)
        msg = str(err.value)
        assert msg.startswith(str(cut)), msg
        assert f"a BLF cut short: {size} bytes of the {len(whole)}" in msg, msg


def test_a_blf_its_writer_never_closed_is_read_as_far_as_it_goes(tmp_path: Path) -> None:
    """Nothing recorded is lost: a killed run's log keeps the bare header's size, and every
    container its writer flushed is read."""
    log = tmp_path / "killed.blf"
    _write_blf(log, close=False)
    frames = read_capture(log)
    assert 0 < len(frames) < N_FRAMES   # the last container was still in the writer's buffer
    assert frames.data[0] == bytes([0] * 8)


def test_check_log_refuses_a_cut_blf_in_one_line(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    log = tmp_path / "run.blf"
    _write_blf(log, close=True)
    cut = tmp_path / "cut.blf"
    cut.write_bytes(log.read_bytes()[:3000])
    out = tmp_path / "out"
    assert main(["check-log", str(cut), "--vehicle", "qolo", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "cut.blf" in err and "cut short" in err
    assert not out.exists()
