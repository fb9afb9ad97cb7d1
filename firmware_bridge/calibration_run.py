"""``qolo-controller calibrate``: the guided calibration as a job of the vehicle program.

:class:`CalibrationRun` is the program's :class:`~firmware_bridge.program.ProgramHooks`:
after each intent tick it advances the :class:`~firmware_bridge.calibration_session.CalibrationSession`
and tells the rider what to do: a log line per new step, the ``Qolo_Prompt`` frame on
the bus (on each change and every ``status.period_ns``), a note on the flight
recording, and the optional LED or buzzer. When the recordings are complete, the
program stops (the drives are already zero and IDLE) and :meth:`CalibrationRun.finish`
writes the neutral and sweep recordings beside the profile, runs Algorithm 1 and its
validation (:func:`firmware_bridge.calibration.calibrate`, as ``hil calibrate`` does,
on the recordings as written) and writes the profile atomically only when it is
valid. Otherwise the previous profile and its recordings stay untouched; the rejected
recordings are kept as ``<out>.rejected.neutral.csv`` / ``.sweep.csv``.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import logging
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import can

from firmware_bridge.calibration import calibrate, write_profile
from firmware_bridge.calibration_session import CalibrationSession, prompt_text
from firmware_bridge.can.prompt import CalResult, CalStep, Prompt, build_prompt_frame
from firmware_bridge.config import RiderProfile, VehicleConfig
from firmware_bridge.errors import CalibrationError
from firmware_bridge.prompt_gpio import PromptLight
from firmware_bridge.recorder import FlightRecorder
from firmware_bridge.recording import Recording, read_recording_csv, write_recording_csv

log = logging.getLogger("qolo.controller")


def recording_paths(out: Path, rejected: bool = False) -> tuple[Path, Path]:
    """Where the neutral and sweep recordings of profile ``out`` go."""
    stem = out.with_suffix("").name + (".rejected" if rejected else "")
    return out.with_name(f"{stem}.neutral.csv"), out.with_name(f"{stem}.sweep.csv")


def _write_atomic(rec: Recording, path: Path) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        write_recording_csv(rec, tmp)
        with tmp.open("rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


class CalibrationRun:
    """The guided calibration inside the program (see the module docstring).

    Args:
        vehicle, vehicle_name: the vehicle file and how it was named (for the profile's
            provenance, as ``hil calibrate --vehicle``).
        out: the profile to write; rider: its rider's name.
        light: the prompt LED/buzzer, or None.
        status_every: intent ticks between two periodic prompt frames.
    """

    def __init__(self, vehicle: VehicleConfig, vehicle_name: str, out: Path, rider: str, *,
                 light: PromptLight | None = None, status_every: int = 3) -> None:
        self.vehicle, self.vehicle_name = vehicle, vehicle_name
        self.out, self.rider = out, rider
        self.light = light
        self.every = max(1, status_every)
        self.session: CalibrationSession | None = None
        self._bus: Any = None
        self._c: Any = None
        self._rec: FlightRecorder | None = None
        self._last: Prompt | None = None
        self._n = 0
        self.tx_errors = 0
        self.profile: RiderProfile | None = None

    # -- ProgramHooks ----------------------------------------------------------------------
    @property
    def finished(self) -> bool:
        return self.session is not None and self.session.finished

    @property
    def reason(self) -> str:
        s = self.session
        if s is None or s.step is CalStep.COMPUTING:
            return "calibration recorded"
        return f"calibration failed: {s.reason}"

    def attach(self, c: Any, bus: Any, recorder: FlightRecorder | None,
               intent: Callable[[int], None]) -> Callable[[int], None]:
        self._bus, self._rec, self._c = bus, recorder, c
        after = self.after_intent

        def task(t_ns: int) -> None:
            intent(t_ns)
            after(t_ns, c)
        return task

    # -- each intent tick --------------------------------------------------------------------
    def after_intent(self, t_ns: int, c: Any) -> None:
        """Advance the session; announce the prompt (log, frame, recording, light)."""
        if self.session is None:
            self.session = CalibrationSession(self.vehicle, t_ns)
        p = self.session.after_intent(t_ns, c)
        self.announce(t_ns, p)

    def announce(self, t_ns: int, p: Prompt) -> None:
        """Tell the rider ``p``: a log line on a new step or segment, the frame on a change
        and every ``status_every`` ticks, the light."""
        last = self._last
        new = last is None or (last.step, last.segment) != (p.step, p.segment)
        if new:
            text = prompt_text(p)
            if p.step is CalStep.FAILED and self.session is not None:
                text += f": {self.session.reason}"
            log.log(logging.WARNING if p.step is CalStep.FAILED else logging.INFO,
                    "calibration: %s", text, extra={"fields": {
                        "event": "calibration", "step": p.step.name, "segment": p.segment,
                        "posture": p.posture, "result": p.result.name}})
            if self._rec is not None:
                self._rec.note(t_ns, f"calibration: {text}")
        self._n += 1
        if new or self._n % self.every == 0 or p != last:
            self._send(p, t_ns)
        self._last = p
        if self.light is not None:
            self.light.update(t_ns, p)

    def _send(self, p: Prompt, t_ns: int) -> None:
        if self._bus is None:
            return
        frame = build_prompt_frame(p, t_ns)
        try:
            self._bus.send(frame)
        except (can.CanError, OSError):
            self.tx_errors += 1
            return
        if self._rec is not None:
            self._rec.on_tx(frame)

    # -- after the loop -----------------------------------------------------------------------
    def finish(self, t_ns: int) -> tuple[bool, str]:
        """Write the recordings and, if valid, the profile; (written, what happened).

        Never raises for the calibration or the disk: a refusal is the message.
        """
        s = self.session
        if s is None:
            return False, "calibration failed: the session never started; no profile written"
        if not s.finished and self._c is not None:  # the loop ended first (a stop signal)
            s.after_intent(t_ns, self._c)
        if s.step is not CalStep.COMPUTING:
            self.announce(t_ns, s.prompt)
            return False, f"calibration failed: {s.reason}; no profile written"
        self.announce(t_ns, s.prompt)
        neutral, sweep = s.recordings()
        try:
            ok, text = self._calibrate(neutral, sweep)
        except OSError as err:
            s.fail(CalResult.WRITE_FAILED, f"cannot write beside {self.out}: {err}", t_ns)
            ok, text = False, f"calibration failed: {s.reason}; no profile written"
        if ok:
            s.done(t_ns)
        elif s.step is not CalStep.FAILED:
            s.fail(CalResult.INVALID, text, t_ns)
        self.announce(t_ns, s.prompt)
        if self.light is not None:
            self.light.close()
        return ok, text

    def _calibrate(self, neutral: Recording, sweep: Recording) -> tuple[bool, str]:
        good = recording_paths(self.out)
        bad = recording_paths(self.out, rejected=True)
        tmp = tuple(p.with_name(f".{p.name}.new") for p in good)
        for rec, path in zip((neutral, sweep), tmp, strict=True):
            _write_atomic(rec, path)
        try:
            # Algorithm 1 on the recordings as written and read back (hil calibrate's path)
            n_back = read_recording_csv(tmp[0], self.vehicle)
            s_back = read_recording_csv(tmp[1], self.vehicle)
            created = dt.datetime.now(dt.UTC).replace(microsecond=0).isoformat().replace(
                "+00:00", "Z")
            sources = {"neutral": str(good[0]), "neutral_sha256": _sha256(tmp[0]),
                       "sweep": str(good[1]), "sweep_sha256": _sha256(tmp[1]),
                       "vehicle": self.vehicle_name, "session": "qolo-controller calibrate"}
            profile = calibrate(self.vehicle, n_back, s_back, rider=self.rider,
                                created=created, sources=sources)
        except CalibrationError as err:
            for t, b in zip(tmp, bad, strict=True):
                os.replace(t, b)
            return False, (f"calibration invalid: {err}; the previous profile is untouched, "
                           f"the recordings kept as {bad[0].name}, {bad[1].name}")
        try:
            write_profile(profile, self.out)  # atomic: the previous one stays on a failure
        except BaseException:
            for t in tmp:
                t.unlink(missing_ok=True)
            raise
        for t, g in zip(tmp, good, strict=True):
            os.replace(t, g)
        self.profile = profile
        return True, (f"calibrated rider {self.rider!r} -> {self.out} (recordings "
                      f"{good[0].name}, {good[1].name}); beta "
                      f"[{', '.join(f'{b:+.3f}' for b in profile.beta)}]")


__all__ = ["CalibrationRun", "recording_paths"]
