"""A vehicle with its speed and acceleration limits scaled: the bench's first runs
(``hil bench --limits-scale``, 25 % by default) and the scenarios written for them
(``limits_scale:`` in a scenario file, e.g. ``scenarios/bench/``), so that every mode
runs such a scenario on the same limits."""

from __future__ import annotations

from firmware_bridge.config import VehicleConfig
from firmware_bridge.errors import ConfigError

#: the bench's default: a quarter of every speed and acceleration limit
DEFAULT_LIMITS_SCALE = 0.25


def scaled_vehicle(vehicle: VehicleConfig, scale: float) -> VehicleConfig:
    """The vehicle with v_max, v_back_max, ω_max, a_max and α_max times ``scale``.

    The emergency decelerations are kept (a stop is never gentler than on the
    vehicle; they stay >= the scaled accelerations). ``scale`` 1 returns ``vehicle``.

    Raises:
        ConfigError: ``scale`` not in (0, 1].
    """
    if not (isinstance(scale, int | float) and 0.0 < scale <= 1.0):
        raise ConfigError("--limits-scale", "", f"expected a number in (0, 1], got {scale}")
    if scale == 1.0:
        return vehicle
    lim = vehicle.limits
    scaled = type(lim).model_validate({
        **lim.model_dump(),
        "v_max_mps": lim.v_max_mps * scale, "v_back_max_mps": lim.v_back_max_mps * scale,
        "omega_max_radps": lim.omega_max_radps * scale, "a_max_mps2": lim.a_max_mps2 * scale,
        "alpha_max_radps2": lim.alpha_max_radps2 * scale})
    return vehicle.model_copy(update={"limits": scaled})


__all__ = ["DEFAULT_LIMITS_SCALE", "scaled_vehicle"]
