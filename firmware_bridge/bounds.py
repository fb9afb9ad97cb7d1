"""Upper bounds of every duration, count and size an input file may ask for.

A value that passes validation must be one the programs can honour without
exhausting the machine: a scenario of ``duration_s: 1e12`` would ask for a
petabyte of signal rows, a ``rate_hz`` of 1e9 for a billion ticks a second.
Every bound here is generous for a real vehicle and a real bench, and each is
named (units in the name) so a refusal can say which one was hit.

The bounded field types (``Duration``, ``Timeout``, ``RateHz``...) are the
ones the vehicle, profile, scenario and bench-config models use.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import Field

#: the longest scenario (or bench run), s of run time: 4 h
MAX_RUN_S = 4 * 3600.0
#: a timeout, hold time, period or recording length inside a vehicle file, s
MAX_TIMEOUT_S = 600.0
#: the highest task rate (intent, motion), Hz
MAX_RATE_HZ = 10_000
#: the highest CAN bitrate, bit/s (CAN FD data phase at most 8 Mbit/s)
MAX_BITRATE = 8_000_000
#: the most channels of an ADC, columns of a bar, sensors of a column
MAX_CHANNELS = 256
#: the most list entries of a scenario (input segments, thumb presses, course points)
MAX_ENTRIES = 10_000
#: the most faults or expectations of one scenario
MAX_CHECKS = 1_000
#: the longest string (description, name), characters
MAX_TEXT = 10_000
#: the largest magnitude of a finite number in a file (ADC units, metres, m/s ...)
MAX_MAGNITUDE = 1e9
#: the largest YAML file any loader reads, bytes
MAX_YAML_BYTES = 1 << 20
#: the largest recording CSV a replay or a calibration reads, bytes
MAX_RECORDING_BYTES = 256 << 20
#: a physical speed bound, m/s (a standing mobility vehicle is far below it)
MAX_SPEED_MPS = 20.0
#: a physical yaw-rate bound, rad/s
MAX_YAW_RATE_RADPS = 50.0
#: a physical acceleration bound, m/s² or rad/s²
MAX_ACCEL = 1_000.0
#: the largest seed (numpy's generators take any non-negative int; 63 bits is plenty)
MAX_SEED = 2**63 - 1

Duration = Annotated[float, Field(gt=0, le=MAX_RUN_S, allow_inf_nan=False)]
Timeout = Annotated[float, Field(gt=0, le=MAX_TIMEOUT_S, allow_inf_nan=False)]
NonNegTimeout = Annotated[float, Field(ge=0, le=MAX_TIMEOUT_S, allow_inf_nan=False)]
RateHz = Annotated[int, Field(gt=0, le=MAX_RATE_HZ)]
Bitrate = Annotated[int, Field(gt=0, le=MAX_BITRATE)]
Magnitude = Annotated[float, Field(ge=-MAX_MAGNITUDE, le=MAX_MAGNITUDE, allow_inf_nan=False)]
PosMagnitude = Annotated[float, Field(gt=0, le=MAX_MAGNITUDE, allow_inf_nan=False)]
NonNegMagnitude = Annotated[float, Field(ge=0, le=MAX_MAGNITUDE, allow_inf_nan=False)]
Speed = Annotated[float, Field(gt=0, le=MAX_SPEED_MPS, allow_inf_nan=False)]
YawRate = Annotated[float, Field(gt=0, le=MAX_YAW_RATE_RADPS, allow_inf_nan=False)]
Accel = Annotated[float, Field(gt=0, le=MAX_ACCEL, allow_inf_nan=False)]

__all__ = [
    "MAX_ACCEL", "MAX_BITRATE", "MAX_CHANNELS", "MAX_CHECKS", "MAX_ENTRIES", "MAX_MAGNITUDE",
    "MAX_RATE_HZ", "MAX_RECORDING_BYTES", "MAX_RUN_S", "MAX_SEED", "MAX_SPEED_MPS", "MAX_TEXT",
    "MAX_TIMEOUT_S", "MAX_YAML_BYTES", "MAX_YAW_RATE_RADPS", "Accel", "Bitrate", "Duration",
    "Magnitude", "NonNegMagnitude", "NonNegTimeout", "PosMagnitude", "RateHz", "Speed",
    "Timeout", "YawRate",
]
