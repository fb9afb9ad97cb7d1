"""The drive protocol seam: one base that holds what every protocol shares, one
subclass per real protocol.

The controller talks to its two wheel drives only through :class:`DriveProtocol`
(implementations live in packages under ``firmware_bridge/can/``, e.g.
``firmware_bridge.can.odrive``, each registered by name in
:data:`firmware_bridge.registry.DRIVE_PROTOCOLS`;
:func:`firmware_bridge.can.make_drive_protocol` picks one from
``vehicle.drive.protocol``). Nothing outside those packages knows a protocol's
states, ids or error bits: feedback is protocol-neutral (:class:`DriveFeedback`),
and faults are typed causes (:class:`~firmware_bridge.faults.FaultCause`).

As python-can's ``BusABC``, the base is a template: it owns sending a batch,
the receive loop, error frames and the bus state, the build-then-send actions,
the blocking start-up and the load-time bus-plan check; a protocol provides its
frames (``make_*``, pure: bytes tested without a bus), its receive
classification, the naming of a failed send, its start sequence and its ids.
Time is an argument (``now_ns``, integer ns since the run started): no
implementation reads a clock (:meth:`DriveProtocol.start_blocking` is the one
wall-clock convenience).
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, ClassVar, Protocol, Self

import can

from firmware_bridge.can.bus import bus_state as backend_state
from firmware_bridge.can.busload import CyclicFrame
from firmware_bridge.can.drive_state import (
    DriveFeedback,
    DriveSide,
    LinkCounters,
    StartupPhase,
    StartupStatus,
)
from firmware_bridge.can.error_frames import error_frame_state, worse_state
from firmware_bridge.can.foreign import ECHO_MEMORY_FRAMES, EchoMemory, ForeignFrame
from firmware_bridge.can.frame import Frame
from firmware_bridge.can.status import CONTROLLER_FRAME_IDS, check_status_config
from firmware_bridge.config.drive import BaseDriveConfig
from firmware_bridge.errors import CanLinkError, DriveStartupError
from firmware_bridge.faults import FaultKind

if TYPE_CHECKING:
    from firmware_bridge.config.vehicle import VehicleConfig

#: called with every frame sent and received (e.g. a CanLog)
FrameLog = Callable[[can.Message], None]

_ACTIVE = can.BusState.ACTIVE
class ClockLike(Protocol):
    def now_ns(self) -> int: ...
    def sleep_until(self, deadline_ns: int) -> None: ...


class DriveProtocol(ABC):
    """Two wheel drives behind one CAN protocol.

    Args:
        bus: an open python-can bus (see :func:`firmware_bridge.can.bus.open_bus`).
        vehicle: the validated vehicle file; its ``drive`` must be an instance of
            the class's :attr:`config_model`.
        log: called with every frame sent and received (e.g. a
            :class:`~firmware_bridge.can.log.CanLog`); frame timestamps are set to
            the run time ``now_ns / 1e9`` s before the call.
        max_frames_per_poll: bound on the frames one :meth:`poll` drains, so a
            flooding bus cannot stall the motion tick.

    Raises:
        TypeError: ``vehicle.drive`` is not this protocol's section.

    Builders (``make_*``) return the frames of one action (an implementation may
    reuse its hot-path frames from call to call, as the ODrive link does);
    :meth:`command`, :meth:`stop`, :meth:`estop` and :meth:`clear_errors` are
    build, then :meth:`send_batch`.

    Send failures raise :class:`~firmware_bridge.errors.CanLinkError` whose
    ``cause`` is a ``CAN_SEND_FAILED`` :class:`~firmware_bridge.faults.FaultCause`
    (the controller turns it into a latched fault); received garbage never
    raises, it is counted in :attr:`counters`.
    """

    #: the model of this protocol's ``drive:`` section (the vehicle file's drive is
    #: validated with it)
    config_model: ClassVar[type[BaseDriveConfig]]
    #: the counters this protocol keeps (:class:`LinkCounters` or a subclass)
    counters_type: ClassVar[type[LinkCounters]] = LinkCounters

    counters: LinkCounters
    #: the last failing ``recv``'s error ("" when none)
    last_rx_error: str
    #: the start-up timeout in force (s): ``drive.startup_timeout_s`` unless
    #: :meth:`reset_startup` was given another for this sequence
    startup_timeout_s: float
    #: the host-to-drive arbitration ids (11-bit) this protocol sends its drives (set
    #: by each implementation): a data frame received on one that this instance did not
    #: send is foreign (``rx_foreign``, :attr:`foreign_last`)
    _tx_ids: set[int]
    #: the latest foreign frame received (None: none yet)
    foreign_last: ForeignFrame | None

    def __init__(self, bus: can.BusABC, vehicle: VehicleConfig, *,
                 log: FrameLog | None = None, max_frames_per_poll: int = 4096) -> None:
        drive = vehicle.drive
        if not isinstance(drive, self.config_model):
            raise TypeError(f"{type(self).__name__} is not the protocol of drive.protocol "
                            f"{drive.protocol!r}")
        self._bus = bus
        self._log = log
        self._max_frames = max_frames_per_poll
        self.counters = self.counters_type()
        self.last_rx_error = ""
        self._error_state = can.BusState.ACTIVE
        self._default_timeout_s = float(drive.startup_timeout_s)
        self.startup_timeout_s = self._default_timeout_s
        #: the step period of :meth:`start_blocking`, s
        self._startup_poll_s = drive.feedback_interval_s
        self._tx_ids = set()
        #: the latest frames sent per id (their echoes), the cause a foreign frame is
        self._echo = EchoMemory()
        self.foreign_last = None

    @classmethod
    def from_vehicle(cls, vehicle: VehicleConfig, bus: can.BusABC, *,
                     log: FrameLog | None = None) -> Self:
        """The protocol of a vehicle file on an open bus (what
        :func:`firmware_bridge.can.make_drive_protocol` calls).

        Raises:
            TypeError: ``vehicle.drive`` is not this protocol's section.
            ConfigError: the protocol's files do not fit (CiA 402: EDS, mapping).
        """
        return cls(bus, vehicle, log=log)

    # Load-time checks (class methods: no bus) ---------------------------------------
    @classmethod
    def check_vehicle(cls, vehicle: VehicleConfig, vehicle_path: Path) -> VehicleConfig:
        """Every load-time check of a vehicle that needs this protocol: first the bus
        plan every protocol shares (the controller's status frames beside the drives'
        :meth:`frame_ids` and :meth:`cyclic_traffic`:
        :func:`~firmware_bridge.can.status.check_status_config`), then the protocol's
        own files (:meth:`_check_files`). Returns the vehicle with the protocol's paths
        resolved.

        Raises:
            ConfigError: naming ``vehicle_path``, the key and why (no line: the
                loader adds it).
        """
        check_status_config(vehicle, cls.frame_ids(vehicle), cls.cyclic_traffic(vehicle),
                            file=str(vehicle_path))
        return cls._check_files(vehicle, vehicle_path)

    @classmethod
    def _check_files(cls, vehicle: VehicleConfig, vehicle_path: Path) -> VehicleConfig:
        """The protocol's own files (none by default: the vehicle unchanged)."""
        return vehicle

    @classmethod
    @abstractmethod
    def frame_ids(cls, vehicle: VehicleConfig) -> dict[int, str]:
        """Every arbitration id the two drives (and the protocol's master) may use,
        with what uses it, e.g. ``"drive.node_ids.left (ODrive node 0)"`` (its first
        word is the key that chose the id)."""

    @classmethod
    @abstractmethod
    def cyclic_traffic(cls, vehicle: VehicleConfig) -> list[CyclicFrame]:
        """The two drives' cyclic frames at their worst case, for the bus-load budget."""

    # Pure frame builders -------------------------------------------------------
    @abstractmethod
    def make_command(self, left_wheel_radps: float, right_wheel_radps: float) -> list[Frame]:
        """The frames of one tick's wheel velocity setpoints (rad/s at the wheel).

        Raises:
            ValueError: a setpoint is not finite or not representable.
        """

    @abstractmethod
    def make_stop(self) -> list[Frame]:
        """Zero velocity, then idle / disable / quick stop, to both drives."""

    @abstractmethod
    def make_estop(self) -> list[Frame]:
        """Emergency stop to both drives."""

    @abstractmethod
    def make_clear_errors(self) -> list[Frame]:
        """Clear the drives' errors (ODrive Clear_Errors, CiA 402 fault reset)."""

    # Transmit ---------------------------------------------------------------------
    def send_batch(self, frames: Sequence[Frame], now_ns: int) -> None:
        """Send one tick's frames (timestamps set to ``now_ns``); every frame is
        attempted, then the first failure is raised.

        Raises:
            CanLinkError: a frame could not be sent; its ``cause`` is
                ``CAN_SEND_FAILED`` naming the drive (:meth:`_send_failure`).
        """
        t_s = now_ns * 1e-9
        send, c, log = self._bus.send, self.counters, self._log
        failed: tuple[can.Message, Exception] | None = None
        for msg in frames:
            msg.timestamp = t_s
            try:
                send(msg)
            except (can.CanError, OSError) as err:
                c.tx_errors += 1
                if failed is None:
                    failed = (msg, err)
                continue
            c.tx_frames += 1
            if msg.arbitration_id in self._tx_ids:
                self.note_sent(msg)
            if log is not None:
                log(msg)
        if failed is not None:
            raise self._send_failure(*failed) from failed[1]

    @abstractmethod
    def _send_failure(self, msg: can.Message, err: Exception) -> CanLinkError:
        """The error for a frame whose send failed: its text names the frame, the
        drive (side and node) and the bus's error; its ``cause`` is
        ``CAN_SEND_FAILED`` with the drive as subject."""

    def command(self, left_wheel_radps: float, right_wheel_radps: float, now_ns: int) -> None:
        """Send one tick's wheel velocity setpoints (rad/s at the wheel) as one batch.

        Raises:
            CanLinkError: a frame could not be sent.
            ValueError: a setpoint is not finite or not representable.
        """
        self.send_batch(self.make_command(left_wheel_radps, right_wheel_radps), now_ns)

    def stop(self, now_ns: int) -> None:
        """Zero velocity, then idle, on both drives; a later :meth:`startup_step`
        starts afresh. Raises CanLinkError."""
        self.reset_startup()
        self.send_batch(self.make_stop(), now_ns)

    def estop(self, now_ns: int) -> None:
        """Emergency stop both drives; a later :meth:`startup_step` starts afresh.
        Raises CanLinkError."""
        self.reset_startup()
        self.send_batch(self.make_estop(), now_ns)

    def clear_errors(self, now_ns: int) -> None:
        """Ask both drives to clear their errors. Raises CanLinkError."""
        self.send_batch(self.make_clear_errors(), now_ns)

    # Start-up ---------------------------------------------------------------------
    @abstractmethod
    def startup_step(self, now_ns: int) -> StartupStatus:
        """Advance the non-blocking start sequence; call every tick until done.

        Raises:
            CanLinkError: a start frame could not be sent.
        """

    def reset_startup(self, timeout_s: float | None = None) -> None:
        """Forget any start-up progress: the next :meth:`startup_step` starts over
        (after a fault reset, a stop or an emergency stop).

        Args:
            timeout_s: replaces ``drive.startup_timeout_s`` for the next sequence
                only (None: the vehicle file's value), s.
        """
        self.startup_timeout_s = (self._default_timeout_s if timeout_s is None
                                  else float(timeout_s))
        self._reset_startup()

    @abstractmethod
    def _reset_startup(self) -> None:
        """Forget the protocol's start-up progress (:meth:`reset_startup`)."""

    def start_blocking(self, clock_or_sleep: ClockLike | Callable[[float], None] = time.sleep,
                       timeout_s: float | None = None) -> None:
        """Run the start sequence to completion (wall-clock convenience): a
        :meth:`startup_step` every feedback period of the drives.

        Args:
            clock_or_sleep: a clock with ``now_ns()``/``sleep_until(ns)`` (e.g.
                ``firmware_bridge.clock.WallClock``), or a ``sleep(seconds)``
                function, in which case ``time.monotonic_ns`` is the time base.
            timeout_s: overrides ``drive.startup_timeout_s``, s.

        Raises:
            DriveStartupError: a drive did not come up (names side and node id).
            CanLinkError: a start frame could not be sent.
        """
        if hasattr(clock_or_sleep, "now_ns") and hasattr(clock_or_sleep, "sleep_until"):
            clock: ClockLike = clock_or_sleep  # type: ignore[assignment]
            now, sleep_until = clock.now_ns, clock.sleep_until
        else:
            sleep: Callable[[float], None] = clock_or_sleep  # type: ignore[assignment]
            now = time.monotonic_ns

            def sleep_until(deadline_ns: int) -> None:
                sleep(max(0.0, (deadline_ns - time.monotonic_ns()) * 1e-9))

        self.reset_startup(timeout_s)
        period_ns = int(self._startup_poll_s * 1e9)
        t = now()
        while True:
            status = self.startup_step(t)
            if status.ready:
                return
            if status.failed:
                raise DriveStartupError(status.message, cause=status.cause)
            sleep_until(t + period_ns)
            t = now()

    # Receive ----------------------------------------------------------------------
    def poll(self, now_ns: int) -> None:
        """Drain received frames (``recv(timeout=0)`` until None, at most
        ``max_frames_per_poll``) and update the feedback with time ``now_ns``.

        Never raises for anything received: unknown ids, wrong lengths, error,
        remote and echoed frames are counted; a failing ``recv`` (undecodable
        datagram, closed bus) is counted in ``rx_recv_errors`` and ends the poll.
        """
        self._drain(self._bus, self._log, self._max_frames, self.handle_frame, now_ns)

    def _drain(self, bus: can.BusABC, log: FrameLog | None, max_frames: int,
               handle: Callable[[can.Message, int], None], now_ns: int) -> None:
        """The receive loop of :meth:`poll`: at most ``max_frames`` frames from ``bus``,
        each stamped with ``now_ns``, ``handle(msg, now_ns)``, then logged (when ``log``)
        unless ``handle`` counted it as an echo (``rx_echo``: a frame only this host
        sends, which a bus such as ``udp_multicast`` hands back; it was logged when sent,
        so a log, a trace or a bus-load figure counts it once); a failing ``recv``
        (undecodable datagram, closed bus) is counted in ``rx_recv_errors``, kept in
        ``last_rx_error`` and ends the drain."""
        recv, c = bus.recv, self.counters
        for _ in range(max_frames):
            try:
                msg = recv(0.0)
            except Exception as err:  # noqa: BLE001 - any backend failure is counted
                c.rx_recv_errors += 1
                self.last_rx_error = f"{type(err).__name__}: {err}"
                return
            if msg is None:
                return
            if log is None:
                handle(msg, now_ns)
                continue
            msg.timestamp = now_ns * 1e-9
            echoes = c.rx_echo
            handle(msg, now_ns)
            if c.rx_echo == echoes:  # our own frame handed back: logged once, when sent
                log(msg)

    def handle_frame(self, msg: can.Message, now_ns: int) -> None:
        """Classify one received frame, update the feedback, count it; never raises.

        Every frame counts in ``rx_frames``; an error frame in ``rx_error_frames``
        (and the bus state it reports is kept). A standard data frame on one of our
        host-to-drive ids (or a watched id: :meth:`watch_id`) is our own echo
        (``rx_echo``) when the backend marks it as ours (``is_rx`` False: ``virtual``,
        SocketCAN) or it repeats the data of one of our latest frames on that id not
        echoed yet (``udp_multicast`` hands a sender its frames back unmarked); any other
        is foreign (``rx_foreign``, kept in :attr:`foreign_last`: the controller latches
        ``CAN_FOREIGN_COMMAND``). The controller's own status and prompt frames
        (:data:`~firmware_bridge.can.status.CONTROLLER_FRAME_IDS`) on an id not watched
        count in ``rx_echo``. Every other frame goes to the protocol's :meth:`_handle_frame`.
        """
        c = self.counters
        c.rx_frames += 1
        if msg.is_error_frame:
            c.rx_error_frames += 1
            self._note_error_frame(msg)
            return
        aid = msg.arbitration_id
        if (aid in self._tx_ids and not msg.is_remote_frame and not msg.is_extended_id
                and not msg.is_fd):
            if not msg.is_rx or self._echo.take(aid, msg.data):
                c.rx_echo += 1
            else:
                c.rx_foreign += 1
                self.foreign_last = self._echo.foreign(aid, msg.data, now_ns)
            return
        if aid in CONTROLLER_FRAME_IDS and not msg.is_extended_id:
            c.rx_echo += 1   # the controller's own status frame, handed back
            return
        self._handle_frame(msg, now_ns)

    def watch_id(self, aid: int, kind: FaultKind) -> None:
        """Also treat a frame on ``aid`` (11-bit) that this controller did not send as
        foreign, latched as ``kind`` (the controller's own status frame id: another
        controller's status is ``CAN_SECOND_CONTROLLER``); frames this controller sends
        on it outside :meth:`send_batch` go through :meth:`note_sent`."""
        self._tx_ids.add(aid)
        self._echo.kinds[aid] = kind

    def note_sent(self, msg: can.Message) -> None:
        """A frame this controller sent on a watched id (its echo is not foreign)."""
        if msg.arbitration_id in self._tx_ids:
            self._echo.note(msg.arbitration_id, msg.data)

    def own_ids(self) -> frozenset[int]:
        """The ids this controller sends on (host-to-drive and watched): a frame on one
        from another node is foreign; at start-up, another controller's."""
        return frozenset(self._tx_ids)

    @abstractmethod
    def _handle_frame(self, msg: can.Message, now_ns: int) -> None:
        """Classify one received frame that is not an error frame (count it in exactly
        one rx class), update the feedback; never raises."""

    def _note_error_frame(self, msg: can.Message) -> None:
        """Track the controller's state from a SocketCAN error frame."""
        self._error_state = error_frame_state(msg, self._error_state)

    # Introspection --------------------------------------------------------------------
    @abstractmethod
    def feedback(self, side: DriveSide) -> DriveFeedback:
        """The live feedback record of one drive (updated in place by poll)."""

    def bus_state(self) -> can.BusState:
        """The worse of the backend's state and what received SocketCAN error
        frames reported: ``ACTIVE``; ``PASSIVE`` (error-passive); ``ERROR``
        (bus-off). Anything but ``ACTIVE`` is a fault for the controller."""
        backend = backend_state(self._bus)
        if self._error_state is _ACTIVE:  # rank 0 is never worse: skip the enum hashing
            return backend
        return worse_state(self._error_state, backend)

    @abstractmethod
    def cyclic_frame_ids(self, side: DriveSide) -> tuple[int, int]:
        """(heartbeat id, speed-feedback id): the arbitration ids (11-bit) of the
        frames one drive sends cyclically, for the bench's timing checks."""

    def rebase_time(self, offset_ns: int) -> None:
        """Move the time origin: every time this protocol keeps (feedback times,
        and in implementations start-up times) becomes ``t - offset_ns``.

        For a caller whose clock restarts, e.g. the bench, which brings the drives
        up at negative run time and then starts the scenario at 0. Implementations
        that keep more times extend this (and call it).
        """
        for side in DriveSide:
            fb = self.feedback(side)
            if fb.heartbeat_t_ns is not None:
                fb.heartbeat_t_ns -= offset_ns
            if fb.feedback_t_ns is not None:
                fb.feedback_t_ns -= offset_ns


__all__ = ["ECHO_MEMORY_FRAMES", "ClockLike", "DriveFeedback", "DriveProtocol", "DriveSide",
           "ForeignFrame", "FrameLog",
           "LinkCounters", "StartupPhase", "StartupStatus"]
