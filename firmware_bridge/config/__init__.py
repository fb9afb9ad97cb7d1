"""Validated configuration: the vehicle file and the rider calibration profile.

Every parameter of the controller lives in one vehicle YAML file (shipped ones
in ``firmware_bridge/vehicles/``, selectable by name, or any path); a rider's
calibration lives in a profile YAML file. Both are validated here; a bad file
is refused with a :class:`~firmware_bridge.errors.ConfigError` naming the file,
line, key path and what was expected. Units are in the key names.

One module per job: :mod:`.strict` (the base model and bounded types),
:mod:`.sections` (the sections the firmware reads), :mod:`.drive` (what every
drive protocol's section has; each protocol's own model lives in its package),
:mod:`.adc_drivers`, :mod:`.vehicle` (the whole file), :mod:`.profile`, and
:mod:`.files` (finding, loading and checking files). Nothing here imports
``firmware_bridge.can``: a drive protocol is reached through
:data:`firmware_bridge.registry.DRIVE_PROTOCOLS`.
"""

from __future__ import annotations

from firmware_bridge.config.adc_drivers import (
    ADS1256_DRATE,
    ADS1256_PGA,
    AdcDriversConfig,
    Ads1256Config,
    InjectConfig,
    split_host_port,
)
from firmware_bridge.config.drive import BaseDriveConfig, WheelPair
from firmware_bridge.config.files import (
    VEHICLE_DIR,
    check_vehicle_file,
    load_profile,
    load_vehicle,
    load_vehicle_and_profile,
    nominal_profile_path,
    resolve_vehicle_path,
    shipped_vehicles,
)
from firmware_bridge.config.profile import RiderProfile
from firmware_bridge.config.recorder import (
    CalibrationSessionConfig,
    PromptGpioConfig,
    RecorderConfig,
)
from firmware_bridge.config.sections import (
    AdcConfig,
    CalibrationConfig,
    CanConfig,
    ColumnConfig,
    GeometryConfig,
    IntentConfig,
    JoystickAxisConfig,
    JoystickConfig,
    LimitsConfig,
    MotionConfig,
    SafetyConfig,
    SensorsConfig,
    StatusConfig,
    ThumbsConfig,
)
from firmware_bridge.config.vehicle import VehicleConfig

__all__ = [
    "ADS1256_DRATE",
    "ADS1256_PGA",
    "VEHICLE_DIR",
    "AdcConfig",
    "AdcDriversConfig",
    "Ads1256Config",
    "BaseDriveConfig",
    "CalibrationConfig",
    "CalibrationSessionConfig",
    "CanConfig",
    "ColumnConfig",
    "GeometryConfig",
    "InjectConfig",
    "IntentConfig",
    "JoystickAxisConfig",
    "JoystickConfig",
    "LimitsConfig",
    "MotionConfig",
    "PromptGpioConfig",
    "RecorderConfig",
    "RiderProfile",
    "SafetyConfig",
    "SensorsConfig",
    "StatusConfig",
    "ThumbsConfig",
    "VehicleConfig",
    "WheelPair",
    "check_vehicle_file",
    "load_profile",
    "load_vehicle",
    "load_vehicle_and_profile",
    "nominal_profile_path",
    "resolve_vehicle_path",
    "shipped_vehicles",
    "split_host_port",
]
