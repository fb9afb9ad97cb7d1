"""A scenario's ``faults:`` entries as pydantic models (selected by ``kind``).

Sensor faults act on the ADC samples the stimulus makes; drive faults on the drive
simulator (or, on the bench, are refused); ``can_send_failure`` on the controller's
CAN sends; ``rogue_sender`` is another node sending on the bus (its own handle). Times are seconds of run time: a fault acts from ``t_s`` until
``until_s`` (default: the end of the run). :func:`drive_sim_fault` turns a drive
fault into the simulator's ``set_fault`` arguments.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

import pydantic
from pydantic import Field

from hil.scenario.fields import FiniteFloat, Name, NonNegFloat, PosFraction, Side, Strict
from hil.sim.odrive import AXIS_ERROR_NAMES, axis_error_bits


class _Fault(Strict):
    t_s: NonNegFloat
    until_s: NonNegFloat | None = Field(None, description="default: until the end of the run")


class SensorStuck(_Fault):
    """The channel holds the value it had at ``t_s``."""

    kind: Literal["sensor_stuck"]
    channel: Name


class SensorNan(_Fault):
    kind: Literal["sensor_nan"]
    channel: Name


class SensorOutOfRange(_Fault):
    """The channel reads ``value`` (ADC units; default 10 % of the range above max_value)."""

    kind: Literal["sensor_out_of_range"]
    channel: Name
    value: FiniteFloat | None = None


class SensorStale(_Fault):
    """The ADC stops delivering new samples (the last one ages)."""

    kind: Literal["sensor_stale"]


class _DriveFault(_Fault):
    side: Side


class DriveSilent(_DriveFault):
    """The drive sends nothing and ignores every frame."""

    kind: Literal["drive_silent"]


class DriveErrorFault(_DriveFault):
    """The drive goes to its error state (axis IDLE) with ``code``, an Axis_Error bit
    name of the vehicle's firmware generation (0.6: ODriveError, e.g. DRV_FAULT;
    0.5: AxisError, e.g. MOTOR_FAILED)."""

    kind: Literal["drive_error"]
    code: str = Field("DRV_FAULT", json_schema_extra={"enum": list(AXIS_ERROR_NAMES)})

    @pydantic.field_validator("code")
    @classmethod
    def _code(cls, v: str) -> str:
        if v not in AXIS_ERROR_NAMES:
            raise ValueError(f"expected an AxisError name: {', '.join(AXIS_ERROR_NAMES)}")
        return v


class DriveNoFeedback(_DriveFault):
    """The drive sends no encoder estimates (heartbeat kept)."""

    kind: Literal["drive_no_feedback"]


class FrameLoss(_DriveFault):
    """This fraction of the drive's received and sent frames is dropped."""

    kind: Literal["frame_loss"]
    side: Side = "both"
    fraction: PosFraction


class FrameCorrupt(_DriveFault):
    """This fraction of the drive's sent frames is corrupted."""

    kind: Literal["frame_corrupt"]
    side: Side = "both"
    fraction: PosFraction


class DriveEmcy(_DriveFault):
    """CiA 402: the drive sends an EMCY with ``emcy_code`` and enters Fault."""

    kind: Literal["drive_emcy"]
    emcy_code: int = Field(0x2310, gt=0, le=0xFFFF)


class DriveHeartbeatStop(_DriveFault):
    """CiA 402: the drive's heartbeat producer stops (its PDOs go on)."""

    kind: Literal["drive_heartbeat_stop"]


class DriveStaysDisabled(_DriveFault):
    """CiA 402: the drive ignores Shutdown and stays in Switch on disabled (acts at start-up)."""

    kind: Literal["drive_stays_disabled"]


class DriveSdoAbort(_DriveFault):
    """CiA 402: the drive aborts SDO writes to object ``index`` (acts at start-up)."""

    kind: Literal["drive_sdo_abort"]
    index: int = Field(0x6060, ge=0x1000, le=0xFFFF)
    abort_code: int = Field(0x06090030, gt=0, le=0xFFFFFFFF)


class DriveWrongMode(_DriveFault):
    """CiA 402: the drive boots in mode of operation ``mode`` (1 profile position, ...)
    and ignores 6060h writes, so 6061h shows it (acts at start-up)."""

    kind: Literal["drive_wrong_mode"]
    mode: int = Field(1, ge=-128, le=127)


class DriveRpdoTimeout(_DriveFault):
    """CiA 402: the drive receives none of its RPDOs (the controller's commands are
    sent but lost on the drive's side): its RPDO deadline passes, EMCY 8250h, Fault."""

    kind: Literal["drive_rpdo_timeout"]


class DriveNmtReset(_DriveFault):
    """CiA 402: a third node on the bus sends the drive NMT reset node (or reset
    communication), once, at ``t_s``: the drive boots up again, Pre-operational."""

    kind: Literal["drive_nmt_reset"]
    command: Literal["reset_node", "reset_communication"] = "reset_node"


#: fault kinds only a CiA 402 drive has
CIA402_FAULT_KINDS = ("drive_emcy", "drive_heartbeat_stop", "drive_stays_disabled",
                      "drive_sdo_abort", "drive_wrong_mode", "drive_rpdo_timeout",
                      "drive_nmt_reset")
#: fault kinds that act at the drives' start-up (injected at t = 0)
STARTUP_FAULT_KINDS = ("drive_stays_disabled", "drive_sdo_abort", "drive_wrong_mode")


class CanSendFailure(_Fault):
    """The controller's CAN sends fail."""

    kind: Literal["can_send_failure"]


class RogueFrame(Strict):
    """One frame a rogue node sends: a standard 11-bit id and 0..8 data bytes as hex
    (spaces allowed)."""

    id: int = Field(ge=0, le=0x7FF)
    data: str = Field("", max_length=32, pattern=r"^[0-9a-fA-F ]*$")

    @pydantic.field_validator("data")
    @classmethod
    def _bytes(cls, v: str) -> str:
        raw = v.replace(" ", "")
        if len(raw) % 2 or len(raw) > 16:
            raise ValueError("expected 0 to 8 bytes as pairs of hex digits")
        return raw.lower()

    @property
    def payload(self) -> bytes:
        """The data bytes."""
        return bytes.fromhex(self.data)


class RogueSender(_Fault):
    """Another node on the bus sends ``frames`` in turn, ``rate_hz`` frames per second,
    from its own bus handle (so they are truly foreign to the controller)."""

    kind: Literal["rogue_sender"]
    rate_hz: float = Field(100.0, gt=0, le=20_000, allow_inf_nan=False)
    frames: list[RogueFrame] = Field(min_length=1, max_length=64)


SensorFault = SensorStuck | SensorNan | SensorOutOfRange | SensorStale
SENSOR_FAULTS = (SensorStuck, SensorNan, SensorOutOfRange, SensorStale)
DriveFault = (DriveSilent | DriveErrorFault | DriveNoFeedback | FrameLoss | FrameCorrupt
              | DriveEmcy | DriveHeartbeatStop | DriveStaysDisabled | DriveSdoAbort
              | DriveWrongMode | DriveRpdoTimeout | DriveNmtReset)


class DutFreeze(Strict):
    """``hil run --dut process`` only: the controller's process is stopped (SIGSTOP) at
    ``t_s`` and resumed (SIGCONT) at ``until_s``; the drives must stop by their own
    command watchdog, and the controller latch ``controller_stalled`` on resume."""

    kind: Literal["dut_freeze"]
    t_s: NonNegFloat
    until_s: NonNegFloat

    @pydantic.model_validator(mode="after")
    def _order(self) -> DutFreeze:
        if not self.until_s > self.t_s:
            raise ValueError("until_s must be after t_s (the time the process resumes)")
        return self


class PinChannelFault(_Fault):
    """``hil run --dut process --stimulus dac`` only, at the ADC's pins
    (docs/hil-wiring.md): ``pin_open``, the channel's input cut from its buffer (the
    wiring's pull-up takes it to the rail); ``pin_short_ground`` / ``pin_short_reference``,
    the input shorted to 0 V / to the rail."""

    kind: Literal["pin_open", "pin_short_ground", "pin_short_reference"]
    channel: Name


class DacFrozen(_Fault):
    """``--stimulus dac`` only: the DAC stops updating its outputs (they hold)."""

    kind: Literal["dac_frozen"]


class AdcDrdyStuck(_Fault):
    """``--stimulus dac`` only: the ADS1256's DRDY line stays high (no conversion is seen
    done)."""

    kind: Literal["adc_drdy_stuck"]


#: faults on the bus or the controller's side of it, not of a simulated drive
LINK_FAULTS = (CanSendFailure, RogueSender, DutFreeze)
#: faults at the ADC's pins: ``hil run --dut process --stimulus dac`` only
PIN_FAULTS = (PinChannelFault, DacFrozen, AdcDrdyStuck)
PIN_FAULT_KINDS: tuple[str, ...] = (
    "pin_open", "pin_short_ground", "pin_short_reference", "dac_frozen", "adc_drdy_stuck")
Fault = Annotated[SensorFault | DriveFault | CanSendFailure | RogueSender | DutFreeze
                  | PinChannelFault | DacFrozen | AdcDrdyStuck,
                  Field(discriminator="kind")]
FAULT_KINDS: tuple[str, ...] = (
    "sensor_stuck", "sensor_nan", "sensor_out_of_range", "sensor_stale", "drive_silent",
    "drive_error", "drive_no_feedback", "frame_loss", "frame_corrupt", "can_send_failure",
)


def drive_sim_fault(f: DriveFault, firmware: str | None) -> tuple[str, str, dict[str, Any]]:
    """``(kind, side, params)`` for the drive simulator's ``set_fault``, for a vehicle
    with ODrive firmware generation ``firmware`` (checked at load), or None for a
    CiA 402 vehicle (its ``drive_error`` is the simulator's default EMCY 5000h,
    device hardware: ``drive_emcy`` names a code)."""
    if isinstance(f, DriveErrorFault):
        if firmware is None:
            return "error", f.side, {}
        return "error", f.side, {"axis_error": axis_error_bits(f.code, firmware)}
    if isinstance(f, FrameLoss | FrameCorrupt):
        return ("drop" if isinstance(f, FrameLoss) else "corrupt"), f.side, {"p": f.fraction}
    if isinstance(f, DriveEmcy):
        return "error", f.side, {"emcy_code": f.emcy_code}
    if isinstance(f, DriveSdoAbort):
        return "sdo_abort", f.side, {"index": f.index, "code": f.abort_code}
    if isinstance(f, DriveWrongMode):
        return "wrong_mode", f.side, {"mode": f.mode}
    if isinstance(f, DriveRpdoTimeout):
        return "rpdo_loss", f.side, {}
    if isinstance(f, DriveNmtReset):
        return "nmt_reset", f.side, {"command": f.command}
    if isinstance(f, DriveHeartbeatStop | DriveStaysDisabled):
        return ("heartbeat_stop" if isinstance(f, DriveHeartbeatStop) else "stay_disabled"
                ), f.side, {}
    return ("silent" if isinstance(f, DriveSilent) else "no_feedback"), f.side, {}


__all__ = [
    "CIA402_FAULT_KINDS",
    "FAULT_KINDS",
    "LINK_FAULTS",
    "PIN_FAULTS",
    "PIN_FAULT_KINDS",
    "SENSOR_FAULTS",
    "STARTUP_FAULT_KINDS",
    "AdcDrdyStuck",
    "CanSendFailure",
    "DacFrozen",
    "DriveEmcy",
    "DriveErrorFault",
    "DriveFault",
    "DriveHeartbeatStop",
    "DriveNmtReset",
    "DriveNoFeedback",
    "DriveRpdoTimeout",
    "DriveSdoAbort",
    "DriveSilent",
    "DriveStaysDisabled",
    "DriveWrongMode",
    "DutFreeze",
    "Fault",
    "FrameCorrupt",
    "FrameLoss",
    "PinChannelFault",
    "RogueFrame",
    "RogueSender",
    "SensorFault",
    "SensorNan",
    "SensorOutOfRange",
    "SensorStale",
    "SensorStuck",
    "drive_sim_fault",
]
