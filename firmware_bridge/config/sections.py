"""The vehicle file's sections the firmware reads directly: ADC range, sensors,
intent, motion, limits, geometry, safety, calibration, joystick, CAN bus, status frame.

Units are in the key names; each model checks what it can on its own, the
cross-section checks are :class:`~firmware_bridge.config.vehicle.VehicleConfig`'s.
"""

from __future__ import annotations

import math
from itertools import pairwise
from typing import Annotated, Any, Literal

from pydantic import Field, field_validator, model_validator

from firmware_bridge.bounds import MAX_CHANNELS, Bitrate, RateHz, Timeout
from firmware_bridge.config.strict import (
    Accel,
    FiniteFloat,
    Name,
    NonNegFloat,
    NonNegTimeout,
    PosFloat,
    PosInt,
    Position,
    Speed,
    Strict,
    YawRate,
)


class AdcConfig(Strict):
    """ADC range and units (raw values are in ``units``)."""

    units: str = Field(min_length=1, max_length=32)
    min_value: FiniteFloat
    max_value: FiniteFloat
    saturation_value: FiniteFloat
    resolution_bits: Annotated[int, Field(gt=0, le=32)]

    @model_validator(mode="after")
    def _range(self) -> AdcConfig:
        if not self.min_value < self.max_value:
            raise ValueError("min_value must be below max_value")
        if not self.min_value < self.saturation_value <= self.max_value:
            raise ValueError("saturation_value must lie in (min_value, max_value]")
        return self

    @property
    def lsb(self) -> float:
        """One quantisation step, in ADC units."""
        return (self.max_value - self.min_value) / (2**self.resolution_bits - 1)


class ColumnConfig(Strict):
    """One sensor column: its x position (m, +x to the robot's left) and channels."""

    x_m: Position
    channels: list[Name] = Field(min_length=1, max_length=MAX_CHANNELS)


class ThumbsConfig(Strict):
    left: Name
    right: Name


#: how far the midpoint of the outer columns may sit from the bar centre, m
CENTRE_TOLERANCE_M = 0.0005


class SensorsConfig(Strict):
    columns: list[ColumnConfig] = Field(min_length=2, max_length=MAX_CHANNELS)
    thumbs: ThumbsConfig

    @field_validator("columns")
    @classmethod
    def _increasing(cls, cols: list[ColumnConfig]) -> list[ColumnConfig]:
        xs = [c.x_m for c in cols]
        if any(b <= a for a, b in pairwise(xs)):
            raise ValueError("column x_m must be strictly increasing (x_1 < ... < x_n)")
        mid = (xs[0] + xs[-1]) / 2.0
        if abs(mid) > CENTRE_TOLERANCE_M:
            # s_i = x_i / half-span assumes the origin at the bar centre: off-centre
            # columns give s outside [-1, 1] (a centre press would read as a spin)
            raise ValueError(
                f"columns must be centred on the bar (x_1 + x_n = 0, origin at the bar "
                f"centre): x_1 = {xs[0]:g} m, x_n = {xs[-1]:g} m, midpoint {mid:+g} m; "
                f"subtract {mid:g} m from every x_m")
        return cols


#: the longest a program may wait for its first ADC sample before it calls the stream
#: missing (``safety.first_sample_timeout_s``), s: a controller with its drives up and no
#: sensor must not sit unnoticed for long
MAX_FIRST_SAMPLE_TIMEOUT_S = 5.0


class IntentConfig(Strict):
    """Body-to-velocity mapping (docs/design.md, the control law) and when it runs;
    pressures in calibrated units.

    ``rate_hz`` is the ADC's sample rate (the bench's stimulus is made at it).
    ``trigger``: ``sample`` (default): the intent step runs when a sample arrives, at
    most ``max_rate_hz`` (a faster stream is rate-limited by its sample times; None:
    ``rate_hz``); ``fixed_rate``: at fixed ``rate_hz`` ticks, whenever the sample came
    (the former design, kept for comparison). ``sample_to_command_s`` bounds the time
    from a sample to the first motion command that reflects it (the bench's
    ``latency.sample_to_command``).
    """

    rate_hz: RateHz
    p_neutral: PosFloat
    k1_mps_per_unit: PosFloat
    k2_radps_per_unit: PosFloat
    trigger: Literal["sample", "fixed_rate"] = "sample"
    max_rate_hz: RateHz | None = None
    sample_to_command_s: Timeout = 0.0025

    @model_validator(mode="after")
    def _max_rate(self) -> IntentConfig:
        if self.max_rate_hz is not None and self.max_rate_hz < self.rate_hz:
            raise ValueError("max_rate_hz: must be at least rate_hz (the sample rate)")
        return self

    @property
    def step_max_rate_hz(self) -> int:
        """The most intent steps a second (``max_rate_hz``, else ``rate_hz``), Hz."""
        return self.max_rate_hz if self.max_rate_hz is not None else self.rate_hz


class MotionConfig(Strict):
    """The 500 Hz motion loop: its rate and, in wall-clock time, its busy-wait margin
    (the bench's bound on its jitter is the bench config's ``jitter_bound_ns``)."""

    rate_hz: RateHz
    # WallClock busy-wait margin before a deadline (at most 1 s)
    wall_spin_ns: Annotated[int, Field(ge=0, le=1_000_000_000)]
    #: a motion tick that comes longer than this after the previous one (the process was
    #: stopped or starved) latches CONTROLLER_STALLED: what it knew is stale, s
    stall_s: Timeout = 0.05


class LimitsConfig(Strict):
    """Hard limits of the command (docs/design.md, the safety chain stage 5)."""

    v_max_mps: Speed
    v_back_max_mps: Speed
    omega_max_radps: YawRate
    a_max_mps2: Accel
    alpha_max_radps2: Accel
    a_emergency_mps2: Accel
    alpha_emergency_radps2: Accel

    @model_validator(mode="after")
    def _order(self) -> LimitsConfig:
        if not self.v_back_max_mps < self.v_max_mps:
            raise ValueError("v_back_max_mps must be below v_max_mps")
        if self.a_emergency_mps2 < self.a_max_mps2:
            raise ValueError("a_emergency_mps2 must be at least a_max_mps2")
        if self.alpha_emergency_radps2 < self.alpha_max_radps2:
            raise ValueError("alpha_emergency_radps2 must be at least alpha_max_radps2")
        return self


class GeometryConfig(Strict):
    wheel_radius_m: Annotated[float, Field(gt=0, le=5.0, allow_inf_nan=False)]
    track_m: Annotated[float, Field(gt=0, le=10.0, allow_inf_nan=False)]
    gear_ratio: Annotated[float, Field(gt=0, le=10_000.0, allow_inf_nan=False)]
    motor_rpm_max: Annotated[float, Field(gt=0, le=1_000_000.0, allow_inf_nan=False)]

    @property
    def wheel_max_radps(self) -> float:
        """The wheel speed limit implied by the motor limit, rad/s at the wheel."""
        return self.motor_rpm_max / self.gear_ratio * 2.0 * math.pi / 60.0


class SafetyConfig(Strict):
    """Safety chain parameters (docs/design.md, the safety chain)."""

    neutral_hold_s: Timeout
    stale_sample_s: Timeout
    #: a program started before samples flow waits this long from power-up for the first
    #: ADC sample before it calls the stream missing (SENSOR_NO_SAMPLE), s
    first_sample_timeout_s: Annotated[float, Field(
        gt=0, le=MAX_FIRST_SAMPLE_TIMEOUT_S, allow_inf_nan=False)] = 1.0
    stuck_s: Timeout | None
    stuck_tolerance: NonNegFloat
    thumb_press_threshold: PosFloat
    thumb_full_press: PosFloat
    thumb_debounce_s: NonNegTimeout
    standstill_v_mps: Speed
    standstill_omega_radps: YawRate

    @model_validator(mode="after")
    def _thumbs(self) -> SafetyConfig:
        if not self.thumb_full_press > self.thumb_press_threshold:
            raise ValueError("thumb_full_press must exceed thumb_press_threshold")
        return self


class CalibrationConfig(Strict):
    """Algorithm 1 parameters (docs/design.md, calibration)."""

    p_max: PosFloat
    top_fraction: Annotated[float, Field(gt=0, le=1)]
    segments: Literal[10] = 10
    min_segment_s: Timeout
    min_neutral_s: Timeout
    min_beta_spacing: PosFloat
    min_posture_separation: PosFloat
    min_press_adc: PosFloat
    #: fraction of each sweep segment used (its middle; the transition edges are trimmed)
    segment_keep_fraction: Annotated[float, Field(gt=0, le=1)]
    #: a posture is missing when fewer than this fraction of a segment's kept
    #: samples have P >= intent.p_neutral
    min_active_fraction: Annotated[float, Field(gt=0, le=1)]


class JoystickAxisConfig(Strict):
    """One joystick axis on one ADC channel: its reading at rest and at full deflection
    (ADC units); full_value may lie below centre_value (an axis wired the other way)."""

    channel: Name
    centre_value: FiniteFloat
    full_value: FiniteFloat


class JoystickConfig(Strict):
    """A 2-axis analog joystick, the alternative input device (issue 14): present in a
    vehicle file, the controller reads it instead of the torso bar.

    ``x`` is lateral (full deflection to the left: ω = +omega_max_radps, CCW), ``y``
    longitudinal (full forward: v = +v_max_mps; pulled back: reverse through the
    backward gate, at standstill only). ``dead_zone`` is a radial fraction of full
    deflection; inside it the stick is centred (no motion; the start interlock's neutral).
    """

    x: JoystickAxisConfig
    y: JoystickAxisConfig
    dead_zone: Annotated[float, Field(gt=0, lt=1, allow_inf_nan=False)]
    v_max_mps: PosFloat
    omega_max_radps: PosFloat


class CanConfig(Strict):
    """The python-can bus: interface by name, channel, bitrate, interface options."""

    interface: Name
    channel: Annotated[str, Field(max_length=200)] | Annotated[int, Field(ge=0, le=2**31 - 1)]
    bitrate: Bitrate
    options: dict[str, Any] = Field(default_factory=dict, max_length=64)


#: the bounds of ``status.adc_debug_period_ns`` (10 ms .. 10 s)
ADC_DEBUG_PERIOD_MIN_NS = 10_000_000
ADC_DEBUG_PERIOD_MAX_NS = 10_000_000_000


class StatusConfig(Strict):
    """The controller's status frame on the bus (``firmware_bridge/can/status.py``)."""

    period_ns: PosInt = 20_000_000
    #: besides the period, the frame is sent at once when state, fault cause or backward
    #: gate change, at most once per this gap (a whole number of motion periods; the
    #: bus-load budget counts these event frames at this worst-case rate)
    event_min_gap_ns: PosInt = 40_000_000
    #: the bus-load budget (fraction of can.bitrate, worst-case stuffing) that the
    #: drives' cyclic traffic plus the status frames must stay within
    bus_load_max: Annotated[float, Field(gt=0, le=1)] = 0.35
    #: at start-up the program listens this long for another controller (its status
    #: frames, commands to our drives) before starting the drives (ns; 0: not at all)
    peer_listen_ns: Annotated[int, Field(ge=0, le=10_000_000_000)] = 60_000_000
    #: the ADC debug frame (``firmware_bridge/can/adc_debug.py``: the raw values the ADC
    #: source returned) every this many ns, a whole number of motion periods, counted in
    #: the bus-load budget; None (the default): not sent
    adc_debug_period_ns: Annotated[int, Field(ge=ADC_DEBUG_PERIOD_MIN_NS,
                                              le=ADC_DEBUG_PERIOD_MAX_NS)] | None = None


__all__ = ["ADC_DEBUG_PERIOD_MAX_NS", "ADC_DEBUG_PERIOD_MIN_NS", "CENTRE_TOLERANCE_M", "MAX_FIRST_SAMPLE_TIMEOUT_S", "AdcConfig", "CalibrationConfig", "CanConfig", "ColumnConfig",
           "GeometryConfig", "IntentConfig", "JoystickAxisConfig", "JoystickConfig",
           "LimitsConfig", "MotionConfig", "SafetyConfig", "SensorsConfig", "StatusConfig",
           "ThumbsConfig"]
