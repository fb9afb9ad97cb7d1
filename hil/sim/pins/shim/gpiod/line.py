"""Stand-in for ``gpiod.line`` (``--stimulus dac``): the line direction and values."""

from __future__ import annotations

import enum

from hil.sim.pins.ads1256 import Value


class Direction(enum.Enum):
    AS_IS = 1
    INPUT = 2
    OUTPUT = 3


__all__ = ["Direction", "Value"]
