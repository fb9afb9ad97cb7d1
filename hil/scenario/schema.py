"""The scenario format (YAML) as pydantic models: :class:`Scenario` and its parts.

A scenario says what the bench feeds the controller (``input`` segments or a
``replay`` CSV, ``thumbs`` presses, ``faults``: :mod:`hil.scenario.faults`) and
what it must see (``expect``: :mod:`hil.scenario.expect`). Every model forbids
unknown keys. Reading a file, and everything that needs the vehicle, is
:func:`hil.scenario.load.load_scenario`. Times are seconds of run time, pressures
fractions of the profile's ``p_max``, thumb presses fractions of a full press, raw
channel values ADC units.

Posture pressures when a segment gives none (:data:`POSTURE_PRESSURE`,
fraction of P_max): neutral 0.0, forward 0.6, turn_left / turn_right 0.5,
spin_left / spin_right 0.5. The posture's COP comes from the profile's β
points (:func:`hil.riders.contact.posture_cop`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, PrivateAttr, StrictInt, model_validator

from firmware_bridge.bounds import MAX_CHECKS, MAX_ENTRIES, MAX_SEED, Duration
from firmware_bridge.config import RiderProfile, VehicleConfig
from firmware_bridge.recording import Recording
from hil.riders.contact import RiderSpec
from hil.riders.control import ControlParams
from hil.scenario.expect import Expectation
from hil.scenario.faults import (
    SENSOR_FAULTS,
    Fault,
    SensorNan,
    SensorOutOfRange,
    SensorStale,
    SensorStuck,
)
from hil.scenario.fields import FiniteFloat, Fraction, Name, NonNegFloat, PosFloat, Strict
from hil.scenario.negative import check_name
from hil.sim.course import Course
from hil.sim.odrive import SimDriveParams

Posture = Literal["neutral", "forward", "turn_left", "turn_right", "spin_left", "spin_right"]

#: default pressure of a posture segment that gives none, fraction of P_max
POSTURE_PRESSURE: dict[str, float] = {
    "neutral": 0.0, "forward": 0.6, "turn_left": 0.5, "turn_right": 0.5,
    "spin_left": 0.5, "spin_right": 0.5,
}
DEFAULT_RIDER = "nominal"


class Segment(Strict):
    """One input segment from ``t_s`` (s) until the next one: a posture, cop + pressure,
    and/or raw ``channels`` (ADC units, overriding those channels of the rider model)."""

    t_s: NonNegFloat
    posture: Posture | None = None
    cop: Annotated[float, Field(ge=-1, le=1, allow_inf_nan=False)] | None = None
    pressure: Fraction | None = Field(None, description="fraction of the profile's p_max")
    channels: dict[Name, FiniteFloat] | None = Field(None, min_length=1, max_length=MAX_ENTRIES)
    ramp_s: NonNegFloat = Field(0.0, description="blend cop/pressure from the previous segment")

    @model_validator(mode="after")
    def _one_of(self) -> Segment:
        if self.posture is not None and self.cop is not None:
            raise ValueError("give either posture or cop + pressure, not both")
        if self.cop is not None and self.pressure is None:
            raise ValueError("cop needs a pressure (fraction of p_max)")
        if self.pressure is not None and self.posture is None and self.cop is None:
            raise ValueError("pressure needs a posture or a cop")
        if self.posture is None and self.cop is None and self.channels is None:
            raise ValueError("expected one of: posture, cop + pressure, channels")
        return self


class ThumbPress(Strict):
    """Thumb pads pressed from ``t_s`` until ``until_s`` (s), fractions of a full press."""

    t_s: NonNegFloat
    until_s: NonNegFloat
    left: Fraction = 0.0
    right: Fraction = 0.0

class Calibrate(Strict):
    """Run Algorithm 1 on a replayed sweep of the scenario's rider before the run."""

    neutral_s: PosFloat = Field(5.0, description="neutral recording, s")
    sweep_segment_s: PosFloat = Field(5.0, description="each of the 10 sweep segments, s")


class Marker(Strict):
    """A named point of a course (m, world frame of the plant)."""

    name: Name
    x_m: FiniteFloat
    y_m: FiniteFloat


class Scenario(Strict):
    """One scenario file. See the module docstring and ``hil schema``."""

    name: Name | None = Field(None, description="default: the file stem")
    description: Name = Field(description="what this scenario proves")
    vehicle: Name = Field(description="a shipped vehicle name or a path to a vehicle file")
    checks_vehicle: Name | None = Field(
        None, description="the vehicle (shipped name or path) whose limits and timing bounds "
        "the always-on checks judge against; default: vehicle (e.g. a tuned or doctored "
        "vehicle file judged against the shipped one)")
    limits_scale: Annotated[float, Field(gt=0, le=1, allow_inf_nan=False)] = Field(
        1.0, description="the fraction of the vehicle's speed and acceleration limits this "
        "scenario is written for (v_max, v_back_max, omega_max, a_max, alpha_max; the "
        "emergency decelerations are kept): every mode runs it on those limits, and hil "
        "bench runs a scenario with expectations only at its own scale (--limits-scale; "
        "scenarios/bench/ are written for the bench's default 0.25)")
    profile: Name | None = Field(None, description="rider profile file; default: nominal")
    calibrate: Calibrate | None = None
    duration_s: Duration
    seed: Annotated[StrictInt, Field(ge=0, le=MAX_SEED)] = 0
    dut_kill_s: Duration | None = Field(
        None, description="hil run --dut process only: SIGKILL the controller's "
        "process at this time (s); the drives must stop by their own command watchdog")
    rider: Name | dict[str, Any] = Field(
        DEFAULT_RIDER, description="named rider, parameters, or {closed_loop: {body, control, "
        "interface}}: a rider who drives the named course (hil/riders/closed_loop.py)")
    input: list[Segment] | None = Field(None, max_length=MAX_ENTRIES)
    thumbs: list[ThumbPress] = Field(default_factory=list, max_length=MAX_ENTRIES)
    replay: Name | None = Field(None, description="a recording CSV of raw channels")
    replay_timing: Literal["exact", "resample"] = Field(
        "exact", description="exact: every recorded row at its own ADC tick (a recording "
        "that would lose rows is refused); resample: hold-last onto the ADC ticks")
    faults: list[Fault] = Field(default_factory=list, max_length=MAX_CHECKS)
    expect: list[Expectation] = Field(default_factory=list, max_length=MAX_CHECKS)
    expected_verdict: Literal["pass", "fail"] = "pass"
    expect_failures: list[Name] | None = Field(
        None, min_length=1, max_length=MAX_CHECKS,
        description="a negative scenario: what must fail, exactly (expectation "
        "names, always-on check names such as speed.v_max, golden, or fault causes "
        "such as cause:can_send_failed)")
    golden: Literal["none"] | None = Field(
        None, description="none: this scenario has no golden reference (otherwise a "
        "missing reference is an error)")
    course: list[Marker] | Name | dict[str, Any] = Field(
        default_factory=list, description="named points, or a named course (figure8, or "
        "{name: figure8, ...parameters}) with its course checks")
    drives: SimDriveParams | None = Field(None, description="drive simulator overrides")

    _resolved: Resolved | None = PrivateAttr(None)

    @property
    def resolved(self) -> Resolved:
        """The files and configs found by :func:`load_scenario`."""
        if self._resolved is None:
            raise RuntimeError("scenario not loaded with load_scenario")
        return self._resolved

    @property
    def expected_failure_checks(self) -> tuple[str, ...] | None:
        """``expect_failures`` as the report's check names (``expect:<name>``), or None."""
        if self.expect_failures is None:
            return None
        own = [e.name for e in self.expect]
        return tuple(check_name(n, own) or n for n in self.expect_failures)

    @property
    def markers(self) -> list[Marker]:
        """The course's points for the trace: the listed ones, or a named course's
        markers and gates."""
        if isinstance(self.course, list):
            return self.course
        c = self.resolved.course
        if c is None:
            return []
        pts = [Marker(name=n, x_m=x, y_m=y) for n, (x, y) in c.markers.items()]
        return pts + [Marker(name=g.name, x_m=g.x_m, y_m=g.y_m) for g in c.gates]

    @property
    def sensor_faults(self) -> list[SensorStuck | SensorNan | SensorOutOfRange | SensorStale]:
        """Faults the stimulus applies (the others act on the drives and the CAN link)."""
        return [f for f in self.faults if isinstance(f, SENSOR_FAULTS)]


@dataclass(frozen=True, eq=False)
class Resolved:
    """What a scenario refers to, found and validated at load.

    ``profile_path`` / ``profile`` are the vehicle's nominal profile when the
    scenario gives none, and None with ``calibrate`` (the runner calibrates
    first); ``recording`` is the ``replay`` CSV (ADC units, vehicle.channels order).
    """

    file: Path
    vehicle_path: Path
    vehicle: VehicleConfig
    profile_path: Path | None
    profile: RiderProfile | None
    rider: RiderSpec
    replay_path: Path | None
    recording: Recording | None
    checks_vehicle: VehicleConfig | None = None
    checks_vehicle_path: Path | None = None
    course: Course | None = None
    closed_loop: ControlParams | None = None
    interface: Literal["torso", "joystick"] = "torso"


def scenario_json_schema() -> dict[str, Any]:
    """The JSON Schema of the scenario format (for editor completion)."""
    schema = Scenario.model_json_schema()
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["title"] = "qolo-hil scenario"
    return schema


__all__ = ["DEFAULT_RIDER", "POSTURE_PRESSURE", "Calibrate", "Marker", "Posture", "Resolved",
           "Scenario", "Segment", "ThumbPress", "scenario_json_schema"]
