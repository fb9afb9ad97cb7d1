"""When the intent step runs: when an ADC sample arrives (or, for comparison, at fixed ticks).

The vehicle file's ``intent.trigger`` chooses:

* ``sample`` (the default): :class:`IntentTrigger` runs
  :meth:`Controller.intent_step <firmware_bridge.controller.Controller.intent_step>` on
  each new sample, as an event task of the scheduler: at the sample's time when the
  source knows it ahead (a replay, a simulated rider: simulated time stays exact and
  deterministic), or as soon as the source's descriptor is readable (the injection
  socket, the ADS1256 scan thread's pipe). The motion task uses the newest reference
  at its next tick, so a sample waits at most one motion period for its command.
* ``fixed_rate``: :meth:`Controller.intent_task <firmware_bridge.controller.Controller.intent_task>`
  at ``intent.rate_hz`` ticks, reading the newest sample whenever it came (the former
  design: a sample also waits up to one intent period).

Rules of the sample-driven step (times in ns of run time; the trigger reads no clock):

1. **Rate.** A new sample (newer than the last one stepped on) is stepped on once at
   least ``1 / intent.max_rate_hz`` (the gap) has passed since the step before; one
   that comes sooner (a flood) waits until then, and the newest sample is used then.
   "Since the step before" is counted from that step's *anchor*: its sample's time,
   or the previous anchor + the gap if that is later (a step that waited). Keyed on
   sample times, not on when steps ran, a late delivery never delays the samples
   after it; anchors advance by at least the gap, so a flood runs at most at the rate.
2. **Stale stream.** With no new sample, the step runs at the first instant the last
   one counts as stale (its time + ``safety.stale_sample_s`` + 1 ns), where sensor
   health trips ``SENSOR_STALE``; while the stream stays missing it runs again every
   ``1 / intent.rate_hz`` (the controller leaves BOOT, a reset is asked for).
3. **First sample.** Before any sample, the first such instant is the end of the
   first-sample wait (power-up + ``safety.first_sample_timeout_s`` + 1 ns), where the
   controller calls the stream missing (``SENSOR_NO_SAMPLE``).

A source that can say neither when its samples come nor that one arrived
(:attr:`~firmware_bridge.adc.AdcSource.knows_sample_times`,
:attr:`~firmware_bridge.adc.AdcSource.arrival_fd`) is read at fixed ticks.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Literal

from firmware_bridge.clock import NS_PER_S
from firmware_bridge.safety.health import seconds_to_ns

if TYPE_CHECKING:
    from firmware_bridge.adc import AdcSample
    from firmware_bridge.controller import Controller
    from firmware_bridge.scheduler import Scheduler

#: the intent task's order among tasks due at one instant (before motion, 30)
INTENT_ORDER = 20


class IntentTrigger:
    """The sample-driven intent step of one controller (module docstring, rules 1-3).

    Args:
        controller: the controller (its ADC source, vehicle and power-up time).

    Attributes:
        steps: intent steps run on a new sample.
        limited: times the next sample came sooner than the rate allows (rule 1): it
            waited for its turn, or a newer one was used then.
        watchdog_steps: steps run with no new sample (rules 2 and 3).
    """

    def __init__(self, controller: Controller) -> None:
        v = controller.vehicle
        self.controller = controller
        self.adc = controller.adc
        self.gap_ns = NS_PER_S // v.intent.step_max_rate_hz
        self.poll_ns = NS_PER_S // v.intent.rate_hz
        self.stale_ns = seconds_to_ns(v.safety.stale_sample_s)
        self.first_by_ns = controller.first_sample_by_ns
        #: the sample time of the last sample stepped on (None: none yet)
        self.used_t_ns: int | None = None
        self._anchor_ns = 0       # the last step's anchor (rule 1)
        self._pending = False     # a new sample is waiting for the rate (rule 1)
        self.steps = self.limited = self.watchdog_steps = 0
        self._sample: AdcSample | None = None  # what the step at hand runs on
        #: one intent step at ``t_ns`` on the sample :meth:`task` read (a wrapper may
        #: replace it: :func:`add_intent_task`'s ``wrap``, run once per step)
        self.step: Callable[[int], None] = self._step

    def _step(self, t_ns: int) -> None:
        self.controller.intent_step(self._sample, t_ns)

    def _missing_from_ns(self) -> int:
        """The first instant the stream counts as stale or missing (rules 2, 3)."""
        used = self.used_t_ns
        return self.first_by_ns + 1 if used is None else used + self.stale_ns + 1

    def task(self, t_ns: int) -> None:
        """The scheduler's call at ``t_ns``: step on a new sample, if the rate allows;
        without one, step only once the stream counts as stale or missing."""
        sample = self.adc.read(t_ns)
        used = self.used_t_ns
        if sample is not None and (used is None or sample.t_ns > used):
            if used is None:
                self._anchor_ns = sample.t_ns
            elif t_ns < self._anchor_ns + self.gap_ns:
                if not self._pending:
                    self.limited += 1
                self._pending = True
                return
            else:
                self._anchor_ns = max(sample.t_ns, self._anchor_ns + self.gap_ns)
            self._pending = False
            self.used_t_ns = sample.t_ns
            self.steps += 1
            self._sample = sample
            self.step(t_ns)
            return
        if t_ns >= self._missing_from_ns():
            self.watchdog_steps += 1
            self._sample = sample
            self.step(t_ns)

    def next_ns(self, after_ns: int) -> int:
        """The task's next deadline strictly after ``after_ns``: the source's next known
        sample (not before the rate allows), a waiting sample's turn, or the stale /
        missing instant, whichever comes first."""
        earliest = None if self.used_t_ns is None else self._anchor_ns + self.gap_ns
        due = self._missing_from_ns()
        if due <= after_ns:  # already missing: look again every sample period
            due = after_ns + self.poll_ns
        nxt = self.adc.next_sample_ns(after_ns)
        if nxt is not None:
            if earliest is not None and nxt < earliest:
                self.limited += 1
                nxt = earliest
            due = min(due, nxt)
        if self._pending and earliest is not None:
            due = min(due, earliest)
        return max(due, after_ns + 1)

    def figures(self) -> dict[str, int]:
        """The counters (see the class docstring)."""
        return {"steps": self.steps, "limited": self.limited,
                "watchdog_steps": self.watchdog_steps}


def add_intent_task(sched: Scheduler, controller: Controller, *, phase_ns: int = 0,
                    order: int = INTENT_ORDER,
                    wrap: Callable[[Callable[[int], None]], Callable[[int], None]] | None = None,
                    ) -> IntentTrigger | None:
    """Put ``controller``'s intent step on ``sched`` as its vehicle file says (module
    docstring), named ``intent``: sample-driven (returns its :class:`IntentTrigger`) or
    at fixed ``intent.rate_hz`` ticks from ``phase_ns`` (returns None: the vehicle asks
    for ``fixed_rate``, or the source cannot say when its samples come). ``wrap``, if
    given, gets the task's function (``fn(t_ns)``: the trigger's call, or
    :meth:`Controller.intent_task`) and returns the one to schedule (the program's
    flight recorder and job hooks: the task, then their own work)."""
    v, adc = controller.vehicle, controller.adc
    if intent_mode(controller) == "fixed_rate":
        fn = controller.intent_task if wrap is None else wrap(controller.intent_task)
        sched.add_task("intent", v.intent.rate_hz, fn, phase_ns=phase_ns, order=order)
        return None
    trigger = IntentTrigger(controller)
    if wrap is not None:
        trigger.step = wrap(trigger.step)
    sched.add_event_task("intent", trigger.task, trigger.next_ns, rate_hz=v.intent.rate_hz,
                         fd=adc.arrival_fd, order=order)
    return trigger


def intent_mode(controller: Controller) -> Literal["sample", "fixed_rate"]:
    """How :func:`add_intent_task` runs ``controller``'s intent step."""
    adc = controller.adc
    if controller.vehicle.intent.trigger == "fixed_rate" or not (
            adc.knows_sample_times or adc.arrival_fd is not None):
        return "fixed_rate"
    return "sample"


__all__ = ["INTENT_ORDER", "IntentTrigger", "add_intent_task", "intent_mode"]
