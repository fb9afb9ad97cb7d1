"""The stopping distance's bounds: how far (m) and how long (s) the vehicle may roll
after a latched fault, a release of the bar or a stop request (``stop.distance``,
:mod:`hil.checks.rules.stopping`).

The bounds are derived from the vehicle file (the emergency deceleration after a
fault, the normal one after a release, the periods of the loops, the standstill
speeds); :class:`StoppingParams` (the ``stopping:`` section of the bench config,
``--bench-config FILE``) adds what the vehicle file does not know: how far the
drives' measured speed may lag their command, and the margins.

For a command ramping from ``v_c`` to zero at ``a`` after holding it up to a delay
``d`` (one motion tick after a fault; one intent and one motion tick after a
release), a drive that follows its command with a first-order lag of time
constant at most ``lag`` rolls at most

    ``v_c² / (2 a) + v_c d + v_up lag``

where ``v_up = max(|v_c|, |v_p|)`` bounds the plant's speed ``v_p`` at the start
(the integral of a first-order lag's output exceeds its input's by ``lag`` times
its initial value). The measured speed is the plant's, late by up to the
feedback period: ``v_up`` times that is added, as is ``distance_margin_m``. The
plant is at standstill (both speeds below the vehicle's ``standstill_v_mps``,
``standstill_omega_radps``) at most ``max(v_c / a, ω_c / α) + d + lag ln(max(1,
v_up / v_s, ω_up / ω_s)) + feedback delay + time_margin_s`` after the start.
"""

from __future__ import annotations

import math

from pydantic import BaseModel, ConfigDict, Field

from firmware_bridge.bounds import MAX_TIMEOUT_S


class StoppingParams(BaseModel):
    """What the stopping-distance bounds add to the vehicle file (the bench config's
    ``stopping:`` section). Times s, distances m."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    drive_lag_s: float = Field(default=0.05, gt=0, le=MAX_TIMEOUT_S, allow_inf_nan=False)
    """upper bound of the drives' velocity-loop time constant (the simulators': 0.03 s)"""
    feedback_delay_s: float = Field(default=0.02, ge=0, le=MAX_TIMEOUT_S, allow_inf_nan=False)
    """how late the measured speed may be (the feedback period and its transit)"""
    distance_margin_m: float = Field(default=0.005, ge=0, le=10.0, allow_inf_nan=False)
    """added to every distance bound (float rounding, the rows' time grid)"""
    time_margin_s: float = Field(default=0.01, ge=0, le=MAX_TIMEOUT_S, allow_inf_nan=False)
    """added to every time bound (the rows' time grid)"""
    coast_time_constant_s: float = Field(default=0.6, gt=0, le=MAX_TIMEOUT_S,
                                         allow_inf_nan=False)
    """upper bound of a wheel's coasting time constant with its drive idle (the
    simulators': 0.5 s)"""


def controlled_bounds(v_cmd_mps: float, w_cmd_radps: float, v_plant_mps: float,
                      w_plant_radps: float, decel_mps2: float, decel_radps2: float,
                      delay_s: float, standstill_mps: float, standstill_radps: float,
                      p: StoppingParams) -> tuple[float, float]:
    """``(distance m, time s)`` bounds of a stop the controller ramps down: from the
    command (m/s, rad/s; signs ignored) on the row before and the plant's speed on the
    start row, at ``decel_mps2`` / ``decel_radps2`` after ``delay_s``; once the command
    is zero the drives may be set idle and coast from what the lag left."""
    v_c, w_c = abs(v_cmd_mps), abs(w_cmd_radps)
    v_up, w_up = max(v_c, abs(v_plant_mps)), max(w_c, abs(w_plant_radps))
    lag = p.drive_lag_s + p.feedback_delay_s
    # what the lag leaves when the command reaches zero, then coasting from there
    v_res = min(v_up, decel_mps2 * p.drive_lag_s)
    w_res = min(w_up, decel_radps2 * p.drive_lag_s)
    dist = (v_c * v_c / (2.0 * decel_mps2) + v_c * delay_s + v_up * lag
            + v_res * p.coast_time_constant_s + p.distance_margin_m)
    ramp = max(v_c / decel_mps2, w_c / decel_radps2)
    settle = max(p.drive_lag_s * math.log(max(1.0, v_up / standstill_mps, w_up / standstill_radps)),
                 p.coast_time_constant_s * math.log(max(1.0, v_res / standstill_mps,
                                                        w_res / standstill_radps)))
    return dist, ramp + delay_s + settle + p.feedback_delay_s + p.time_margin_s


def coasting_bounds(v_cmd_mps: float, w_cmd_radps: float, v_plant_mps: float,
                    w_plant_radps: float, delay_s: float, standstill_mps: float,
                    standstill_radps: float, p: StoppingParams) -> tuple[float, float]:
    """``(distance m, time s)`` bounds of a stop after a drive or link fault: a drive
    may be out of the controller's hands, holding its last command for ``delay_s``
    (its own command watchdog) and then coasting (``coast_time_constant_s``)."""
    v_up = max(abs(v_cmd_mps), abs(v_plant_mps))
    w_up = max(abs(w_cmd_radps), abs(w_plant_radps))
    tail = p.coast_time_constant_s + p.drive_lag_s + p.feedback_delay_s
    dist = v_up * (delay_s + tail) + p.distance_margin_m
    ratio = max(1.0, v_up / standstill_mps, w_up / standstill_radps)
    return dist, (delay_s + tail * math.log(ratio) + p.feedback_delay_s + p.time_margin_s)


__all__ = ["StoppingParams", "coasting_bounds", "controlled_bounds"]
