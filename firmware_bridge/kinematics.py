"""Differential-drive kinematics: body (v, ω) ⇄ wheel speeds ⇄ motor speeds.

Conventions (robot frame, docs/design.md, the control law): +x towards the robot's left,
so the left wheel sits at +track/2 and a positive ω (counter-clockwise, seen
from above) makes the right wheel faster::

    v = r (ω_l + ω_r) / 2          ω = r (ω_r − ω_l) / track

Units: v in m/s, ω in rad/s, wheel speeds in rad/s at the wheel, motor speeds
in turns/s at the motor (what ODrive CAN Simple carries). Plain-float code: it
runs in the 500 Hz motion task. Pure: no clock, no I/O.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
    from firmware_bridge.config import GeometryConfig


class WheelBase(Protocol):
    """What :func:`body_speeds` reads of a geometry: wheel radius and track, m (the
    vehicle file's ``geometry:``, or the plain values the recorder's writer gets)."""

    @property
    def wheel_radius_m(self) -> float: ...

    @property
    def track_m(self) -> float: ...

_TWO_PI = 2.0 * math.pi


def wheel_speeds(
    v_mps: float, omega_radps: float, geometry: GeometryConfig
) -> tuple[float, float]:
    """Wheel speeds for a body command.

    Args:
        v_mps: forward speed, m/s.
        omega_radps: yaw rate, rad/s, counter-clockwise positive.
        geometry: wheel radius (m) and track (m) from the vehicle file.

    Returns:
        ``(left, right)`` wheel speeds, rad/s at the wheel (positive rolls forward).
    """
    half_track = 0.5 * geometry.track_m
    r = geometry.wheel_radius_m
    return (v_mps - omega_radps * half_track) / r, (v_mps + omega_radps * half_track) / r


def body_speeds(
    left_radps: float, right_radps: float, geometry: WheelBase
) -> tuple[float, float]:
    """Body command from wheel speeds (inverse of :func:`wheel_speeds`).

    Args:
        left_radps: left wheel speed, rad/s at the wheel.
        right_radps: right wheel speed, rad/s at the wheel.
        geometry: wheel radius (m) and track (m).

    Returns:
        ``(v_mps, omega_radps)``: forward speed (m/s) and yaw rate (rad/s).
    """
    r = geometry.wheel_radius_m
    return 0.5 * r * (left_radps + right_radps), r * (right_radps - left_radps) / geometry.track_m


def limit_wheels(
    left_radps: float, right_radps: float, max_radps: float
) -> tuple[float, float, float]:
    """Scale both wheels by one factor so neither exceeds ``max_radps``.

    A common factor keeps the ratio of the wheel speeds, hence the turning
    radius v/ω (and the sign of both v and ω). Speeds already within the limit
    are returned unchanged with scale 1.0. Non-finite input is unsafe: it
    yields ``(0.0, 0.0, 0.0)`` (stop).

    Args:
        left_radps: left wheel speed, rad/s.
        right_radps: right wheel speed, rad/s.
        max_radps: the wheel speed limit, rad/s (> 0).

    Returns:
        ``(left, right, scale)`` with ``0 <= scale <= 1`` and
        ``max(|left|, |right|) <= max_radps``.
    """
    a_left = abs(left_radps)
    a_right = abs(right_radps)
    if a_left <= max_radps and a_right <= max_radps:  # NaN fails both comparisons
        return left_radps, right_radps, 1.0
    if not (math.isfinite(left_radps) and math.isfinite(right_radps)):
        return 0.0, 0.0, 0.0
    # The faster wheel lands exactly on the limit; the other never rounds past it.
    if a_left >= a_right:
        scale = max_radps / a_left
        right = math.copysign(min(a_right * scale, max_radps), right_radps)
        return math.copysign(max_radps, left_radps), right, scale
    scale = max_radps / a_right
    left = math.copysign(min(a_left * scale, max_radps), left_radps)
    return left, math.copysign(max_radps, right_radps), scale


def wheel_to_motor_turns_s(wheel_radps: float, gear_ratio: float, sign: int) -> float:
    """Motor speed for a wheel speed.

    Args:
        wheel_radps: wheel speed, rad/s (positive rolls the vehicle forward).
        gear_ratio: motor turns per wheel turn (vehicle file ``geometry.gear_ratio``).
        sign: +1 or −1, the wheel's mounting sign (``drive.wheel_signs``).

    Returns:
        Motor speed in turns/s, in the drive's own sign convention.
    """
    return sign * wheel_radps * gear_ratio / _TWO_PI


def motor_turns_s_to_wheel(turns_s: float, gear_ratio: float, sign: int) -> float:
    """Wheel speed for a motor speed (inverse of :func:`wheel_to_motor_turns_s`).

    Args:
        turns_s: motor speed, turns/s in the drive's sign convention.
        gear_ratio: motor turns per wheel turn.
        sign: +1 or −1, the wheel's mounting sign.

    Returns:
        Wheel speed in rad/s (positive rolls the vehicle forward).
    """
    return sign * turns_s * _TWO_PI / gear_ratio


__all__ = [
    "body_speeds",
    "limit_wheels",
    "motor_turns_s_to_wheel",
    "wheel_speeds",
    "wheel_to_motor_turns_s",
]
