"""The ``drive:`` section of a CiA 402 vehicle (``drive.protocol: cia402``); see docs/cia402.md."""

from __future__ import annotations

from typing import Annotated, ClassVar, Literal

from pydantic import Field, model_validator

from firmware_bridge.config.drive import BaseDriveConfig
from firmware_bridge.config.strict import PosFloat, PosInt, Strict

#: a CiA 402 PDO mapping entry: object index and sub-index in hex, ``"6040:00"``
OdEntry = Annotated[str, Field(pattern=r"^[0-9A-Fa-f]{4}:[0-9A-Fa-f]{2}$")]


class Cia402PdoConfig(Strict):
    """The PDO mapping written to each CiA 402 drive at start-up (objects as ``"6040:00"``).

    ``rpdo1`` (host to drive, every motion tick) must hold the controlword 6040h and
    the target velocity 60FFh; ``tpdo1`` (drive to host, every ``feedback_period_s``)
    the statusword 6041h and the velocity actual value 606Ch; ``tpdo2`` (same period)
    may hold more (the position actual value 6064h) or be empty (disabled). Each must
    fit in 8 bytes (checked against the EDS at load).
    """

    rpdo1: list[OdEntry] = Field(min_length=1, max_length=8)
    tpdo1: list[OdEntry] = Field(min_length=1, max_length=8)
    tpdo2: list[OdEntry] = Field(max_length=8)


U32 = Annotated[int, Field(ge=0, le=0xFFFFFFFF)]


class Cia402Identity(Strict):
    """The drives' identity object 1018h as the vehicle file expects it, read back over
    SDO at every start-up: vendor-ID 1018h:01, product code 1018h:02 and, when given,
    revision number 1018h:03. A drive that answers otherwise is not enabled
    (``DRIVE_IDENTITY_MISMATCH``)."""

    vendor_id: U32
    product_code: U32
    revision_number: U32 | None = None


class Cia402DriveConfig(BaseDriveConfig):
    """Two CiA 402 drives over CANopen: the shared drive keys plus the EDS, the mode
    of operation, the velocity unit, the SDO timeout, the feedback and SYNC periods,
    the PDO mapping and the drives' bus-load bound.

    The EDS (``eds_path``, relative to the vehicle file, or a file name shipped in
    ``firmware_bridge/can/cia402/``) is parsed and checked at load. Of the shared
    keys, ``command_watchdog_s`` is the RPDO1 event timer (the drive's deadline) and
    ``heartbeat_period_s`` the 1017h producer heartbeat time. ``identity`` (optional)
    is checked against each drive's 1018h at start-up.
    """

    node_id_range: ClassVar[tuple[int, int, str]] = (1, 127, "CANopen node id")
    feedback_period_key: ClassVar[str] = "feedback_period_s"

    protocol: Literal["cia402"]
    eds_path: str = Field(min_length=1)
    mode_of_operation: Literal["profile_velocity", "cyclic_sync_velocity"]
    velocity_unit: Literal["rpm", "increments_per_s"]
    increments_per_rev: PosInt | None  # encoder increments per motor revolution
    sdo_timeout_s: PosFloat            # one SDO request's response, at start-up
    feedback_period_s: PosFloat        # TPDO event timer, or every n-th SYNC (cyclic sync)
    sync_period_s: PosFloat | None     # the SYNC the host produces (cyclic sync velocity)
    pdo: Cia402PdoConfig
    bus_load_max: Annotated[float, Field(gt=0, le=1)]  # worst-case stuffing, fraction
    identity: Cia402Identity | None = None  # 1018h expected of both drives (None: not read)

    @model_validator(mode="after")
    def _check(self) -> Cia402DriveConfig:
        if self.mode_of_operation == "cyclic_sync_velocity":
            if self.sync_period_s is None:
                raise ValueError("sync_period_s is required for cyclic_sync_velocity")
            n = self.feedback_period_s / self.sync_period_s
            if not 1 <= round(n) <= 240 or abs(n - round(n)) > 1e-9:
                raise ValueError("feedback_period_s must be 1..240 times sync_period_s (the "
                                 "TPDOs go on every n-th SYNC)")
        if self.velocity_unit == "increments_per_s" and self.increments_per_rev is None:
            raise ValueError("increments_per_rev is required for velocity_unit increments_per_s")
        for name, ms in (("heartbeat_period_s", self.heartbeat_period_s),
                         ("command_watchdog_s", self.command_watchdog_s),
                         ("feedback_period_s", self.feedback_period_s)):
            if not 0.001 <= ms <= 65.535 or abs(ms * 1000 - round(ms * 1000)) > 1e-9:
                raise ValueError(f"{name} must be a whole number of ms in 1..65535 "
                                 "(a 16-bit ms object)")
        return self


__all__ = ["Cia402DriveConfig", "Cia402Identity", "Cia402PdoConfig", "OdEntry"]
