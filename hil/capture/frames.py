"""A captured CAN log as arrays, read with python-can's reader for its format
(BLF, ASC, candump ``-L`` ``.log``, or any format ``can.LogReader`` reads)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import can
import numpy as np
from can.io.blf import FILE_HEADER_SIZE

from firmware_bridge.errors import ConfigError

#: the size a BLF's header records until its writer closes it (python-can's writer
#: writes a bare header first and the real size at ``stop()``)
BLF_BARE_HEADER_BYTES = FILE_HEADER_SIZE


@dataclass
class Frames:
    """A capture's data frames as arrays: time (s since the first frame), id, DLC, payload."""

    t_s: np.ndarray
    ids: np.ndarray
    dlc: np.ndarray
    data: list[bytes]
    remote: np.ndarray
    error_frames: int = 0

    def __len__(self) -> int:
        return len(self.ids)


def read_capture(path: str | Path) -> Frames:
    """Every frame of a capture, with python-can's reader for its format.

    Raises:
        ConfigError: the file is missing, its format unknown, or python-can cannot read it.
    """
    p = Path(path)
    if not p.is_file():
        raise ConfigError(str(p), "CAPTURE", "no such capture file")
    t: list[float] = []
    ids: list[int] = []
    dlc: list[int] = []
    data: list[bytes] = []
    remote: list[bool] = []
    errors = 0
    blf_file_size = None
    try:
        with can.LogReader(str(p)) as reader:
            if isinstance(reader, can.BLFReader):
                blf_file_size = int(reader.file_size)
            for msg in reader:
                if msg.is_error_frame:
                    errors += 1
                    continue
                t.append(float(msg.timestamp))
                ids.append(int(msg.arbitration_id))
                dlc.append(int(msg.dlc))
                data.append(bytes(msg.data))
                remote.append(bool(msg.is_remote_frame))
    except Exception as err:
        what = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise ConfigError(str(p), "CAPTURE", f"python-can cannot read it as a CAN log "
                          f"({what})") from err
    if not ids:
        raise ConfigError(str(p), "CAPTURE", "no CAN frames in the capture")
    if blf_file_size is not None:
        _refuse_a_cut_blf(p, blf_file_size)
    ta = np.asarray(t, dtype=np.float64)
    return Frames(ta - ta[0], np.asarray(ids, dtype=np.int64), np.asarray(dlc, dtype=np.int64),
                  data, np.asarray(remote, dtype=bool), errors)


def _refuse_a_cut_blf(path: Path, header_file_size: int) -> None:
    """A BLF whose writer closed it records its size in its header; a file shorter than
    that was cut after it was written (a copy or download cut off) and would be judged on
    part of its run. A BLF its writer never closed (a run killed mid-way) keeps the
    placeholder size of a bare header, and is read as far as it goes.

    Raises:
        ConfigError: the file is shorter than its header's size.
    """
    actual = path.stat().st_size
    if header_file_size > BLF_BARE_HEADER_BYTES and actual < header_file_size:
        raise ConfigError(str(path), "CAPTURE", f"a BLF cut short: {actual} bytes of the "
                          f"{header_file_size} its header records (a copy cut off?)")


__all__ = ["Frames", "read_capture"]
