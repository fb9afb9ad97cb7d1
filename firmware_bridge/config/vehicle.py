"""The vehicle file's schema (``VehicleConfig``): its sections and the checks across them.

Every parameter of the controller lives in one vehicle YAML file (shipped ones
in ``firmware_bridge/vehicles/``); this model validates it, the drive section
with the model of its protocol (through :data:`~firmware_bridge.registry.DRIVE_PROTOCOLS`).
Loading a file (and the checks that need the drive protocol's own knowledge) is
:mod:`firmware_bridge.config.files`. Settings only the bench reads are not part of
the format (``observation:`` is refused, naming where it went).
"""

from __future__ import annotations

from typing import Any

from pydantic import Field, SerializeAsAny, field_validator, model_validator

from firmware_bridge.bounds import MAX_CHANNELS
from firmware_bridge.config.adc_drivers import AdcDriversConfig
from firmware_bridge.config.drive import BaseDriveConfig
from firmware_bridge.config.recorder import CalibrationSessionConfig, RecorderConfig
from firmware_bridge.config.sections import (
    AdcConfig,
    CalibrationConfig,
    CanConfig,
    GeometryConfig,
    IntentConfig,
    JoystickAxisConfig,
    JoystickConfig,
    LimitsConfig,
    MotionConfig,
    SafetyConfig,
    SensorsConfig,
    StatusConfig,
)
from firmware_bridge.config.strict import Name, Strict, Text
from firmware_bridge.errors import ConfigError, RegistryError
from firmware_bridge.registry import DRIVE_PROTOCOLS

#: keys vehicle files held for the bench (key path: where they are set now); refused
BENCH_KEYS = {
    "observation": "move the section to the bench config file (its observation: "
                   "delivery_tolerance_s, send_spread_ns, program_start_timeout_s; "
                   "--bench-config FILE of hil run --dut process and hil bench; "
                   "docs/observing.md)",
    "motion.jitter_bound_ns": "move it to the bench config file (jitter_bound_ns; "
                              "--bench-config FILE of hil run --realtime / --dut process "
                              "and hil bench; docs/observing.md)",
}


class VehicleConfig(Strict):
    """A whole vehicle file. See ``firmware_bridge/vehicles/qolo.yaml``."""

    name: Name
    description: Text = ""
    channels: list[Name] = Field(min_length=3, max_length=MAX_CHANNELS)
    adc: AdcConfig
    sensors: SensorsConfig
    intent: IntentConfig
    motion: MotionConfig
    limits: LimitsConfig
    geometry: GeometryConfig
    safety: SafetyConfig
    calibration: CalibrationConfig
    #: validated with the model of its ``protocol`` (:meth:`_drive_of_its_protocol`)
    drive: SerializeAsAny[BaseDriveConfig]
    can: CanConfig
    nominal_profile: str = Field(min_length=1, max_length=1000)
    status: StatusConfig = Field(default_factory=StatusConfig)
    adc_driver: AdcDriversConfig = Field(default_factory=AdcDriversConfig)
    #: optional: a joystick instead of the torso bar (firmware_bridge/joystick.py)
    joystick: JoystickConfig | None = None
    #: the flight recorder's bounds (firmware_bridge/recorder/)
    recorder: RecorderConfig = Field(default_factory=RecorderConfig)
    #: the guided calibration on the vehicle (qolo-controller calibrate)
    calibration_session: CalibrationSessionConfig = Field(
        default_factory=CalibrationSessionConfig)

    @model_validator(mode="before")
    @classmethod
    def _no_bench_settings(cls, data: Any) -> Any:
        """Refuse the bench's settings that vehicle files used to hold."""
        if isinstance(data, dict):
            for path, place in BENCH_KEYS.items():
                section, _, key = path.rpartition(".")
                where = data.get(section) if section else data
                if isinstance(where, dict) and key in where:
                    raise ValueError(f"{path}: not a vehicle setting (only the bench reads "
                                     f"it): {place}")
        return data

    @field_validator("drive", mode="before")
    @classmethod
    def _drive_of_its_protocol(cls, value: Any) -> Any:
        """The ``drive:`` mapping validated (strictly, as vehicle files are) with the
        model of its ``protocol``, which the protocol's class names (``config_model``,
        found through the registry: the protocol's package is imported now)."""
        if not isinstance(value, dict):
            return value   # a drive model already (a copy), or not a mapping: refused
        # (a validator's refusal must be a ValueError: pydantic reports those)
        name = value.get("protocol")
        if not isinstance(name, str):
            raise ValueError(f"protocol: missing required key (a drive protocol: "  # noqa: TRY004
                             f"{', '.join(DRIVE_PROTOCOLS.names())})")
        try:
            model = DRIVE_PROTOCOLS.load(name).config_model
        except ConfigError as err:   # not a name the registry has
            raise ValueError(f"protocol: unknown drive protocol {name!r}, "
                             f"{err.expected}") from None
        except RegistryError as err:  # its package cannot be loaded
            raise ValueError(f"protocol: {err}") from None
        if not (isinstance(model, type) and issubclass(model, BaseDriveConfig)):
            raise ValueError(f"protocol: {name!r} names no drive config model")  # noqa: TRY004
        return model.model_validate(value, strict=True)

    @model_validator(mode="after")
    def _channels(self) -> VehicleConfig:
        seen: set[str] = set()
        for ch in self.channels:
            if ch in seen:
                raise ValueError(f"channels: channel {ch!r} listed twice")
            seen.add(ch)
        used: dict[str, str] = {}
        for i, col in enumerate(self.sensors.columns):
            for ch in col.channels:
                where = f"sensors.columns[{i}]"
                if ch not in seen:
                    raise ValueError(f"{where}: channel {ch!r} is not in channels")
                if ch in used:
                    raise ValueError(f"{where}: channel {ch!r} already used by {used[ch]}")
                used[ch] = where
        for side in ("left", "right"):
            ch = getattr(self.sensors.thumbs, side)
            if ch not in seen:
                raise ValueError(f"sensors.thumbs.{side}: channel {ch!r} is not in channels")
            if ch in used:
                raise ValueError(
                    f"sensors.thumbs.{side}: thumb channel {ch!r} is inside {used[ch]}"
                    " (thumb pads never enter the COP)"
                )
            used[ch] = f"sensors.thumbs.{side}"
        if self.sensors.thumbs.left == self.sensors.thumbs.right:
            raise ValueError("sensors.thumbs: left and right must be different channels")
        if self.motion.rate_hz < self.intent.rate_hz:
            raise ValueError("motion.rate_hz: must be at least intent.rate_hz")
        self._check_intent_timing()
        if self.joystick is not None:
            self._check_joystick(self.joystick, seen, used)
        self._check_program_io()
        self._check_session()
        return self

    def _check_intent_timing(self) -> None:
        """The intent step at most as often as the motion tick; a latency bound the
        trigger can meet (a sample waits for the next motion tick, and at a fixed rate
        for the next intent tick first)."""
        it, motion_s = self.intent, 1.0 / self.motion.rate_hz
        if it.step_max_rate_hz > self.motion.rate_hz:
            raise ValueError("intent.max_rate_hz: must be at most motion.rate_hz")
        fixed = it.trigger == "fixed_rate"
        least = motion_s + (1.0 / it.rate_hz if fixed else 0.0)
        if it.sample_to_command_s < least:
            waits = "one intent period, then one motion period" if fixed else "one motion period"
            raise ValueError(f"intent.sample_to_command_s: must be at least {least * 1e3:g} ms "
                             f"(a sample waits up to {waits} for its command)")

    def _check_session(self) -> None:
        """The guided calibration's steps long enough for Algorithm 1."""
        cs, cal = self.calibration_session, self.calibration
        if cs.neutral_s < cal.min_neutral_s:
            raise ValueError(f"calibration_session.neutral_s: must be at least "
                             f"calibration.min_neutral_s ({cal.min_neutral_s:g})")
        if cs.segment_s < cal.min_segment_s:
            raise ValueError(f"calibration_session.segment_s: must be at least "
                             f"calibration.min_segment_s ({cal.min_segment_s:g})")

    def _check_program_io(self) -> None:
        """The ADS1256 channel map (the status frame's bus plan is checked at load,
        with the drive protocol: :func:`firmware_bridge.config.files.check_vehicle_file`)."""
        ads = self.adc_driver.ads1256
        if ads is None:
            return
        missing = [c for c in self.channels if c not in ads.channels]
        extra = [c for c in ads.channels if c not in self.channels]
        if missing or extra:
            raise ValueError(f"adc_driver.ads1256.channels: must map exactly the vehicle's "
                             f"channels (missing {missing}, unknown {extra})")
        if ads.full_scale_mv < self.adc.saturation_value:
            raise ValueError(f"adc_driver.ads1256.vref_mv: full scale 2*vref/pga = "
                             f"{ads.full_scale_mv:g} mV is below adc.saturation_value "
                             f"{self.adc.saturation_value:g}: a clipped input would pass")

    def _check_joystick(self, joy: JoystickConfig, seen: set[str], used: dict[str, str]) -> None:
        for ax in ("x", "y"):
            a: JoystickAxisConfig = getattr(joy, ax)
            where = f"joystick.{ax}.channel"
            if a.channel not in seen:
                raise ValueError(f"{where}: channel {a.channel!r} is not in channels")
            if a.channel in used:
                raise ValueError(f"{where}: channel {a.channel!r} already used by "
                                 f"{used[a.channel]}")
            used[a.channel] = f"joystick.{ax}"
            if a.full_value == a.centre_value:
                raise ValueError(f"joystick.{ax}: full_value must differ from centre_value")
            for key in ("centre_value", "full_value"):
                val = getattr(a, key)
                if not self.adc.min_value <= val <= self.adc.max_value:
                    raise ValueError(f"joystick.{ax}.{key}: {val:g} is outside the ADC range "
                                     f"[{self.adc.min_value:g}, {self.adc.max_value:g}]")
        if joy.v_max_mps > self.limits.v_max_mps:
            raise ValueError("joystick.v_max_mps: must not exceed limits.v_max_mps")
        if joy.omega_max_radps > self.limits.omega_max_radps:
            raise ValueError("joystick.omega_max_radps: must not exceed limits.omega_max_radps")

    # Derived views ------------------------------------------------------------
    def channel_index(self, name: str) -> int:
        """ADC index of a channel name (raises KeyError if unknown)."""
        return self.channels.index(name)


__all__ = ["BENCH_KEYS", "VehicleConfig"]
