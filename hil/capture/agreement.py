"""A run against its own capture: does ``hil check-log`` give the run's verdicts?

A run writes its CAN log (in process, process mode, the bench); checking that log
with the run's scenario (:func:`check_own_capture`, ``hil check-log --scenario``) must
give the run's verdict for every check both can judge. :func:`compare_verdicts` says,
check by check, which agree, which disagree, and which the capture cannot judge and
why. What a capture can never judge (:data:`NOT_FROM_A_CAPTURE`) is named by the
check's family: it rests on something the bus does not carry.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from firmware_bridge.config import load_profile, nominal_profile_path
from hil.capture.check import prepare_check, run_check, scenario_vehicle
from hil.capture.decode import capture_unsupported
from hil.capture.status_frames import default_decoder
from hil.record.results import CheckResult
from hil.scenario.schema import Scenario

#: check name (or the family before its first dot) -> why a capture cannot judge it
NOT_FROM_A_CAPTURE: dict[str, str] = {
    "golden": "the golden reference is compared with the run's own command stream in "
              "memory (full precision, in simulated time), not with frames on the wire",
    "cycle.jitter": "the motion loop's start jitter comes from the controller's own "
                    "scheduler (in process) or from the receive times with the program's "
                    "log (process mode); a capture holds neither",
    "course": "the course checks judge the plant's pose and the course's gates, which the "
              "bus does not carry",
    "dut": "the program's start, kill and exit are what the bench saw of its process, not "
           "frames on the bus",
    "stop.distance": "the stopping distance is the plant's travel in the run; a capture "
                     "rebuilds motion from the drives' reported velocities, which a silent "
                     "or faulted drive stops reporting",
    "bench": "the bench's own records (drive start-up, the stop's confirmation, the loop's "
             "statistics, the link counters) are not frames on the bus",
}


#: fault kind -> why a run that injects it cannot be judged from its capture
FAULTS_OFF_THE_BUS: dict[str, str] = {
    "can_send_failure": "the injected send failure keeps the controller's frames (commands "
                        "and status) off the bus while it lasts: the run judges ticks the "
                        "capture never saw",
    "rogue_sender": "the rogue's frames on the drives' command ids (or the controller's "
                    "status id) are on the bus too: a capture cannot tell them from the "
                    "controller's own",
}


@dataclass(frozen=True)
class Agreement:
    """A run's verdicts against its capture's, check by check.

    ``agree``: checks both judged with the same verdict; ``disagree``: (check, the
    run's verdict, the capture's); ``cannot_judge``: check -> why the capture could
    not judge it; ``run_not_judged``: checks the run itself could not judge
    (``not_run``), so there is nothing to compare.
    """

    name: str
    agree: tuple[str, ...] = ()
    disagree: tuple[tuple[str, str, str], ...] = ()
    cannot_judge: Mapping[str, str] = field(default_factory=dict)
    run_not_judged: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        """No check the two both judged came out differently."""
        return not self.disagree

    def summary(self) -> str:
        """One line: counts, and the disagreements by name."""
        text = (f"{self.name}: {len(self.agree)} agree, {len(self.disagree)} disagree, "
                f"{len(self.cannot_judge)} not judgeable from the capture")
        if self.disagree:
            text += "; " + ", ".join(f"{n} (run {a}, capture {b})" for n, a, b in self.disagree)
        return text


def _why_not(name: str) -> str | None:
    for key in (name, name.split(".", 1)[0]):
        if key in NOT_FROM_A_CAPTURE:
            return NOT_FROM_A_CAPTURE[key]
    return None


def compare_verdicts(name: str, run: Iterable[CheckResult],
                     capture: Iterable[CheckResult]) -> Agreement:
    """Check by check: the run's verdicts against the capture's (both ``pass``/``fail``:
    they must be equal; the capture's ``not_run``, a check it lacks, or one a capture
    cannot judge (:data:`NOT_FROM_A_CAPTURE`, whatever check-log made of it): why)."""
    got = {c.name: c for c in capture}
    agree: list[str] = []
    disagree: list[tuple[str, str, str]] = []
    cannot: dict[str, str] = {}
    not_judged: list[str] = []
    for c in run:
        if c.verdict == "not_run":
            not_judged.append(c.name)
            continue
        other = got.get(c.name)
        if other is None or other.verdict == "not_run" or c.name in NOT_FROM_A_CAPTURE:
            why = _why_not(c.name)
            if why is None:
                why = (other.detail if other is not None
                       else "check-log does not run this check")
            cannot[c.name] = why
        elif other.verdict == c.verdict:
            agree.append(c.name)
        else:
            disagree.append((c.name, c.verdict, other.verdict))
    return Agreement(name, tuple(agree), tuple(disagree), cannot, tuple(not_judged))


def check_own_capture(scn: Scenario, run_checks: Sequence[CheckResult], capture: Path, *,
                      time_tolerance_s: float = 0.0, out_dir: Path | None = None,
                      name: str | None = None, wall_clock: bool = False) -> Agreement:
    """``hil check-log --scenario`` on a run's own CAN log, compared with the run's checks.

    ``time_tolerance_s``: the run's (0 for a log of the controller's own tick times: in
    process and the in-process bench; ``observation.delivery_tolerance_s`` for a log of
    receive times: process mode); ``out_dir``: where check-log's ``signals.csv`` goes
    (None: nothing is written); ``wall_clock``: the log is of a wall-clock loop's own
    tick times (``hil bench``: a skipped tick is lateness, not a tick without frames).

    Raises:
        ConfigError: the capture cannot be read or decoded.
    """
    vehicle = scenario_vehicle(scn)
    run_name = name or scn.name or scn.resolved.file.stem
    why = capture_unsupported(vehicle) or next(
        (f"faults: {f.kind}: {FAULTS_OFF_THE_BUS[f.kind]}" for f in scn.faults
         if f.kind in FAULTS_OFF_THE_BUS), None)
    if why is not None:   # the log cannot be decoded, or misses what the run judged
        return Agreement(run_name, cannot_judge={c.name: why for c in run_checks
                                                 if c.verdict != "not_run"},
                         run_not_judged=tuple(c.name for c in run_checks
                                              if c.verdict == "not_run"))
    # the profile only names the rider in the outputs: no check reads it
    profile = load_profile(nominal_profile_path(scn.resolved.vehicle_path), vehicle)
    prep = prepare_check(capture, vehicle, profile, status=default_decoder(), scenario=scn,
                         time_tolerance_s=time_tolerance_s, wall_clock=wall_clock)
    res = run_check(prep, out_dir, trace=False)
    return compare_verdicts(run_name, run_checks, res.checks)


__all__ = ["FAULTS_OFF_THE_BUS", "NOT_FROM_A_CAPTURE", "Agreement", "check_own_capture", "compare_verdicts"]
