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
        ConfigError: the file is missing, its format unknown, python-can cannot read it,
            or it is a BLF cut short (shorter than the size its header records).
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
        if cut := _blf_cut(p, blf_file_size):   # a BLF cut short fails mid-object: say so
            raise ConfigError(str(p), "CAPTURE", cut) from err
        what = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise ConfigError(str(p), "CAPTURE", f"python-can cannot read it as a CAN log "
                          f"({what})") from err
    cut = _blf_cut(p, blf_file_size)
    if not ids:
        raise ConfigError(str(p), "CAPTURE", "no CAN frames in the capture"
                          + (f" ({cut})" if cut else ""))
    if cut:
        raise ConfigError(str(p), "CAPTURE", cut)
    ta = np.asarray(t, dtype=np.float64)
    return Frames(ta - ta[0], np.asarray(ids, dtype=np.int64), np.asarray(dlc, dtype=np.int64),
                  data, np.asarray(remote, dtype=bool), errors)


def _blf_cut(path: Path, header_file_size: int | None) -> str | None:
    """Why a BLF is refused as cut short, or None (not a BLF, or whole).

    A BLF whose writer closed it records its size in its header; a file shorter than
    that was cut after it was written (a copy or download cut off), and its checks would
    judge part of a run as the whole. A BLF its writer never closed (a run killed
    mid-way) keeps the size of a bare header, and is read as far as it goes.
    """
    if header_file_size is None or header_file_size <= BLF_BARE_HEADER_BYTES:
        return None
    actual = path.stat().st_size
    if actual >= header_file_size:
        return None
    return (f"a BLF cut short: {actual} bytes of the {header_file_size} its header records "
            "(a copy cut off?)")


__all__ = ["Frames", "read_capture"]
