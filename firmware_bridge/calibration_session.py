"""The guided calibration on the vehicle: the steps a rider is led through.

:class:`CalibrationSession` is pure (time is an argument): the program calls
:meth:`~CalibrationSession.after_intent` after each intent tick with the controller,
and the session moves through its steps (:class:`~firmware_bridge.can.prompt.CalStep`):

1. ``WAIT_DRIVES``: until the drives are up (WAIT_NEUTRAL or READY), then it puts the
   controller in CALIBRATING with the drives held IDLE
   (``begin_calibration(idle_drives=True)``); at most ``calibration_session.start_timeout_s``;
2. ``STAND_RELAXED``: ``settle_s`` to stand relaxed, hands off the bar;
3. ``NEUTRAL``: ``neutral_s`` of samples recorded (the neutral recording);
4. ``SWEEP``: ten segments of ``segment_s``, each asking for its posture (spin-CW,
   turn-right, forward, turn-left, spin-CCW, then back), recorded as the sweep;
5. ``COMPUTING``: the recordings are complete; the program runs Algorithm 1.

Every new ADC sample the controller reads in steps 3 and 4 is kept with its own
time. The session ends early (``FAILED``, with a :class:`~firmware_bridge.can.prompt.CalResult`
and a reason) when the controller faults (a sensor or link fault, a stop
requested), or when during the sweep no column presses by ``calibration.min_press_adc``
above the neutral mean for ``step_off_s`` (the rider stepped off). :attr:`prompt`
is what the rider is asked for now (the program sends it as a frame, logs it and
drives the optional LED).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from firmware_bridge.adc import AdcSample
from firmware_bridge.calibration import POSTURES
from firmware_bridge.can.prompt import NO_POSTURE, CalResult, CalStep, Prompt
from firmware_bridge.clock import NS_PER_S
from firmware_bridge.config import VehicleConfig
from firmware_bridge.intent import column_indices
from firmware_bridge.recording import Recording
from firmware_bridge.states import ControllerState as S

_UP = (S.WAIT_NEUTRAL, S.READY)


def posture_of_segment(k: int, segments: int) -> int:
    """The posture index (into ``POSTURES``) of sweep segment ``k`` (0-based)."""
    n = len(POSTURES)
    return k if k < n else segments - 1 - k


def prompt_text(p: Prompt) -> str:
    """What the rider is asked, in words (the log line and a display's text)."""
    if p.step is CalStep.SWEEP:
        return (f"sweep segment {p.segment}: hold {POSTURES[p.posture]} "
                f"({p.remaining_s:.1f} s)")
    return {CalStep.WAIT_DRIVES: "stand on the vehicle; the drives are starting",
            CalStep.STAND_RELAXED: "stand relaxed, hands off the bar",
            CalStep.NEUTRAL: f"stay relaxed: recording neutral ({p.remaining_s:.1f} s)",
            CalStep.COMPUTING: "done recording; computing the profile",
            CalStep.DONE: "calibration done: profile written",
            CalStep.FAILED: f"calibration failed ({p.result.name.lower()}): no profile "
                            "written"}.get(p.step, p.step.name)


@dataclass
class _Samples:
    t_ns: list[int] = field(default_factory=list)
    values: list[tuple[float, ...]] = field(default_factory=list)

    def recording(self, channels: tuple[str, ...]) -> Recording:
        return Recording(np.asarray(self.t_ns, dtype=np.float64) / NS_PER_S, channels,
                         np.asarray(self.values, dtype=np.float64).reshape(
                             len(self.values), len(channels)))


class CalibrationSession:
    """One guided calibration (see the module docstring).

    Args:
        vehicle: the vehicle file (``calibration``, ``calibration_session``).
        start_ns: when the session starts (run time, ns).
    """

    def __init__(self, vehicle: VehicleConfig, start_ns: int) -> None:
        self.vehicle = vehicle
        cs = vehicle.calibration_session
        self._settle_ns = round(cs.settle_s * NS_PER_S)
        self._neutral_ns = round(cs.neutral_s * NS_PER_S)
        self._segment_ns = round(cs.segment_s * NS_PER_S)
        self._step_off_ns = round(cs.step_off_s * NS_PER_S)
        self._timeout_ns = start_ns + round(cs.start_timeout_s * NS_PER_S)
        self._segments = vehicle.calibration.segments
        self._cols = [list(c) for c in column_indices(vehicle)]
        self.channels = tuple(vehicle.channels)
        self.step = CalStep.WAIT_DRIVES
        self.result = CalResult.OK
        self.reason = ""
        self._t0 = start_ns        # start of the current step
        self._last: AdcSample | None = None
        self.neutral = _Samples()
        self.sweep = _Samples()
        self._zero: np.ndarray | None = None
        self._pressing_ns = 0      # last time a column pressed during the sweep
        self.prompt = Prompt(CalStep.WAIT_DRIVES)

    @property
    def finished(self) -> bool:
        """The recordings are complete (COMPUTING) or the session failed."""
        return self.step in (CalStep.COMPUTING, CalStep.FAILED, CalStep.DONE)

    def fail(self, result: CalResult, reason: str, t_ns: int) -> None:
        """End the session without a profile (``reason``: why, for the rider and the log)."""
        if self.step in (CalStep.FAILED, CalStep.DONE):
            return
        self.step, self.result, self.reason = CalStep.FAILED, result, reason
        self._t0 = t_ns
        self.prompt = Prompt(CalStep.FAILED, result=result)

    def done(self, t_ns: int) -> None:
        """The profile was written."""
        self.step, self._t0 = CalStep.DONE, t_ns
        self.prompt = Prompt(CalStep.DONE)

    def after_intent(self, t_ns: int, c: object) -> Prompt:
        """Advance with controller ``c`` after its intent tick at ``t_ns``; the prompt now."""
        if self.finished:
            return self.prompt
        state = c.state  # type: ignore[attr-defined]
        if state in (S.FAULT, S.ESTOP):
            cause = c.fault_cause  # type: ignore[attr-defined]
            kind = getattr(cause, "kind", None)
            interrupted = kind is not None and kind.name == "STOP_REQUESTED"
            self.fail(CalResult.INTERRUPTED if interrupted else CalResult.FAULT,
                      f"{'interrupted' if interrupted else 'fault'}: {cause}", t_ns)
            return self.prompt
        if self.step is CalStep.WAIT_DRIVES:
            if state in _UP and c.begin_calibration(t_ns, idle_drives=True):  # type: ignore[attr-defined]
                self._enter(CalStep.STAND_RELAXED, t_ns)
            elif t_ns >= self._timeout_ns:
                self.fail(CalResult.START_TIMEOUT, f"the drives were not up within "
                          f"{self.vehicle.calibration_session.start_timeout_s:g} s "
                          "(calibration_session.start_timeout_s)", t_ns)
            return self.prompt
        self._collect(t_ns, c.sample)  # type: ignore[attr-defined]
        if self.finished:
            return self.prompt
        elapsed = t_ns - self._t0
        if self.step is CalStep.STAND_RELAXED and elapsed >= self._settle_ns:
            self._enter(CalStep.NEUTRAL, t_ns)
        elif self.step is CalStep.NEUTRAL and elapsed >= self._neutral_ns:
            self._zero = np.asarray(self.neutral.values, dtype=np.float64).mean(axis=0)
            self._pressing_ns = t_ns
            self._enter(CalStep.SWEEP, t_ns)
        elif self.step is CalStep.SWEEP and elapsed >= self._segments * self._segment_ns:
            self._enter(CalStep.COMPUTING, t_ns)
        self.prompt = self._prompt_now(t_ns)
        return self.prompt

    def _enter(self, step: CalStep, t_ns: int) -> None:
        self.step, self._t0 = step, t_ns
        self.prompt = self._prompt_now(t_ns)

    def _prompt_now(self, t_ns: int) -> Prompt:
        left = t_ns - self._t0
        if self.step is CalStep.SWEEP:
            k = min(self._segments - 1, left // self._segment_ns)
            rem = (k + 1) * self._segment_ns - left
            return Prompt(CalStep.SWEEP, int(k) + 1, posture_of_segment(int(k), self._segments),
                          rem / NS_PER_S)
        total = {CalStep.STAND_RELAXED: self._settle_ns,
                 CalStep.NEUTRAL: self._neutral_ns}.get(self.step, 0)
        return Prompt(self.step, 0, NO_POSTURE, max(0, total - left) / NS_PER_S)

    def _collect(self, t_ns: int, sample: AdcSample | None) -> None:
        if sample is None or sample is self._last:
            return
        self._last = sample
        if self.step is CalStep.NEUTRAL:
            self.neutral.t_ns.append(sample.t_ns)
            self.neutral.values.append(sample.values)
        elif self.step is CalStep.SWEEP:
            self.sweep.t_ns.append(sample.t_ns)
            self.sweep.values.append(sample.values)
            assert self._zero is not None
            above = np.asarray(sample.values) - self._zero
            press = self.vehicle.calibration.min_press_adc
            if any(float(above[idx].mean()) >= press for idx in self._cols):
                self._pressing_ns = t_ns
            elif t_ns - self._pressing_ns >= self._step_off_ns:
                self.fail(CalResult.STEPPED_OFF, f"no column pressed by {press:g} "
                          f"{self.vehicle.adc.units} above neutral for "
                          f"{self.vehicle.calibration_session.step_off_s:g} s during sweep "
                          "segment "
                          f"{min(self._segments, 1 + (t_ns - self._t0) // self._segment_ns)}: "
                          "the rider stepped off", t_ns)

    def recordings(self) -> tuple[Recording, Recording]:
        """(neutral, sweep) recordings of the samples read (ADC units, vehicle channels)."""
        return self.neutral.recording(self.channels), self.sweep.recording(self.channels)


__all__ = ["CalibrationSession", "posture_of_segment", "prompt_text"]
