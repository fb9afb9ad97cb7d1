"""The vehicle program's run loop: the controller on the wall clock.

:class:`Program` wires the parts the way the vehicle runs them: the ADC source
(``ads1256`` or ``inject``), the python-can bus, the drive protocol, the status
frame publisher and the :class:`~firmware_bridge.controller.Controller`, on one
:class:`~firmware_bridge.scheduler.Scheduler` with a
:class:`~firmware_bridge.clock.WallClock`. The controller's own start sequence
and safety chain run unchanged (drives start-up in BOOT, WAIT_NEUTRAL and the
start interlock, the latched faults and the controlled stop).

A supervisor task after each motion tick:

* SIGINT/SIGTERM (:class:`~firmware_bridge.rt.StopRequest`): trips the controller
  with ``stop requested (SIGTERM)`` (kind STOP_REQUESTED): the command ramps to
  zero at the emergency decelerations, then zero velocity and IDLE go to both
  drives; then the loop ends, exit 0;
* a drive start-up failure (a drive that did not come up, or one that refused its
  configuration: an SDO abort, another mode of operation, another identity): once the
  controlled stop has sent zero + IDLE, the loop ends, exit 1 (the log names the drive
  and the cause);
* logs one line per start-up step (heartbeat of each drive first seen), per
  start interlock refusal (rider not neutral while WAIT_NEUTRAL, once per episode)
  and, when the drives are up before any ADC sample came, one line while it waits
  for the first (up to ``safety.first_sample_timeout_s`` from power-up; after it
  the stream is missing: ``SENSOR_NO_SAMPLE``).

The intent step runs on each ADC sample as it arrives (the loop waits for "the next
motion deadline or a sample, whichever first"; :mod:`firmware_bridge.intent_trigger`),
or at fixed intent ticks with ``intent.trigger: fixed_rate``.

Memory: nothing grows per tick (scheduler statistics are fixed rings, the
controller's transition history a bounded ring, the log goes to the handler).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import can

from firmware_bridge.adc import AdcSource
from firmware_bridge.can import make_drive_protocol
from firmware_bridge.can.adc_debug import AdcDebugPublisher, adc_debug_period_ticks
from firmware_bridge.can.bus import open_bus
from firmware_bridge.can.peers import listen_for_peers
from firmware_bridge.can.protocol import DriveProtocol, DriveSide
from firmware_bridge.can.status import (
    STATUS_FRAME_ID,
    StatusPublisher,
    status_event_gap_ticks,
    status_period_ticks,
)
from firmware_bridge.clock import NS_PER_S, WallClock
from firmware_bridge.config import CanConfig, RiderProfile, VehicleConfig
from firmware_bridge.controller import Controller, Transition
from firmware_bridge.errors import CanLinkError
from firmware_bridge.faults import FaultCause, FaultKind
from firmware_bridge.intent_trigger import IntentTrigger, add_intent_task, intent_mode
from firmware_bridge.recorder import FlightRecorder, open_recorder
from firmware_bridge.rt import (
    SlackGc,
    StopRequest,
    apply_realtime,
    describe_realtime,
    gc_paused,
    lock_memory,
    threads_realtime,
)
from firmware_bridge.scheduler import Scheduler
from firmware_bridge.states import ControllerState as S

log = logging.getLogger("qolo.controller")

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130
#: another controller is on the bus at start-up: refused (one per bus)
EXIT_BUS_TAKEN = 3
#: generation-0 collections are tried this often, and only with this much slack
GC_PERIOD_HZ = 10
GC_MIN_SLACK_NS = 500_000


class ProgramHooks(Protocol):
    """A job the program runs inside its loop (``qolo-controller calibrate``)."""

    @property
    def finished(self) -> bool:
        """True once the job is over: the program stops (drives zero and IDLE first)."""

    @property
    def reason(self) -> str:
        """Why the program stops (the log's last line)."""

    def attach(self, c: Controller, bus: Any, recorder: FlightRecorder | None,
               intent: Callable[[int], None]) -> Callable[[int], None]:
        """The intent task the program runs (``intent`` then the job's own step)."""


@dataclass
class ProgramOptions:
    """One start of the program (the validated command line and files)."""

    vehicle: VehicleConfig
    profile: RiderProfile
    profile_path: str
    can_cfg: CanConfig
    rt_priority: int | None = None
    cpu: int | None = None
    extra: dict[str, Any] = field(default_factory=dict)
    #: the files as read, for the flight recorder's attachments ("" : not recorded)
    vehicle_text: str = ""
    profile_text: str = ""
    #: the flight recorder: off with False; its folder (None: recorder.directory)
    record: bool = True
    record_dir: str | None = None


def _tee(*fns: Callable[[can.Message], None]) -> Callable[[can.Message], None]:
    """One callback calling each of ``fns``."""
    def call(msg: can.Message) -> None:
        for f in fns:
            f(msg)
    return call


def _fields(**kw: Any) -> dict[str, Any]:
    return {"fields": kw}


class Program:
    """The controller as the vehicle's program.

    Args:
        opts: vehicle, profile, bus and real-time requests.
        adc: the opened ADC source; its sample times are on this program's run
            clock (:attr:`clock`; ``inject`` maps CLOCK_MONOTONIC onto it). The
            caller closes it; the summary line at the end carries its figures.
        clock: the wall clock (already started: run time 0 is its origin).
    """

    def __init__(self, opts: ProgramOptions, adc: AdcSource, clock: WallClock, *,
                 hooks: ProgramHooks | None = None) -> None:
        self.opts = opts
        #: a job run inside the loop (the guided calibration), or None
        self.hooks = hooks
        self.adc = adc
        self.clock = clock
        self.stop = StopRequest()
        self.exit_code = EXIT_OK
        self.end_reason = ""
        self._stopping = False
        self._refusing = False
        self._waiting_logged = False
        self._hb_seen = {s: False for s in DriveSide}
        self.controller: Controller | None = None
        self.intent_trigger: IntentTrigger | None = None
        self.recorder: FlightRecorder | None = None

    # -- logging of the controller's life -----------------------------------------------
    def _on_transition(self, tr: Transition) -> None:
        if self.recorder is not None:
            self.recorder.on_transition(tr)
        log.info("state %s -> %s: %s", tr.src.name, tr.dst.name, tr.reason,
                 extra=_fields(event="transition", t_s=tr.t_ns / NS_PER_S, src=tr.src.name,
                               dst=tr.dst.name, cause=tr.reason))
        if tr.fault is not None:
            kind = tr.fault.kind
            # a requested stop (SIGINT/SIGTERM) latches like a fault but is no error
            level = logging.INFO if kind is FaultKind.STOP_REQUESTED else logging.ERROR
            log.log(level, "fault %s (code %d): %s", kind.name, int(kind), tr.fault,
                    extra=_fields(event="fault", t_s=tr.t_ns / NS_PER_S, kind=kind.name,
                                  code=int(kind), cause=tr.fault.as_dict()))

    def _supervise(self, t_ns: int) -> None:
        c = self.controller
        assert c is not None
        if c.state == S.BOOT:
            for side in DriveSide:
                fb = c.drives.feedback(side)
                if not self._hb_seen[side] and fb.heartbeat_t_ns is not None:
                    self._hb_seen[side] = True
                    log.info("start-up: drive %s (node %d) heartbeat seen", side.value,
                             fb.node_id, extra=_fields(event="startup", drive=side.value,
                                                       node=fb.node_id, step="heartbeat"))
        elif c.state == S.WAIT_NEUTRAL and c.sample is None:
            if not self._waiting_logged:
                self._waiting_logged = True
                wait_s = self.opts.vehicle.safety.first_sample_timeout_s
                log.info("start-up: drives up, waiting for the first ADC sample (at most %g s "
                         "from power-up: safety.first_sample_timeout_s)", wait_s,
                         extra=_fields(event="startup", step="first_sample_wait",
                                       timeout_s=wait_s))
        elif c.state == S.WAIT_NEUTRAL:
            if not c.neutral and not self._refusing:
                self._refusing = True
                p = c.intent.pressure
                log.warning("start interlock: rider not neutral (P %.0f >= p_neutral %.0f): "
                            "not starting", p, self.opts.vehicle.intent.p_neutral,
                            extra=_fields(event="interlock_refusal", pressure=p))
            elif c.neutral:
                self._refusing = False
        hooks = self.hooks
        if hooks is not None and hooks.finished and not self._stopping:
            self._stopping = True
            self.end_reason = hooks.reason
            if not c.drives_idle:
                c.trip(FaultCause(FaultKind.STOP_REQUESTED, detail=hooks.reason), t_ns)
        if self.stop.name is not None and not self._stopping:
            self._stopping = True
            self.end_reason = f"stop requested ({self.stop.name})"
            log.info("%s: controlled stop, then zero velocity and IDLE", self.end_reason,
                     extra=_fields(event="stop_requested", signal=self.stop.name))
            c.trip(FaultCause(FaultKind.STOP_REQUESTED, detail=f"signal {self.stop.name}"), t_ns)
        if c.startup_failed and not self._stopping:   # any start-up failure: exit 1
            self._stopping = True
            self.exit_code = EXIT_FAILED
            self.end_reason = str(c.fault_cause)
        if self._stopping and c.drives_idle:
            self.scheduler.stop()

    # -- the run ------------------------------------------------------------------------------
    def run(self) -> int:
        """Run until stopped (signal) or a drive does not come up.

        Returns:
            the exit code: 0 stopped on request, 1 a drive did not come up.

        Raises:
            CanLinkError: the bus cannot be opened.
            ConfigError: a bus option the interface does not take.
        """
        v, opts = self.opts.vehicle, self.opts
        rt = apply_realtime(opts.rt_priority, opts.cpu)
        if opts.rt_priority is not None and rt["sched_fifo"].startswith("priority"):
            # threads started before (the ADC's scan thread): just below the loop
            rt["threads"] = threads_realtime(max(opts.rt_priority - 1, 1))
        rt["mlockall"] = lock_memory()
        log.info("real time: %s", describe_realtime(rt),
                 extra=_fields(event="startup", step="realtime", **rt))
        bus = open_bus(opts.can_cfg)
        log.info("start-up: CAN bus %s:%s open", opts.can_cfg.interface, opts.can_cfg.channel,
                 extra=_fields(event="startup", step="bus", interface=opts.can_cfg.interface,
                               channel=str(opts.can_cfg.channel)))
        self.scheduler = sched = Scheduler(self.clock)
        rec = self.recorder = self._open_recorder()
        try:
            drives = make_drive_protocol(v, bus, log=None if rec is None else rec.on_frame)
            drives.watch_id(STATUS_FRAME_ID, FaultKind.CAN_SECOND_CONTROLLER)
            peer = listen_for_peers(bus, drives.own_ids(), v.status.peer_listen_ns,
                                    self.clock.now_ns)
            if peer is not None:
                self.end_reason = (f"another controller on the bus: {peer.cause()}")
                log.error("start-up: another controller on the bus (id 0x%03X heard within "
                          "%.3f s): refusing to start", peer.arbitration_id,
                          v.status.peer_listen_ns / 1e9,
                          extra=_fields(event="exit", code=EXIT_BUS_TAKEN,
                                        reason=self.end_reason))
                return EXIT_BUS_TAKEN
            tx = drives.note_sent if rec is None else _tee(rec.on_tx, drives.note_sent)
            debug_ticks = adc_debug_period_ticks(v)
            status = StatusPublisher(bus, status_period_ticks(v), log=tx,
                                     event_gap_ticks=status_event_gap_ticks(v),
                                     adc_debug=None if debug_ticks is None else
                                     AdcDebugPublisher(bus, debug_ticks, log=tx))
            now = self.clock.now_ns()
            c = self.controller = Controller(v, opts.profile, self.adc, drives, start_ns=now,
                                             on_transition=self._on_transition, status=status)
            supervise = self._supervise
            hooks = self.hooks

            def wrap_intent(task: Callable[[int], None]) -> Callable[[int], None]:
                """The intent task (on each sample, or at fixed ticks), then its record
                and the job's own step."""
                intent = task if rec is None else rec.tap_intent(c, task)
                return intent if hooks is None else hooks.attach(c, bus, rec, intent)
            motion = c.motion_task if rec is None else rec.tap_motion(c)

            def motion_then_supervise(t_ns: int) -> None:
                motion(t_ns)
                supervise(t_ns)

            self.intent_trigger = add_intent_task(sched, c, phase_ns=now, order=20,
                                                  wrap=wrap_intent)
            sched.add_task("motion", v.motion.rate_hz, motion_then_supervise, order=30,
                           phase_ns=now)
            slack = SlackGc(self.clock, (v.motion.rate_hz, v.intent.rate_hz), GC_MIN_SLACK_NS)
            sched.add_task("gc", GC_PERIOD_HZ, slack.task, order=99, phase_ns=now)
            mode = intent_mode(c)
            log.info("start-up: drives starting (%s, nodes %d/%d), profile %s (rider %s); "
                     "intent %s", v.drive.protocol, v.drive.node_ids.left,
                     v.drive.node_ids.right, opts.profile_path, opts.profile.rider,
                     "on each sample" if mode == "sample" else f"at {v.intent.rate_hz} Hz",
                     extra=_fields(event="startup", step="drives", profile=opts.profile_path,
                                   intent=mode))
            try:
                with self.stop.installed(), gc_paused():
                    sched.run()
            except KeyboardInterrupt:  # a second signal: stop at once, zero + IDLE first
                try:
                    drives.stop(self.clock.now_ns())
                except CanLinkError:
                    pass
                log.warning("second stop signal: stopped at once (zero velocity and IDLE sent)",
                            extra=_fields(event="exit", code=EXIT_INTERRUPTED))
                raise
            status.send_now(c, self.clock.now_ns())  # the final state, for any listener
            self._report(status, drives, slack)
        finally:
            bus.shutdown()
            if rec is not None:
                rec.close()
                log.info("recorder: %s", rec.figures(), extra=_fields(
                    event="summary", recorder=rec.figures()))
        if self.exit_code == EXIT_FAILED:
            log.error("drive start-up failed: %s", self.end_reason,
                      extra=_fields(event="exit", code=EXIT_FAILED, reason=self.end_reason))
        else:
            log.info("stopped: %s; drives sent zero velocity and IDLE", self.end_reason,
                     extra=_fields(event="exit", code=self.exit_code, reason=self.end_reason))
        return self.exit_code

    def _open_recorder(self) -> FlightRecorder | None:
        """The flight recorder of this run (None: off by option or vehicle file)."""
        o = self.opts
        if not o.record:
            return None
        folder = Path(o.record_dir) if o.record_dir is not None else None
        return open_recorder(o.vehicle, o.vehicle_text, o.profile_text, o.profile.rider,
                             run_now_ns=self.clock.now_ns(), folder=folder,
                             extra={"profile_path": o.profile_path})

    def _report(self, status: StatusPublisher, drives: DriveProtocol, slack: SlackGc) -> None:
        st = self.scheduler.stats()
        m, i = st["motion"], st["intent"]
        trig = self.intent_trigger
        intent = {"mode": "fixed_rate" if trig is None else "sample", "calls": i.calls,
                  **({} if trig is None else trig.figures())}
        log.info("loop: motion %d ticks, jitter p99 %.0f us, %d overruns; intent %d steps; "
                 "status frames %d (%d failed); link %s", m.calls, m.jitter_p99_ns / 1e3,
                 m.overruns, i.calls, status.tx_frames, status.tx_errors,
                 drives.counters.as_dict(),
                 extra=_fields(event="summary", motion_calls=m.calls,
                               motion_jitter_p99_ns=m.jitter_p99_ns, overruns=m.overruns,
                               intent=intent, status_frames=status.tx_frames,
                               gc=slack.figures(), link=drives.counters.as_dict(),
                               adc=dict(self.adc.figures())))


__all__ = ["EXIT_BAD_INPUT", "EXIT_BUS_TAKEN", "EXIT_FAILED", "EXIT_INTERRUPTED", "EXIT_OK", "Program",
           "ProgramHooks", "ProgramOptions"]
