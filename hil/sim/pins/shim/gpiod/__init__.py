"""Stand-in for the ``gpiod`` v2 bindings under ``--stimulus dac`` (the bench puts the
directory above first on the program's ``PYTHONPATH``): ``request_lines`` gives the
ADS1256 driver DRDY (input) and CS / RESET (outputs) of the emulated chip
(:func:`hil.sim.pins.device.device`)."""

from __future__ import annotations

import time
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from hil.sim.pins.device import PinsDevice, device

from .line import Direction, Value

#: a poll of DRDY while it is high, repeated with nothing else in between (the driver
#: waiting), returns at the time it will fall (when DRDY will not fall by itself: after
#: this long, s): the emulated device
#: costs the program no CPU while it waits (docs/hil-wiring.md); a single poll (the
#: driver's check that a conversion restarted) returns at once
POLL_SLEEP_MAX_S = 0.0005


@dataclass(frozen=True)
class LineSettings:
    direction: Direction = Direction.AS_IS
    output_value: Value = Value.INACTIVE


class LineRequest:
    """A ``gpiod`` LineRequest: ``get_value`` on the input, ``set_value`` on the outputs."""

    def __init__(self, dev: PinsDevice, inputs: set[int], outputs: set[int]) -> None:
        self._dev, self._inputs, self._outputs = dev, inputs, outputs
        self._values: dict[int, Value] = {}

    def get_value(self, line: int) -> Value:
        if line not in self._inputs:
            raise ValueError(f"line {line} is not an input")
        with self._dev.lock:
            low = self._dev.drdy_low()
            wait_ns = None if low else self._dev.chip.ns_until_drdy()
            repeated = self._dev.polls_in_a_row > 0
            self._dev.polls_in_a_row += 1
        if not low and repeated:   # high now: the call returns about when it will fall
            time.sleep(POLL_SLEEP_MAX_S if wait_ns is None else wait_ns / 1e9)
        return Value.INACTIVE if low else Value.ACTIVE

    def set_value(self, line: int, value: Value) -> None:
        if line not in self._outputs:
            raise ValueError(f"line {line} is not an output")
        self._values[line] = value
        with self._dev.lock:
            self._dev.set_output(line, value)

    def release(self) -> None:
        self._values.clear()


def _lines(key: Any) -> Iterable[int]:
    return key if isinstance(key, tuple) else (key,)


def request_lines(path: str, consumer: str = "",
                  config: dict[Any, LineSettings] | None = None) -> LineRequest:
    """The lines of ``config`` (line or tuple of lines -> settings) on the emulated chip."""
    inputs: set[int] = set()
    outputs: set[int] = set()
    for key, settings in (config or {}).items():
        (outputs if settings.direction == Direction.OUTPUT else inputs).update(_lines(key))
    return LineRequest(device(), inputs, outputs)


__all__ = ["Direction", "LineRequest", "LineSettings", "Value", "request_lines"]
