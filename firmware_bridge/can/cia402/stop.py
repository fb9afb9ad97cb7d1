"""What the CiA 402 master sends after a stop, mixed into
:class:`~firmware_bridge.can.cia402.protocol.Cia402Drives`.

A drive monitors its RPDO deadline (1400h:05, CiA 301's event timer) in NMT
Operational whatever its power state: a master that sends one quick stop and then
nothing makes a stopped drive fault with EMCY 8250h (RPDO timeout). So after
:meth:`~Cia402StopMixin.stop` (quick stop) or :meth:`~Cia402StopMixin.estop` (disable
voltage) the master keeps each drive's RPDO alive, target 0 with the same
controlword, at every ``poll`` (each motion tick) until the
next start-up begins (it sends NMT pre-operational first, which ends the PDOs). The
statusword the drive reports once disabled is logged, one line per drive.
Only drives this master started (NMT start sent) get a PDO.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from typing import TYPE_CHECKING

from firmware_bridge.can.cia402 import frames as f
from firmware_bridge.can.drive_state import DriveSide
from firmware_bridge.can.frame import Frame
from firmware_bridge.errors import CanLinkError

if TYPE_CHECKING:
    from firmware_bridge.can.cia402.feedback import DriveState

log = logging.getLogger("firmware_bridge.can.cia402")
_MOVING = (f.PowerState.OPERATION_ENABLED, f.PowerState.QUICK_STOP_ACTIVE,
           f.PowerState.FAULT_REACTION_ACTIVE, None)


class Cia402StopMixin:
    """Stop, emergency stop and fault reset to the started drives, and the RPDO kept
    alive after a stop."""

    _drives: dict[DriveSide, DriveState]
    _keep: dict[DriveState, int]

    if TYPE_CHECKING:  # provided by the protocol class
        def reset_startup(self, timeout_s: float | None = None) -> None: ...

        def send_batch(self, frames: Sequence[Frame], now_ns: int) -> None: ...

        def _rpdo(self, dr: DriveState, controlword: int, target: int) -> Frame: ...

    def stop(self, now_ns: int) -> None:
        """Target 0 with quick stop to each started drive, then kept alive; a later
        start-up starts afresh. Raises CanLinkError."""
        self.reset_startup()
        self._stop_with(int(f.Controlword.QUICK_STOP), now_ns)

    def estop(self, now_ns: int) -> None:
        """Target 0 with disable voltage to each started drive, then kept alive; a later
        start-up starts afresh. Raises CanLinkError."""
        self.reset_startup()
        self._stop_with(int(f.Controlword.DISABLE_VOLTAGE), now_ns)

    def clear_errors(self, now_ns: int) -> None:
        """Fault reset (controlword bit 7) with target 0 to each started drive.
        Raises CanLinkError."""
        frames = [self._rpdo(dr, int(f.Controlword.FAULT_RESET), 0)
                  for dr in self._drives.values() if dr.startup.started]
        if frames:
            self.send_batch(frames, now_ns)

    def _stop_with(self, controlword: int, now_ns: int) -> None:
        self._keep = {dr: controlword for dr in self._drives.values() if dr.startup.started}
        for dr in self._keep:
            dr.stop_logged = False
        frames = [self._rpdo(dr, controlword, 0) for dr in self._keep]
        if frames:
            self.send_batch(frames, now_ns)

    def _keep_alive(self, now_ns: int) -> None:
        """After a stop: each started drive's RPDO again (the protocol's poll calls
        this). Never raises: a failing send is counted in ``tx_errors``."""
        frames = []
        for dr, cw in self._keep.items():
            if not dr.startup.started:
                continue
            frames.append(self._rpdo(dr, cw, 0))
            if not dr.stop_logged and dr.power not in _MOVING and dr.sw is not None:
                dr.stop_logged = True
                log.info("%s: stopped, final statusword 0x%04X (%s)", dr.who(), dr.sw,
                         dr.power.label if dr.power is not None else "")
        if frames:
            try:
                self.send_batch(frames, now_ns)
            except CanLinkError:
                pass   # counted in tx_errors; the next poll tries again


__all__ = ["Cia402StopMixin"]
