"""Reading a scenario file: :func:`load_scenario`, with everything that needs the vehicle.

:func:`load_scenario` checks the structure (:class:`~hil.scenario.schema.Scenario`),
then what needs the vehicle (channel and signal names, times against
``duration_s``, fault kinds against the drive protocol), finds the files a
scenario refers to, and refuses a bad file with one
:class:`~firmware_bridge.errors.ConfigError` line: ``FILE:LINE: key.path: what
was expected``. Paths (``vehicle`` given as a path, ``profile``, ``replay``) are
relative to the scenario file.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pydantic
from pydantic_core import InitErrorDetails, PydanticCustomError

from firmware_bridge.config import VehicleConfig, load_vehicle, resolve_vehicle_path
from firmware_bridge.config import load_profile as _load_profile
from firmware_bridge.errors import ConfigError
from firmware_bridge.recording import read_recording_csv
from firmware_bridge.yamlio import read_yaml, validation_error
from hil.record.signals import column_names
from hil.riders.contact import RiderSpec, load_rider
from hil.riders.control import ClosedLoopSpec, ControlParams, resolve_closed_loop
from hil.scenario.expect import expectation_signals
from hil.scenario.faults import (
    CIA402_FAULT_KINDS,
    FAULT_KINDS,
    PIN_FAULT_KINDS,
    STARTUP_FAULT_KINDS,
    DriveErrorFault,
    SensorOutOfRange,
)
from hil.scenario.limits import scaled_vehicle
from hil.scenario.negative import ALWAYS_ON_CHECKS, FAULT_CAUSES, check_name, is_cause
from hil.scenario.replay_timing import check_replay_timing
from hil.scenario.schema import Resolved, Scenario
from hil.sim.course import Course, build_course, check_drivable, course_spec
from hil.sim.odrive import AXIS_ERROR_NAMES_BY_FIRMWARE, odrive_firmware


def _error(path: Path, node: Any, loc: tuple[int | str, ...], msg: str,
           value: Any = None) -> ConfigError:
    """A ConfigError at ``loc`` (line from the YAML node tree), via ``validation_error``
    (which shows ``value`` as "(got ...)"; a mapping input is never shown)."""
    detail = InitErrorDetails(type=PydanticCustomError("scenario", "{msg}", {"msg": msg}),
                              loc=loc, input={} if value is None else value)
    err = pydantic.ValidationError.from_exception_data("Scenario", [detail])
    return validation_error(path, err, node)


def _first_error(path: Path, node: Any, err: pydantic.ValidationError) -> ConfigError:
    """The most useful error (an unknown key first: likely a typo), at the key path the
    file spells (``faults[0].channel``, not pydantic's ``faults[0].sensor_nan.channel``)."""
    errors = err.errors(include_url=False)
    first = next((e for e in errors if e["type"] == "extra_forbidden"), errors[0])
    loc = tuple(first["loc"])
    if first["type"].startswith("union_tag_") and loc[:1] == ("faults",):
        kind = first.get("ctx", {}).get("tag")
        kinds = ", ".join((*FAULT_KINDS, *CIA402_FAULT_KINDS, *PIN_FAULT_KINDS))
        return _error(path, node, (*loc[:2], "kind"), f"expected kind: one of {kinds}", kind)
    return validation_error(path, err, node)


def _relative(path: Path, value: str) -> Path:
    p = Path(value)
    return p if p.is_absolute() else path.parent / p


def _resolve_vehicle(path: Path, value: str, key: str = "vehicle") -> Path:
    if value.endswith((".yaml", ".yml")) or "/" in value:
        p = _relative(path, value)
        if not p.exists():
            raise _Bad((key,), f"vehicle file not found: {p}", value)
        return p
    try:
        return resolve_vehicle_path(value)
    except ConfigError as err:
        raise _Bad((key,), err.expected, value) from None


class _Bad(Exception):
    """A cross-field check failed at ``loc`` (turned into a ConfigError by the loader)."""

    def __init__(self, loc: tuple[int | str, ...], msg: str, value: Any = None) -> None:
        super().__init__(msg)
        self.loc, self.msg, self.value = loc, msg, value


def _closed_loop(scn: Scenario, source: str) -> tuple[RiderSpec, ControlParams, str | None]:
    """A ``rider: {closed_loop: ...}``: the body, its control and the interface asked for."""
    assert isinstance(scn.rider, dict)
    if set(scn.rider) != {"closed_loop"}:
        extra = sorted(set(scn.rider) - {"closed_loop"})
        raise _Bad(("rider", extra[0]), "a closed-loop rider is {closed_loop: {...}} alone")
    data = scn.rider["closed_loop"] or {}
    if not isinstance(data, dict):
        raise _Bad(("rider", "closed_loop"), "expected a mapping (body, control, interface)")
    iface = data.get("interface")
    if iface not in (None, "torso", "joystick"):
        raise _Bad(("rider", "closed_loop", "interface"), "expected torso or joystick", iface)
    rest = {k: v for k, v in data.items() if k != "interface"}
    try:
        spec = ClosedLoopSpec.model_validate(rest)
    except pydantic.ValidationError as err:
        e = err.errors(include_url=False)[0]
        raise _Bad(("rider", "closed_loop", *e["loc"]), e["msg"]) from None
    try:
        body, control = resolve_closed_loop(spec, source=source)
    except ConfigError as err:
        raise _Bad(("rider", "closed_loop", *(k for k in err.key.split(".") if k)),
                   err.expected) from None
    return body, control, iface


def _rider(scn: Scenario, source: str) -> RiderSpec:
    if isinstance(scn.rider, dict) and "closed_loop" in scn.rider:
        return _closed_loop(scn, source)[0]
    try:
        return load_rider(scn.rider, source=source)
    except ConfigError as err:
        if isinstance(scn.rider, str):
            raise _Bad(("rider",), err.expected, scn.rider) from None
        raise _Bad(("rider", *(k for k in err.key.split(".") if k)), err.expected) from None


def _window(loc: tuple[int | str, ...], t_s: float, until_s: float | None, dur: float) -> None:
    if not t_s < dur:
        raise _Bad((*loc, "t_s"), f"must be before duration_s = {dur:g}", t_s)
    if until_s is not None and not until_s > t_s:
        raise _Bad((*loc, "until_s"), f"must be after t_s = {t_s:g}", until_s)
    if until_s is not None and until_s > dur:
        raise _Bad((*loc, "until_s"), f"must not exceed duration_s = {dur:g}", until_s)


def _check_times(scn: Scenario) -> None:
    """Times increasing and inside ``duration_s``; input, replay and thumbs compatible."""
    dur = scn.duration_s
    if scn.dut_kill_s is not None and scn.dut_kill_s >= dur:
        raise _Bad(("dut_kill_s",), f"must be before duration_s ({dur:g} s)", scn.dut_kill_s)
    if scn.input is not None and scn.replay is not None:
        raise _Bad(("replay",), "give either input or replay, not both", scn.replay)
    if scn.replay is not None and scn.thumbs:
        raise _Bad(("thumbs",), "the replay recording holds the thumb channels (no thumbs:)")
    segs = scn.input or []
    for i, seg in enumerate(segs):
        if i and not seg.t_s > segs[i - 1].t_s:
            raise _Bad(("input", i, "t_s"), f"must be after input[{i - 1}].t_s = "
                       f"{segs[i - 1].t_s:g} (times strictly increasing)", seg.t_s)
        if not seg.t_s < dur:
            raise _Bad(("input", i, "t_s"), f"segment must start before duration_s = {dur:g}",
                       seg.t_s)
        end = segs[i + 1].t_s if i + 1 < len(segs) else dur
        if i + 1 < len(segs) and not segs[i + 1].t_s > seg.t_s:
            continue  # reported at the next segment
        if seg.t_s + seg.ramp_s > end:
            raise _Bad(("input", i, "ramp_s"), f"ramp must end by {end:g} s (the next "
                       "segment or duration_s)", seg.ramp_s)
    for i, th in enumerate(scn.thumbs):
        _window(("thumbs", i), th.t_s, th.until_s, dur)
        if i and th.t_s < scn.thumbs[i - 1].until_s:
            raise _Bad(("thumbs", i, "t_s"), f"must not be before thumbs[{i - 1}].until_s = "
                       f"{scn.thumbs[i - 1].until_s:g} (presses in order, not overlapping)",
                       th.t_s)
    for i, f in enumerate(scn.faults):
        _window(("faults", i), f.t_s, f.until_s, dur)
    for i, e in enumerate(scn.expect):
        for key in ("from_s", "t_s", "until_s"):
            t = getattr(e, key, None)
            if t is not None and t > dur:
                raise _Bad(("expect", i, key), f"must not exceed duration_s = {dur:g}", t)


def _check_names(scn: Scenario, vehicle: VehicleConfig, rider: RiderSpec) -> None:
    """Channel names, signal names, course marker names, calibration lengths."""
    chans = vehicle.channels
    known = f"one of the channels of vehicle {vehicle.name!r}: {', '.join(chans)}"
    for i, seg in enumerate(scn.input or []):
        for ch in seg.channels or {}:
            if ch not in chans:
                raise _Bad(("input", i, "channels", ch), f"unknown channel, expected {known}")
    lo, hi = vehicle.adc.min_value, vehicle.adc.saturation_value
    for i, f in enumerate(scn.faults):
        if f.kind in CIA402_FAULT_KINDS and vehicle.drive.protocol != "cia402":
            raise _Bad(("faults", i, "kind"), f"a CiA 402 fault; vehicle {vehicle.name!r} has "
                       f"drive.protocol {vehicle.drive.protocol}", f.kind)
        if f.kind in STARTUP_FAULT_KINDS and f.t_s != 0:
            raise _Bad(("faults", i, "t_s"), f"0: {f.kind} acts at the drives' start-up, "
                       "which begins at t = 0", f.t_s)
        fch = getattr(f, "channel", None)
        if fch is not None and fch not in chans:
            raise _Bad(("faults", i, "channel"), f"unknown channel, expected {known}", fch)
        if isinstance(f, SensorOutOfRange) and f.value is not None and lo <= f.value < hi:
            raise _Bad(("faults", i, "value"), f"expected a value outside the ADC range "
                       f"[{lo:g}, {hi:g}) {vehicle.adc.units}", f.value)
    sensors = [ch for col in vehicle.sensors.columns for ch in col.channels]
    for sch in rider.sensitivity:
        if sch not in sensors:
            raise _Bad(("rider", "sensitivity", sch), "not a sensor channel of vehicle "
                       f"{vehicle.name!r}: {', '.join(sensors)}")
    signals = column_names(chans)
    for i, e in enumerate(scn.expect):
        for sig in expectation_signals(e):
            if sig not in signals:
                raise _Bad(("expect", i, "signal"), "unknown signal, expected a column of "
                           f"the signal table: {', '.join(signals)}", sig)
    _check_expect_failures(scn)
    names = [m.name for m in scn.course] if isinstance(scn.course, list) else []
    for i, n in enumerate(names):
        if n in names[:i]:
            raise _Bad(("course", i, "name"), "course marker names must be unique", n)
    cal, lim = scn.calibrate, vehicle.calibration
    if cal is not None and cal.neutral_s < lim.min_neutral_s:
        raise _Bad(("calibrate", "neutral_s"), "must be at least the vehicle's "
                   f"calibration.min_neutral_s = {lim.min_neutral_s:g}", cal.neutral_s)
    if cal is not None and cal.sweep_segment_s < lim.min_segment_s:
        raise _Bad(("calibrate", "sweep_segment_s"), "must be at least the vehicle's "
                   f"calibration.min_segment_s = {lim.min_segment_s:g}", cal.sweep_segment_s)


def _check_expect_failures(scn: Scenario) -> None:
    """A negative scenario names what must fail; every name is a check of this run."""
    if scn.expected_verdict == "fail" and scn.expect_failures is None:
        raise _Bad(("expected_verdict",), "a negative scenario names what must fail: "
                   "expect_failures: [expectation names, always-on checks or fault causes]", "fail")
    if scn.expected_verdict == "pass" and scn.expect_failures is not None:
        raise _Bad(("expected_verdict",), "expect_failures makes a negative scenario: "
                   "expected_verdict must be fail (or left out)", "pass")
    own = [e.name for e in scn.expect]
    seen: set[str] = set()
    for i, name in enumerate(scn.expect_failures or ()):
        check = check_name(name, own)
        if check is None and is_cause(name):
            raise _Bad(("expect_failures", i), "unknown fault cause: expected cause: and one "
                       f"of {', '.join(FAULT_CAUSES)}", name)
        if check is None:
            raise _Bad(("expect_failures", i), "not a check of this scenario: expected "
                       f"one of its expectations ({', '.join(own) or 'none'}) or an "
                       f"always-on check ({', '.join(ALWAYS_ON_CHECKS)})", name)
        if check in seen:
            raise _Bad(("expect_failures", i), "named twice", name)
        if check == "golden" and scn.golden == "none":
            raise _Bad(("expect_failures", i), "golden: none has no golden check", name)
        seen.add(check)
    if seen and all(is_cause(n) for n in seen):
        raise _Bad(("expect_failures",), "fault causes only sharpen a negative scenario: "
                   "name the checks that must fail too", list(scn.expect_failures or ()))


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file, with everything that needs the vehicle.

    Also loads the vehicle, the profile (unless ``calibrate``) and the replay
    recording, available on the result (``vehicle_config``, ...).

    Raises:
        ConfigError: one line naming the file, the line (where known), the key
            path and what was expected. Errors inside a referenced file (vehicle,
            profile, recording) name that file.
    """
    p = Path(path)
    data, node = read_yaml(p)
    if not isinstance(data, dict):
        raise ConfigError(str(p), "", "expected a mapping at the top level")
    try:
        scn = Scenario.model_validate(data, strict=True)
    except pydantic.ValidationError as err:
        raise _first_error(p, node, err) from err
    if scn.name is None:
        scn = scn.model_copy(update={"name": p.stem})
    if scn.expect_failures is not None and "expected_verdict" not in data:
        scn = scn.model_copy(update={"expected_verdict": "fail"})
    try:
        scn._resolved = _resolve(p, node, scn)
    except _Bad as bad:
        raise _error(p, node, bad.loc, bad.msg, bad.value) from None
    return scn


def _check_error_codes(scn: Scenario, vehicle: VehicleConfig) -> None:
    """A ``drive_error`` code must name a bit of the vehicle's firmware generation; a
    CiA 402 vehicle takes none (its drive error is an EMCY: ``drive_emcy`` names one)."""
    firmware = odrive_firmware(vehicle)
    if firmware is None:
        for i, f in enumerate(scn.faults):
            if isinstance(f, DriveErrorFault) and "code" in f.model_fields_set:
                raise _Bad(("faults", i, "code"), f"an ODrive Axis_Error name, but vehicle "
                           f"{vehicle.name!r} has drive.protocol {vehicle.drive.protocol} "
                           "(use kind drive_emcy with emcy_code for a CiA 402 EMCY code)",
                           f.code)
        return
    names = AXIS_ERROR_NAMES_BY_FIRMWARE[firmware]
    for i, f in enumerate(scn.faults):
        if isinstance(f, DriveErrorFault) and f.code not in names:
            raise _Bad(("faults", i, "code"), f"not an Axis_Error name of ODrive firmware "
                       f"{firmware} (the vehicle's drive.firmware): expected one "
                       f"of {', '.join(names)}", f.code)


def _resolve(p: Path, node: Any, scn: Scenario) -> Resolved:
    """Everything beyond the structure; raises _Bad (or ConfigError of a referenced file)."""
    _check_times(scn)
    rider = _rider(scn, str(p))
    vpath = _resolve_vehicle(p, scn.vehicle)
    vehicle = scaled_vehicle(load_vehicle(vpath), scn.limits_scale)
    _check_error_codes(scn, vehicle)
    ppath: Path | None = None
    if scn.profile is not None and scn.calibrate is not None:
        raise _Bad(("calibrate",), "give either profile or calibrate, not both")
    if scn.profile is not None:
        ppath = _relative(p, scn.profile)
        if not ppath.exists():
            raise _Bad(("profile",), f"profile file not found: {ppath}", scn.profile)
    elif scn.calibrate is None:
        ppath = (vpath.parent / vehicle.nominal_profile).resolve()
    profile = None if ppath is None else _load_profile(ppath, vehicle)
    rpath = rec = None
    if scn.replay is not None:
        rpath = _relative(p, scn.replay)
        if not rpath.exists():
            raise _Bad(("replay",), f"recording file not found: {rpath}", scn.replay)
        rec = read_recording_csv(rpath, vehicle)
        if scn.replay_timing == "exact":
            check_replay_timing(rec, vehicle.intent.rate_hz, rpath)
    _check_names(scn, vehicle, rider)
    judge = jpath = None
    if scn.checks_vehicle is not None:
        jpath = _resolve_vehicle(p, scn.checks_vehicle, "checks_vehicle")
        judge = scaled_vehicle(load_vehicle(jpath), scn.limits_scale)
        if (judge.channels, judge.motion.rate_hz, judge.intent.rate_hz) != (
                vehicle.channels, vehicle.motion.rate_hz, vehicle.intent.rate_hz):
            raise _Bad(("checks_vehicle",), "expected a vehicle with the same channels and "
                       "task rates as vehicle", scn.checks_vehicle)
    course = _course(scn, vehicle, str(p))
    control, interface = None, "joystick" if vehicle.joystick is not None else "torso"
    if isinstance(scn.rider, dict) and "closed_loop" in scn.rider:
        _, control, asked = _closed_loop(scn, str(p))
        if asked == "joystick" and vehicle.joystick is None:
            raise _Bad(("rider", "closed_loop", "interface"), f"vehicle {vehicle.name!r} has no "
                       "joystick section (joystick channels missing)", asked)
        if asked == "torso" and vehicle.joystick is not None:
            raise _Bad(("rider", "closed_loop", "interface"), f"vehicle {vehicle.name!r} reads "
                       "a joystick, not the torso bar", asked)
        if course is None:
            raise _Bad(("course",), "a closed-loop rider needs a named course (figure8)")
        if scn.input is not None or scn.replay is not None or scn.thumbs:
            raise _Bad(("rider",), "a closed-loop rider makes the input: no input, replay "
                       "or thumbs")
    return Resolved(p, vpath, vehicle, ppath, profile, rider, rpath, rec, judge, jpath,
                    course, control, interface)  # type: ignore[arg-type]


def _course(scn: Scenario, vehicle: VehicleConfig, source: str) -> Course | None:
    """A named course, built and checked against the vehicle's limits (or None)."""
    if isinstance(scn.course, list):
        return None
    try:
        spec = course_spec(scn.course)
    except ValueError as err:
        if isinstance(err, pydantic.ValidationError):
            e = err.errors(include_url=False)[0]
            raise _Bad(("course", *e["loc"]), e["msg"]) from None
        raise _Bad(("course",), str(err), scn.course if isinstance(scn.course, str)
                   else None) from None
    try:
        course = build_course(spec)
        check_drivable(course, vehicle, source=source)
    except ConfigError as err:
        raise _Bad(tuple(k for k in err.key.split(".") if k) or ("course",),
                   err.expected) from None
    return course


__all__ = ["load_scenario"]
