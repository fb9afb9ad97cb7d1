"""Recordings of raw ADC channels as CSV (used by calibration and replay).

Format: a header row ``t_s`` then one column per channel name of the vehicle
(``vehicle.channels``; columns in any order, every channel present, no unknown
column), then one row per sample: ``t_s`` in seconds, strictly increasing, and
each channel's raw value in ADC units (mV on the reference board). All values
are finite decimal numbers. Lines starting with ``#`` are comments.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from firmware_bridge.bounds import MAX_RECORDING_BYTES
from firmware_bridge.config import VehicleConfig
from firmware_bridge.errors import ConfigError

TIME_COLUMN = "t_s"


@dataclass(frozen=True, eq=False)
class Recording:
    """A recording: ``t_s`` (T,) seconds, ``values`` (T, n) ADC units in ``channels`` order."""

    t_s: np.ndarray
    channels: tuple[str, ...]
    values: np.ndarray

    def __post_init__(self) -> None:
        if self.t_s.ndim != 1 or self.values.shape != (self.t_s.shape[0], len(self.channels)):
            raise ValueError(f"values must be (T, {len(self.channels)}) with T = len(t_s); "
                             f"got t_s {self.t_s.shape}, values {self.values.shape}")

    @property
    def duration_s(self) -> float:
        """The time the samples cover, seconds: first to last sample plus one (median)
        sample period, so N samples at rate f cover N/f s (0.0 when < 2 samples)."""
        if self.t_s.size < 2:
            return 0.0
        return float(self.t_s[-1] - self.t_s[0] + np.median(np.diff(self.t_s)))


def _number(text: str, file: str, column: str, line: int) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ConfigError(file, column, f"expected a number, got {text.strip()[:30]!r}",
                          line=line) from None
    if not math.isfinite(value):
        raise ConfigError(file, column, f"expected a finite number, got {text.strip()!r}",
                          line=line)
    return value


def _header(header: list[str], file: str, line: int, vehicle: VehicleConfig) -> list[int]:
    """Column index in the file of t_s and each vehicle channel (t_s first)."""
    names = [h.strip() for h in header]
    seen: set[str] = set()
    for name in names:
        if name in seen:
            raise ConfigError(file, name, "column listed twice in the header", line=line)
        seen.add(name)
    known = {TIME_COLUMN, *vehicle.channels}
    for name in names:
        if name not in known:
            raise ConfigError(file, name or "(empty)", f"unknown column for vehicle "
                              f"{vehicle.name!r} (expected {TIME_COLUMN} and "
                              f"{', '.join(vehicle.channels)})", line=line)
    for name in (TIME_COLUMN, *vehicle.channels):
        if name not in seen:
            raise ConfigError(file, name, "missing column in the header", line=line)
    return [names.index(name) for name in (TIME_COLUMN, *vehicle.channels)]


def read_recording_csv(path: str | Path, vehicle: VehicleConfig) -> Recording:
    """Read a recording CSV for ``vehicle``; values returned in vehicle.channels order.

    Raises:
        ConfigError: missing/unreadable file, bad header, a bad number, t_s not
            strictly increasing, no samples; naming file, line and column.
    """
    file = str(path)
    try:
        size = Path(path).stat().st_size
        if size > MAX_RECORDING_BYTES:
            raise ConfigError(file, "", f"recording too large ({size} bytes; at most "
                              f"{MAX_RECORDING_BYTES} bytes)")
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(file, "", "recording file not found") from None
    except IsADirectoryError:
        raise ConfigError(file, "", "is a folder, expected a recording CSV") from None
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(file, "", f"cannot read recording ({err})") from err
    order: list[int] | None = None
    width = 0
    times: list[float] = []
    rows: list[list[float]] = []
    for lineno, row in enumerate(csv.reader(text.splitlines()), start=1):
        if not row or not "".join(row).strip() or row[0].lstrip().startswith("#"):
            continue
        if order is None:
            order = _header(row, file, lineno, vehicle)
            width = len(row)
            continue
        if len(row) != width:
            raise ConfigError(file, "", f"expected {width} fields, got {len(row)}", line=lineno)
        t = _number(row[order[0]], file, TIME_COLUMN, lineno)
        if times and not t > times[-1]:
            raise ConfigError(file, TIME_COLUMN, f"must be strictly increasing "
                              f"({t!r} after {times[-1]!r})", line=lineno)
        times.append(t)
        rows.append([_number(row[k], file, ch, lineno)
                     for k, ch in zip(order[1:], vehicle.channels, strict=True)])
    if order is None:
        raise ConfigError(file, "", f"empty recording (expected a header {TIME_COLUMN},"
                          f"{','.join(vehicle.channels)})")
    if not rows:
        raise ConfigError(file, "", "recording has a header but no samples")
    return Recording(np.asarray(times, dtype=float), tuple(vehicle.channels),
                     np.asarray(rows, dtype=float))


def write_recording_csv(rec: Recording, path: str | Path) -> None:
    """Write ``rec`` as a recording CSV (exact float round trip via repr)."""
    with Path(path).open("w", encoding="utf-8", newline="") as fh:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow([TIME_COLUMN, *rec.channels])
        for t, row in zip(rec.t_s.tolist(), rec.values.tolist(), strict=True):
            writer.writerow([repr(float(t)), *(repr(float(v)) for v in row)])


__all__ = ["TIME_COLUMN", "Recording", "read_recording_csv", "write_recording_csv"]
