"""Command-line value types shared by ``qolo-controller`` and the ``hil`` commands.

Each is an argparse ``type=``: it turns the text into a value or raises
:class:`argparse.ArgumentTypeError` with what was expected, so argparse refuses the
option in one line (exit 2) before anything is opened. The bounds are the ones the
vehicle file's models use (:mod:`firmware_bridge.bounds`), so an option can never ask
for what a file could not.
"""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Callable

from firmware_bridge.bounds import MAX_BITRATE, MAX_RATE_HZ, MAX_RUN_S, MAX_SEED, MAX_TIMEOUT_S

#: SCHED_FIFO priorities Linux accepts
RT_PRIORITY_RANGE = (1, 99)


def int_in(lo: int, hi: int, unit: str = "") -> Callable[[str], int]:
    """A whole number in ``lo..hi`` (``unit`` appended to the message)."""
    suffix = f" {unit}" if unit else ""

    def parse(text: str) -> int:
        try:
            value = int(text, 10)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected a whole number in {lo}..{hi}{suffix}, got {text!r}") from None
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(
                f"expected a whole number in {lo}..{hi}{suffix}, got {value}")
        return value
    parse.__name__ = "int"   # argparse names the type in its own messages
    return parse


def float_in(lo: float, hi: float, unit: str = "", *, lo_open: bool = True
             ) -> Callable[[str], float]:
    """A finite number in ``(lo, hi]`` (``[lo, hi]`` with ``lo_open=False``)."""
    suffix = f" {unit}" if unit else ""
    span = f"{'(' if lo_open else '['}{lo:g}, {hi:g}]"

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected a number in {span}{suffix}, got {text!r}") from None
        below = value <= lo if lo_open else value < lo
        if not math.isfinite(value) or below or value > hi:
            raise argparse.ArgumentTypeError(
                f"expected a number in {span}{suffix}, got {text}")
        return value
    parse.__name__ = "float"
    return parse


#: ``--bitrate``: bit/s, as the vehicle file's ``can.bitrate``
bitrate = int_in(1, MAX_BITRATE, "bit/s")
#: ``--rt-priority``: a SCHED_FIFO priority
rt_priority = int_in(*RT_PRIORITY_RANGE)
#: ``--seed``: a numpy seed
seed = int_in(0, MAX_SEED)
#: ``--rate``: a task rate, Hz
rate_hz = int_in(1, MAX_RATE_HZ, "Hz")
#: ``--duration``: a run's length, s
duration_s = float_in(0.0, MAX_RUN_S, "s")
#: a period or timeout, s
period_s = float_in(0.0, MAX_TIMEOUT_S, "s")


def cpu(text: str) -> int:
    """``--cpu``: a CPU of this machine (``0..os.cpu_count() - 1``)."""
    return int_in(0, (os.cpu_count() or 1) - 1)(text)


__all__ = ["RT_PRIORITY_RANGE", "bitrate", "cpu", "duration_s", "float_in", "int_in",
           "period_s", "rate_hz", "rt_priority", "seed"]
