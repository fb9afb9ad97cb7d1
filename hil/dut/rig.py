"""The bench rig: the controller, its CAN link, drives (simulated or real), the
plant and the recorder, wired onto one scheduler.

:class:`Rig` is shared by ``hil run`` (simulated drives on a ``virtual`` bus,
simulated time by default) and ``hil bench`` (real drives on any python-can
bus, wall-clock time). Task order at one instant (docs/internals.md): fault
timeline 5, controller intent 20 (on each sample, or at fixed ticks:
:func:`~firmware_bridge.intent_trigger.add_intent_task`), motion 30: the simulated drives' tick (when
simulated), the controller's motion tick, then :attr:`Rig.after_motion`, then
the plant and the signal row of that same tick (one row per motion tick,
stamped with the tick's time, even when a wall-clock loop overruns). The
simulators read only the bus and the intent task never does, so ticking them
inside the motion task gives the same bytes as a task of their own before
intent (pinned by a test) at one scheduler dispatch less per tick.
"""

from __future__ import annotations

import contextlib
import uuid
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import can
import numpy as np

from firmware_bridge.adc import AdcSource
from firmware_bridge.can import make_drive_protocol
from firmware_bridge.can.adc_debug import AdcDebugPublisher, adc_debug_period_ticks
from firmware_bridge.can.bus import open_bus
from firmware_bridge.can.log import CanLog
from firmware_bridge.can.status import (
    StatusPublisher,
    status_event_gap_ticks,
    status_period_ticks,
)
from firmware_bridge.config import CanConfig, RiderProfile, VehicleConfig
from firmware_bridge.controller import Controller, Transition
from firmware_bridge.intent_trigger import IntentTrigger, add_intent_task
from firmware_bridge.scheduler import Scheduler
from firmware_bridge.states import ControllerState
from hil.record.can_stats import FrameStats
from hil.record.signals import EventKind, Level, SignalRecorder
from hil.sim.base import SimPairABC
from hil.sim.params import SimDriveParams
from hil.sim.plant import Plant
from hil.sim.registry import make_sim_pair as _make_sim_pair

NS_PER_S = 1_000_000_000


def _tee(log: Callable[[can.Message], None] | None,
         tap: Callable[[can.Message], None] | None) -> Callable[[can.Message], None] | None:
    """One frame callback from an optional log and an optional tap (log first)."""
    if log is None or tap is None:
        return log if tap is None else tap

    def both(msg: can.Message) -> None:
        log(msg)
        tap(msg)
    return both


def make_sim_pair(bus: can.BusABC, vehicle: VehicleConfig, *, rng: np.random.Generator,
                  tick_rate_hz: int, params: SimDriveParams | None = None) -> SimPairABC:
    """The two simulated drives speaking ``vehicle.drive.protocol``
    (:func:`hil.sim.registry.make_sim_pair`).

    Raises:
        ConfigError: no simulator for the protocol.
    """
    return _make_sim_pair(bus, vehicle, rng=rng, tick_rate_hz=tick_rate_hz, params=params)


class SendFailureBus:
    """Fault injection in front of a python-can bus: while ``failing`` is set,
    ``send`` raises :class:`can.CanOperationError` as a dead transceiver would;
    everything else is delegated to the real bus."""

    def __init__(self, bus: can.BusABC) -> None:
        self._bus = bus
        #: delegated as an attribute: polled every motion tick, no ``__getattr__`` detour
        self.recv = bus.recv
        self.send: Callable[..., None] = bus.send
        self.failing = False

    @property
    def failing(self) -> bool:
        """While True, ``send`` raises; setting it swaps ``send`` between the real
        bus's ``send`` (called directly: no wrapper frame per frame) and the failure."""
        return self._failing

    @failing.setter
    def failing(self, value: bool) -> None:
        self._failing = value
        self.send = self._failing_send if value else self._bus.send

    @staticmethod
    def _failing_send(msg: can.Message, timeout: float | None = None) -> None:
        raise can.CanOperationError("injected CAN send failure (transceiver fault)")

    @property
    def state(self) -> can.BusState:
        """The real bus's state (read every motion tick: no ``__getattr__`` detour)."""
        return self._bus.state

    def __getattr__(self, name: str) -> Any:
        return getattr(self._bus, name)


class Ticker(Protocol):
    """Ticked with the time (ns) at the start of every motion tick; closed at the end."""

    def tick(self, t_ns: int) -> None: ...
    def close(self) -> None: ...


@dataclass(frozen=True)
class TimedAction:
    """Something the fault timeline does at ``t_ns``."""

    t_ns: int
    text: str
    apply: Callable[[], None]


class Rig:
    """One controller with its bus, drives, plant and recorder on a scheduler.

    Args:
        vehicle, profile: the configuration.
        adc: the ADC source the controller reads.
        scheduler: the scheduler (simulated or wall clock).
        can_log_path: where to write every CAN frame (.blf/.asc), or None.
        simulate_drives: run two simulated drives on the same bus (``virtual``
            channel unique to this rig unless ``can_cfg`` says otherwise).
        can_cfg: the bus; default the vehicle's, with a fresh virtual channel
            when simulating.
        sim_params: drive simulator overrides.
        rng: randomness for the simulators (frame loss, corruption).
        on_chunk: passed to the recorder (e.g. a trace writer).
        frame_tap: called with every CAN frame the drive protocol sends or
            receives (after the CAN log), e.g. per-drive frame statistics.
        frame_stats: collect :attr:`frame_stats` (time, id and bits of every
            frame, for the trace's bus load); off, it is None.
        keep_signals: the recorder keeps the whole table (``recorder.finish()``);
            False: it only hands its chunks to its sinks (bounded memory, hil run).
    """

    def __init__(
        self,
        vehicle: VehicleConfig,
        profile: RiderProfile,
        adc: AdcSource,
        scheduler: Scheduler,
        *,
        can_log_path: Any = None,
        simulate_drives: bool = True,
        can_cfg: CanConfig | None = None,
        sim_params: SimDriveParams | None = None,
        rng: np.random.Generator | None = None,
        on_chunk: Callable[[dict[str, np.ndarray]], None] | None = None,
        frame_tap: Callable[[can.Message], None] | None = None,
        frame_stats: bool = True,
        keep_signals: bool = True,
    ) -> None:
        self.vehicle = vehicle
        self.scheduler = scheduler
        rng = rng if rng is not None else np.random.default_rng(0)
        if can_cfg is None:
            can_cfg = vehicle.can
            if simulate_drives and can_cfg.interface == "virtual":
                can_cfg = can_cfg.model_copy(update={"channel": f"hil-{uuid.uuid4().hex}"})
        self.can_cfg = can_cfg
        self.can_log = CanLog(can_log_path) if can_log_path is not None else None
        self.bus = open_bus(can_cfg)
        self.sim_bus: can.BusABC | None = None
        self.sims: SimPairABC | None = None
        if simulate_drives:
            self.sim_bus = open_bus(can_cfg)
            self.sims = make_sim_pair(self.sim_bus, vehicle, rng=rng,
                                      tick_rate_hz=vehicle.motion.rate_hz, params=sim_params)
        self.link_bus = SendFailureBus(self.bus)
        #: every frame the protocol sends or receives, for the trace's bus statistics
        self.frame_stats = FrameStats() if frame_stats else None
        tap = _tee(self.frame_stats, frame_tap)
        frame_log = _tee(self.can_log, tap)
        self.drives = make_drive_protocol(vehicle, self.link_bus,  # type: ignore[arg-type]
                                          log=frame_log)
        #: the controller's status frames, as the program sends them (the same bus, so an
        #: injected send failure hits them too; the same log, so a capture has them)
        #: and the link notes each as its own, so a bus that hands it back (udp_multicast)
        #: does not show it as another controller's
        status_log = _tee(frame_log, self.drives.note_sent)
        debug_ticks = adc_debug_period_ticks(vehicle)   # the ADC debug frame, when on
        self.status = StatusPublisher(self.link_bus,  # type: ignore[arg-type]
                                      status_period_ticks(vehicle), log=status_log,
                                      event_gap_ticks=status_event_gap_ticks(vehicle),
                                      adc_debug=None if debug_ticks is None else
                                      AdcDebugPublisher(self.link_bus,  # type: ignore[arg-type]
                                                        debug_ticks, log=status_log))
        self.recorder = SignalRecorder(vehicle.channels, on_chunk=on_chunk, keep=keep_signals)
        if self.frame_stats is not None:  # with every chunk of rows, the frames go to disk
            self.recorder.add_sink(self.frame_stats.spill)
        self.controller = Controller(vehicle, profile, adc, self.drives,
                                     on_transition=self._on_transition, status=self.status)
        self.plant = Plant(vehicle.geometry)
        self._actions: list[TimedAction] = []
        self._next_action = 0
        #: called at the start of every motion tick with the fault timeline (a rogue
        #: sender's frames), each closed at :meth:`shutdown`
        self._tickers: list[Ticker] = []
        self._sim_k = self.sims.wheel_k if self.sims is not None else (0.0, 0.0)
        self._zeros = (0.0,) * len(vehicle.channels)
        self._closed = False
        #: the sample-driven intent step once :meth:`add_tasks` ran (None: fixed ticks)
        self.intent_trigger: IntentTrigger | None = None
        #: called with the tick time (ns) right after each controller motion tick
        #: (frames handed to the bus), before the signal row is recorded
        self.after_motion: Callable[[int], None] | None = None

    # Wiring --------------------------------------------------------------------
    def add_actions(self, actions: list[TimedAction]) -> None:
        """Timed fault injections (applied at the start of their motion tick)."""
        self._actions = sorted([*self._actions, *actions], key=lambda a: a.t_ns)

    def add_ticker(self, ticker: Ticker) -> None:
        """Something to tick at the start of every motion tick, before the controller's,
        and to close at :meth:`shutdown` (a rogue node's sender)."""
        self._tickers.append(ticker)

    def add_tasks(self) -> None:
        """Put every task of the rig on the scheduler."""
        sched, rate = self.scheduler, self.vehicle.motion.rate_hz
        if self._actions or self._tickers:
            sched.add_task("faults", rate, self._fault_task, order=5)
        self.intent_trigger = add_intent_task(sched, self.controller, order=20)
        if self.sims is not None and self.sims.tick_rate_hz == rate:
            # one scheduler task per motion tick: simulators first, as a drive's frames
            # are on the bus before the controller polls (the same order as two tasks)
            sched.add_task("motion", rate, self.sim_motion_task, order=30)
            return
        if self.sims is not None:
            self.sims.add_to(sched, order=10)
        sched.add_task("motion", rate, self.motion_task, order=30)

    def sim_motion_task(self, t_ns: int) -> None:
        """The simulated drives' tick, then :meth:`motion_task` (one scheduler task)."""
        self.sims.tick(t_ns)  # type: ignore[union-attr]  # only scheduled with simulators
        # motion_task(t_ns), inlined (one call less per tick)
        self.controller.motion_task(t_ns)
        if self.after_motion is not None:
            self.after_motion(t_ns)
        self.record_task(t_ns)

    def motion_task(self, t_ns: int) -> None:
        """One motion tick: the controller's, :attr:`after_motion`, then its signal row."""
        self.controller.motion_task(t_ns)
        if self.after_motion is not None:
            self.after_motion(t_ns)
        self.record_task(t_ns)

    def _on_transition(self, tr: Transition) -> None:
        level: Level = "WARN" if tr.dst in (ControllerState.FAULT, ControllerState.ESTOP) else "INFO"
        self.recorder.event(tr.t_ns / NS_PER_S, EventKind.STATE,
                            level, f"{tr.src.name} -> {tr.dst.name}: {tr.reason}", tr.fault)

    def _fault_task(self, t_ns: int) -> None:
        for tk in self._tickers:
            tk.tick(t_ns)
        acts = self._actions
        while self._next_action < len(acts) and acts[self._next_action].t_ns <= t_ns:
            a = acts[self._next_action]
            self._next_action += 1
            a.apply()
            self.recorder.event(t_ns / NS_PER_S, EventKind.FAULT_INJECTION, "WARN", a.text)

    # The per-tick record --------------------------------------------------------
    def wheel_speeds_true(self) -> tuple[float, float]:
        """The wheels' actual speeds (rad/s): the simulators' state, else the feedback."""
        if self.sims is not None:
            return self.sims.wheel_speeds_radps()
        c = self.controller
        return c._fb_left.wheel_radps, c._fb_right.wheel_radps

    def record_task(self, t_ns: int) -> None:
        """Advance the plant and append one signal row for the motion tick at ``t_ns``."""
        c = self.controller
        sims = self.sims
        if sims is not None:  # wheel_speeds_true(), inlined (hot path)
            kl, kr = self._sim_k
            wl, wr = sims.left.vel_turns_s * kl, sims.right.vel_turns_s * kr
        else:
            wl, wr = c._fb_left.wheel_radps, c._fb_right.wheel_radps
        x, y, h = self.plant.advance_xyh(t_ns, wl, wr)
        cmd, it = c.cmd, c.intent
        sample = c.sample
        values = sample.values if sample is not None else self._zeros
        fl, fr = c.cmd_frames
        self.recorder.append((
            t_ns / NS_PER_S, int(c.state), it.cop, it.pressure, c.v_ref_mps, c.omega_ref_radps,
            cmd.v_mps, cmd.omega_radps, cmd.left_radps, cmd.right_radps,
            c._fb_left.wheel_radps, c._fb_right.wheel_radps, c.thumbs[0], c.thumbs[1],
            float(c.gate_open), x, y, h, float(c.latch.latched), float(it.active),
            float(fl), float(fr), *values))

    # Shutdown -----------------------------------------------------------------
    def shutdown(self, t_ns: int) -> None:
        """Zero velocity and idle to every drive (best effort), then close the buses
        and the CAN log. Safe to call twice."""
        if self._closed:
            return
        self._closed = True
        self.link_bus.failing = False
        for tk in self._tickers:
            with contextlib.suppress(Exception):
                tk.close()
        # Shutdown must go on whatever the bus says (a failed bus is why we may be here).
        with contextlib.suppress(Exception):
            self.drives.stop(t_ns)
        if self.sims is not None:
            # let the simulators see the stop frames before the bus closes
            with contextlib.suppress(Exception):
                self.sims.tick(t_ns)
                self.drives.poll(t_ns)
        for bus in (self.bus, self.sim_bus):
            if bus is not None:
                bus.shutdown()
        if self.can_log is not None:
            self.can_log.stop()
