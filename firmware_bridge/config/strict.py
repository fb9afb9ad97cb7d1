"""The strict base model and the bounded field types of every configuration file.

Every number has an upper bound (:mod:`firmware_bridge.bounds`; see
docs/strict_input.md); every model refuses unknown keys and is frozen.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

from firmware_bridge.bounds import (
    MAX_TEXT,
    Accel,
    Magnitude,
    NonNegMagnitude,
    NonNegTimeout,
    PosMagnitude,
    Speed,
    YawRate,
)

PosFloat = PosMagnitude
NonNegFloat = NonNegMagnitude
FiniteFloat = Magnitude
PosInt = Annotated[int, Field(gt=0, le=2**31 - 1)]
Name = Annotated[str, Field(min_length=1, max_length=200, pattern=r"^[A-Za-z_][A-Za-z0-9_]*$")]
Text = Annotated[str, Field(max_length=MAX_TEXT)]
#: a position on the bar, m
Position = Annotated[float, Field(ge=-10.0, le=10.0, allow_inf_nan=False)]


class Strict(BaseModel):
    """A section of a configuration file: unknown keys refused, frozen."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=False, defer_build=True)


__all__ = ["Accel", "FiniteFloat", "Name", "NonNegFloat", "NonNegTimeout", "PosFloat", "PosInt",
           "Position", "Speed", "Strict", "Text", "YawRate"]
