"""The drive simulator seam: one simulated drive, and the vehicle's pair of them.

:class:`SimDriveABC` holds what every protocol's simulated drive shares: the
fault injection (:mod:`hil.sim.faults`: set/clear, the silent/drop/corrupt
decisions on every frame received and sent, with the drive's one random
generator), the frame counters, and the standalone :meth:`~SimDriveABC.tick`.
A protocol implements the two steps that differ, :meth:`~SimDriveABC.handle`
(one received frame) and :meth:`~SimDriveABC.step` (state, watchdog, dynamics
and cyclic frames at a time), plus the hook for its own fault kinds
(:meth:`~SimDriveABC._apply_protocol_faults`).

:class:`SimPairABC` is the vehicle's two drives on one bus, as python-can's
``BusABC`` is the template of its backends: :meth:`~SimPairABC.tick` owns the
per-tick loop (drain the bus, deliver each frame, step both drives), fault
injection per side (:class:`~firmware_bridge.can.protocol.DriveSide`, or
``"both"``) and the fault timeline; a protocol implements
:meth:`~SimPairABC._make_drive` and :meth:`~SimPairABC._deliver` (which of its
drives a frame is for). Protocols are found by name in :mod:`hil.sim.registry`.

Time is the integer ``now_ns`` passed in; no wall clock is read, so runs in
simulated time are deterministic for a seed.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol

import can
import numpy as np
from pydantic import BaseModel

from firmware_bridge.can.frame import Frame
from firmware_bridge.can.protocol import DriveSide
from firmware_bridge.config import VehicleConfig
from firmware_bridge.errors import ConfigError
from hil.sim.faults import (
    CorruptParams,
    DropParams,
    FaultKind,
    FaultStep,
    NoParams,
    TimedFault,
    fault_kind,
    fault_timeline,
    kinds_of,
    validate_fault,
)
from hil.sim.params import SimDriveParams

TWO_PI = 2.0 * math.pi

_UBUF = 1024  # uniforms drawn from the rng at a time (drop/corrupt decisions)
_CanError = can.CanError
#: ``side`` of :meth:`SimPairABC.set_fault`: both drives
BOTH = "both"


class SimBus(Protocol):
    """What a simulated drive needs of its python-can bus."""

    def recv(self, timeout: float | None = ...) -> can.Message | None: ...
    def send(self, msg: can.Message, timeout: float | None = ...) -> None: ...


@dataclass(slots=True)
class SimCounters:
    """Frame counts of one simulated drive (every protocol's)."""

    rx_frames: int = 0      # handled (addressed to this drive)
    rx_dropped: int = 0     # by the drop/silent faults
    tx_frames: int = 0
    tx_dropped: int = 0     # by the drop/silent faults (and no_feedback where it drops)
    tx_corrupted: int = 0
    tx_errors: int = 0      # can.CanError on send (counted, not raised)


class SimDriveABC(ABC):
    """One simulated drive on ``bus`` as node ``node_id``: fault injection, counters.

    Subclasses set :attr:`FAULT_PARAMS` (the kinds they take) and implement
    :meth:`handle`, :meth:`step`, :attr:`running` and :meth:`status_text`; they keep
    :attr:`vel_turns_s` (actual motor speed, turns/s) current in :meth:`step`.

    Args:
        bus: the python-can bus frames are sent on (and read by :meth:`tick`).
        node_id: the drive's node id (range checked by the protocol).
        rng: the only randomness (drop/corrupt faults).
        params: simulator properties (:class:`~hil.sim.params.SimDriveParams`).
        counters: the protocol's counter record (a :class:`SimCounters`).
    """

    #: the fault kinds this protocol's drive takes, with their parameter models
    FAULT_PARAMS: ClassVar[Mapping[FaultKind, type[NoParams]]]
    #: actual motor speed, turns/s (the rig's plant reads it every tick)
    vel_turns_s: float

    def __init__(self, bus: SimBus, node_id: int, *, rng: np.random.Generator,
                 params: SimDriveParams | None, counters: SimCounters) -> None:
        self.node_id = node_id
        self.params = params or SimDriveParams()
        self.counters = counters
        self._bus, self._rng = bus, rng
        self.faults: dict[FaultKind, BaseModel] = {}
        self._silent = self._no_feedback = False
        self._drop_p = self._corrupt_p = 0.0
        self._corrupt_mode = "both"
        self._rx_fast = self._tx_fast = True   # no receive / no send fault
        self._ubuf = rng.random(_UBUF)
        self._ui = 0

    # -- the protocol's steps -------------------------------------------------------
    @abstractmethod
    def handle(self, msg: can.Message, now_ns: int) -> None:
        """One received frame at ``now_ns`` (ns); never raises on a bad frame."""

    @abstractmethod
    def step(self, now_ns: int) -> None:
        """Advance state, watchdog and dynamics to ``now_ns`` (ns); send due cyclic frames."""

    @property
    @abstractmethod
    def running(self) -> bool:
        """In closed-loop velocity control (ODrive CLOSED_LOOP_CONTROL, CiA 402
        Operation enabled)."""

    @abstractmethod
    def status_text(self) -> str:
        """The drive's state in a few words (``hil drive-sim``'s status line)."""

    def tick(self, now_ns: int) -> None:
        """A drive alone on its bus: handle every waiting frame, then :meth:`step` (ns)."""
        recv, handle = self._bus.recv, self.handle
        msg = recv(0.0)
        while msg is not None:
            handle(msg, now_ns)
            msg = recv(0.0)
        self.step(now_ns)

    # -- faults ---------------------------------------------------------------------
    def set_fault(self, kind: FaultKind | str, **params: Any) -> None:
        """Inject a fault (replacing one of the same kind); see :attr:`FAULT_PARAMS`.

        Raises:
            ConfigError: a kind this protocol does not take, or a missing/unknown/
                out-of-range parameter.
        """
        k, p = validate_fault(self.FAULT_PARAMS, kind, params)
        self.faults[k] = p
        self._apply_faults()
        self._on_fault_set(k)

    def clear_fault(self, kind: FaultKind | str) -> None:
        """Remove a fault (no-op if not active). What the fault latched in the drive
        (an error) stays until the drive is told to clear it, as on a real drive.

        Raises:
            ConfigError: a kind this protocol does not take.
        """
        k = fault_kind(self.FAULT_PARAMS, kind)
        self.faults.pop(k, None)
        self._apply_faults()
        self._on_fault_cleared(k)

    def _apply_faults(self) -> None:
        f = self.faults
        self._silent = FaultKind.SILENT in f
        self._no_feedback = FaultKind.NO_FEEDBACK in f
        drop, corrupt = f.get(FaultKind.DROP), f.get(FaultKind.CORRUPT)
        self._drop_p = drop.p if isinstance(drop, DropParams) else 0.0
        self._corrupt_p = corrupt.p if isinstance(corrupt, CorruptParams) else 0.0
        self._corrupt_mode = corrupt.mode if isinstance(corrupt, CorruptParams) else "both"
        self._rx_fast = not self._silent and not self._drop_p
        self._tx_fast = self._rx_fast and not self._corrupt_p
        self._apply_protocol_faults(f)

    def _apply_protocol_faults(self, faults: Mapping[FaultKind, BaseModel]) -> None:
        """Hook: derive the protocol's own fault state from the active ``faults``."""

    def _on_fault_set(self, kind: FaultKind) -> None:
        """Hook: what injecting ``kind`` does at once (after :meth:`_apply_faults`)."""

    def _on_fault_cleared(self, kind: FaultKind) -> None:
        """Hook: what clearing ``kind`` does at once (after :meth:`_apply_faults`)."""

    def _uniform(self) -> float:
        if self._ui >= _UBUF:
            self._ubuf = self._rng.random(_UBUF)
            self._ui = 0
        u = float(self._ubuf[self._ui])
        self._ui += 1
        return u

    # -- frames through the faults --------------------------------------------------
    def _rx_dropped(self) -> bool:
        """The silent/drop faults' decision on a received frame (counted when dropped)."""
        if self._silent or (self._drop_p and self._uniform() < self._drop_p):
            self.counters.rx_dropped += 1
            return True
        return False

    def _tx_dropped(self) -> bool:
        """The silent/drop faults' decision on a frame to send (counted when dropped)."""
        if self._silent or (self._drop_p and self._uniform() < self._drop_p):
            self.counters.tx_dropped += 1
            return True
        return False

    def _send_out(self, msg: can.Message) -> None:
        """Send ``msg`` (its timestamp set), corrupted first by the corrupt fault's draw."""
        c = self.counters
        if self._corrupt_p and self._uniform() < self._corrupt_p:
            msg = self._corrupted(msg)
            c.tx_corrupted += 1
        try:
            self._bus.send(msg)
        except _CanError:
            c.tx_errors += 1
            return
        c.tx_frames += 1

    def _corrupted(self, msg: can.Message) -> Frame:
        mode = self._corrupt_mode
        if mode == "both":
            mode = "payload" if self._uniform() < 0.5 else "length"
        n = msg.dlc
        if mode == "length":
            n = (n + 1 + int(self._uniform() * 8)) % 9  # any length 0..8 but the right one
        data = self._rng.integers(0, 256, size=n, dtype=np.uint8).tobytes()
        return Frame(arbitration_id=msg.arbitration_id, is_extended_id=False, data=data,
                     timestamp=msg.timestamp)


def _side(side: DriveSide | str) -> DriveSide:
    try:
        return DriveSide(side)
    except ValueError:
        raise ConfigError("fault", "side", f"left, right or {BOTH}, got {side!r}") from None


class SimPairABC(ABC):
    """The vehicle's two simulated drives on one bus (``vehicle.drive.node_ids`` unless
    ``node_ids``); ``rng`` is split into one child generator per drive (left first).

    Subclasses set :attr:`PROTOCOL` and :attr:`DRIVE` and implement
    :meth:`_make_drive` and :meth:`_deliver`.

    Raises:
        ConfigError: the two node ids are equal, or the vehicle is not of this
            protocol (from the drives).
    """

    #: the ``drive.protocol`` this pair speaks
    PROTOCOL: ClassVar[str]
    #: its drive class (whose ``FAULT_PARAMS`` are the pair's fault kinds)
    DRIVE: ClassVar[type[SimDriveABC]]
    #: the ``file`` of this simulator's configuration errors
    COMPONENT: ClassVar[str] = "drive_sim"

    def __init__(self, bus: SimBus, vehicle: VehicleConfig, *, rng: np.random.Generator,
                 tick_rate_hz: int, params: SimDriveParams | None = None,
                 node_ids: tuple[int, int] | None = None) -> None:
        ids = node_ids or (vehicle.drive.node_ids.left, vehicle.drive.node_ids.right)
        if ids[0] == ids[1]:
            raise ConfigError(self.COMPONENT, "node_ids", "left and right must differ")
        rl, rr = rng.spawn(2)
        self.tick_rate_hz = tick_rate_hz
        self.bus = bus
        self.left = self._make_drive(ids[0], vehicle, rl, params)
        self.right = self._make_drive(ids[1], vehicle, rr, params)
        self._by_side = {DriveSide.LEFT: self.left, DriveSide.RIGHT: self.right}
        self._step_left, self._step_right = self.left.step, self.right.step
        g, signs = vehicle.geometry, vehicle.drive.wheel_signs
        #: wheel rad/s per motor turn/s of (left, right): the gear and the wheel's sign
        self.wheel_k = (TWO_PI / (g.gear_ratio * signs.left),
                        TWO_PI / (g.gear_ratio * signs.right))

    @classmethod
    def fault_kinds(cls) -> tuple[FaultKind, ...]:
        """The fault kinds this protocol's drives take."""
        return kinds_of(cls.DRIVE.FAULT_PARAMS)

    # -- the protocol's hooks -------------------------------------------------------
    @abstractmethod
    def _make_drive(self, node_id: int, vehicle: VehicleConfig, rng: np.random.Generator,
                    params: SimDriveParams | None) -> SimDriveABC:
        """One drive of the pair on :attr:`bus` (called left, then right)."""

    @abstractmethod
    def _deliver(self, msg: can.Message, now_ns: int) -> None:
        """Hand one received frame to the drive(s) it is for."""

    def wheel_speeds_radps(self) -> tuple[float, float]:
        """The wheels' actual speeds (rad/s, left, right): the drives' own state, whatever
        their frames say (a silent drive's wheel still turns or stops)."""
        kl, kr = self.wheel_k
        return self.left.vel_turns_s * kl, self.right.vel_turns_s * kr

    # -- the tick ---------------------------------------------------------------------
    def tick(self, now_ns: int) -> None:
        """Drain the bus, deliver each frame (:meth:`_deliver`), then step the left and
        the right drive (ns)."""
        recv, deliver = self.bus.recv, self._deliver
        msg = recv(0.0)
        while msg is not None:
            deliver(msg, now_ns)
            msg = recv(0.0)
        self._step_left(now_ns)
        self._step_right(now_ns)

    def add_to(self, scheduler: Any, *, order: int = 10, name: str = "drive_sim") -> None:
        """Register :meth:`tick` as one scheduler task at ``tick_rate_hz``."""
        scheduler.add_task(name, self.tick_rate_hz, self.tick, order=order)

    # -- sides --------------------------------------------------------------------------
    @property
    def drives(self) -> tuple[SimDriveABC, SimDriveABC]:
        """(left, right)."""
        return self.left, self.right

    def drive(self, side: DriveSide | str) -> SimDriveABC:
        """The drive of one side.

        Raises:
            ConfigError: not ``left`` or ``right``.
        """
        return self._by_side[_side(side)]

    def _sides(self, side: DriveSide | str) -> tuple[SimDriveABC, ...]:
        return self.drives if side == BOTH else (self.drive(side),)

    # -- faults -------------------------------------------------------------------------
    def set_fault(self, kind: FaultKind | str, side: DriveSide | str = BOTH,
                  **params: Any) -> None:
        """Inject a fault into the ``left``, ``right`` or ``both`` drives.

        Raises:
            ConfigError: a bad side, a kind this protocol does not take, or a bad
                parameter (nothing injected).
        """
        drives = self._sides(side)
        validate_fault(self.DRIVE.FAULT_PARAMS, kind, params)
        for d in drives:
            d.set_fault(kind, **params)

    def clear_fault(self, kind: FaultKind | str, side: DriveSide | str = BOTH) -> None:
        """Remove a fault from the ``left``, ``right`` or ``both`` drives."""
        for d in self._sides(side):
            d.clear_fault(kind)

    def timeline(self, faults: Sequence[TimedFault]) -> list[FaultStep]:
        """The injections and clearings of ``faults`` on this pair, in time order
        (:func:`hil.sim.faults.fault_timeline`).

        Raises:
            ConfigError: a fault this protocol does not take (checked now, not
                when its time comes).
        """
        for f in faults:
            self._sides(f.side)
            validate_fault(self.DRIVE.FAULT_PARAMS, f.kind, f.params)
        return fault_timeline(faults, self.set_fault, self.clear_fault)

    def status_line(self, t_ns: int) -> str:
        """One line: run time (s) and each drive's node id, state and counters."""
        def one(name: str, d: SimDriveABC) -> str:
            return (f"{name}[{d.node_id}] {d.status_text()} vel={d.vel_turns_s:+.2f}t/s "
                    f"rx={d.counters.rx_frames} tx={d.counters.tx_frames} "
                    f"faults={','.join(d.faults) or '-'}")
        return f"drive-sim t={t_ns / 1e9:7.1f}s  {one('L', self.left)}  {one('R', self.right)}"


__all__ = ["BOTH", "SimBus", "SimCounters", "SimDriveABC", "SimPairABC"]
