"""The shared memory between the bench and the program's device shim (``--stimulus dac``):
one file mapped by both (:class:`PinsShared`).

The bench writes the DAC's output voltages per ADC input with the time they changed
(``time.monotonic_ns``), the pin faults and DRDY stuck; the shim reads them (a
sequence lock: the writer makes ``seq`` odd while it writes, the reader retries a
read that saw it odd or changed) and appends every conversion result the program's
driver read out (time, input, code, the voltage converted) to a ring the bench reads.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Literal

import numpy as np

from hil.sim.pins.config import ADC_INPUTS

MAGIC = 0x51_4F_4C_4F_50_49_4E_53   # "QOLOPINS"
#: conversion results kept (a 10 s scenario of 7 channels at 150 scans/s takes 10,500)
READ_RING = 1 << 17
READ_DTYPE = np.dtype([("t_ns", "<i8"), ("ain", "<i4"), ("code", "<i4"), ("mv", "<f8")])
LAYOUT = np.dtype([
    ("magic", "<u8"), ("seq", "<u8"), ("drdy_stuck", "<u4"), ("pad", "<u4"),
    ("t_update_ns", "<i8"), ("dac_mv", "<f8", (ADC_INPUTS,)), ("fault", "<i4", (ADC_INPUTS,)),
    ("n_reads", "<u8"), ("reads", READ_DTYPE, (READ_RING,))])
#: reads of a block the bench is writing before the reader takes what it saw last (the
#: bench may be preempted mid-write: its update then arrives a little later)
RETRIES = 16


class PinsShared:
    """The mapped file (module docstring): :meth:`create` (the bench) or :meth:`attach`
    (the shim)."""

    def __init__(self, path: Path, mode: Literal["r+", "w+"]) -> None:
        self.path = path
        self._m = np.memmap(path, dtype=LAYOUT, mode=mode, shape=(1,))
        self._r: Any = self._m[0]

    @classmethod
    def create(cls, path: Path) -> PinsShared:
        """A new file at ``path`` (every DAC voltage 0, no fault)."""
        path.parent.mkdir(parents=True, exist_ok=True)
        shared = cls(path, "w+")
        shared._r["magic"] = MAGIC
        return shared

    @classmethod
    def attach(cls, path: Path) -> PinsShared:
        """The bench's file at ``path``.

        Raises:
            OSError: no such file, or not one the bench made.
        """
        shared = cls(path, "r+")
        if int(shared._r["magic"]) != MAGIC:
            raise OSError(f"{path}: not a --stimulus dac pins file")
        return shared

    # -- the bench's side ------------------------------------------------------------
    def write_dac(self, t_ns: int, dac_mv: list[float]) -> None:
        """The DAC voltages at inputs 0..7 (mV) from ``t_ns`` (monotonic) on."""
        r = self._r
        r["seq"] += 1
        r["t_update_ns"] = t_ns
        r["dac_mv"][:] = dac_mv
        r["seq"] += 1

    def write_fault(self, ain: int, fault: int) -> None:
        """Input ``ain``'s pin fault (:class:`hil.sim.pins.analog.PinFault`)."""
        r = self._r
        r["seq"] += 1
        r["fault"][ain] = fault
        r["seq"] += 1

    def write_drdy_stuck(self, stuck: bool) -> None:
        """DRDY held high (no conversion seen done) from now, or released."""
        self._r["drdy_stuck"] = int(stuck)

    # -- the shim's side --------------------------------------------------------------
    def read_inputs(self) -> tuple[int, list[float], list[int]] | None:
        """(the time of the last DAC change ns, the voltages mV, the faults), consistent;
        None while the bench is writing them (after :data:`RETRIES` tries)."""
        r = self._r
        for _ in range(RETRIES):
            s0 = int(r["seq"])
            if s0 & 1:
                continue
            t, mv, fault = int(r["t_update_ns"]), r["dac_mv"].tolist(), r["fault"].tolist()
            if int(r["seq"]) == s0:
                return t, mv, fault
        return None

    def drdy_stuck(self) -> bool:
        return bool(self._r["drdy_stuck"])

    def log_read(self, t_ns: int, ain: int, code: int, mv: float) -> None:
        """One conversion result read out: at monotonic ``t_ns``, of input ``ain``."""
        r = self._r
        n = int(r["n_reads"])
        r["reads"][n % READ_RING] = (t_ns, ain, code, mv)
        r["n_reads"] = n + 1

    # -- the bench's read-back ------------------------------------------------------------
    def n_reads(self) -> int:
        """How many conversion results were logged so far."""
        return int(self._r["n_reads"])

    def reads_since(self, n0: int) -> tuple[np.ndarray, int]:
        """The results logged after the first ``n0`` (those still in the ring) and the
        count to ask from next time."""
        n = self.n_reads()
        lo = max(n0, n - READ_RING)
        idx = np.arange(lo, n) % READ_RING
        return np.array(self._r["reads"][idx], copy=True), n

    # -- after the run -------------------------------------------------------------------
    def reads(self) -> np.ndarray:
        """Every conversion result logged (the newest :data:`READ_RING`), oldest first."""
        r = self._r
        n = int(r["n_reads"])
        ring = np.array(r["reads"], copy=True)
        if n <= READ_RING:
            return ring[:n]
        k = n % READ_RING
        return np.concatenate([ring[k:], ring[:k]])

    def close(self, *, remove: bool = False) -> None:
        """Unmap (and delete the file with ``remove``)."""
        self._m.flush()
        del self._r, self._m
        if remove:
            os.unlink(self.path)


__all__ = ["READ_DTYPE", "READ_RING", "PinsShared"]
