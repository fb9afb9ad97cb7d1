"""A flight recording made into a scenario: the field session becomes a regression case.

``hil scenario-from-log`` writes, in its output folder, a scenario YAML with a
``replay:`` CSV of the raw samples the controller read, the recorded vehicle file
and profile (``vehicles/``, ``profiles/``), and the recorded commands as the
scenario's golden reference (``NAME.golden.npz``). ``hil run`` then plays it in
simulated time on the simulated drives, and the golden check compares the run's
command stream with what the vehicle sent.

Simulated time runs every task at its exact deadline, so the recording is mapped
onto that grid by deadline index: the sample the controller first read at intent
tick *i* becomes the CSV row of tick *i*; motion tick *k*'s recorded command is the
golden row of tick *k*. The only part of a run the bench's drives do differently is
the start-up (how many motion ticks the drives take to come up): the recorded
start-up ticks are all ``BOOT`` and zero commands (checked), and the simulated
drives' ``closed_loop_delay_s`` is chosen so they come up on the same tick of the
intent/motion pattern; the recording is then shifted by whole patterns (3 intent,
10 motion ticks at 150/500 Hz) to the simulated drives' start-up tick.

Refused, one line: a recording whose loop missed a deadline (an overrun: simulated
time has no such gap), whose start-up is not reproducible with the simulated drives,
a time window outside the recording, or one holding a sample that is not finite (a
NaN a sensor read: the replay CSV format holds finite values only). A scenario ends at the program's first own act
(a stop requested by a signal, an emergency stop): nothing in a scenario repeats it.
A window starts at the last start (power-up
or fault reset to ``BOOT``) at or before its ``from``: the controller's state in the
middle of a run cannot be set from outside.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from firmware_bridge.adc import AdcSample
from firmware_bridge.clock import SimClock
from firmware_bridge.config import RiderProfile, VehicleConfig
from firmware_bridge.errors import ConfigError
from firmware_bridge.faults import FaultKind
from firmware_bridge.recorder.reader import Recording
from firmware_bridge.recorder.schemas import MotionRecord
from firmware_bridge.recording import Recording as CsvRecording
from firmware_bridge.recording import write_recording_csv
from firmware_bridge.scheduler import Scheduler
from firmware_bridge.states import ControllerState
from hil.checks.golden import GoldenStream, write_golden_stream
from hil.dut.rig import Rig
from hil.scenario.replay_adc import ReplayAdc
from hil.sim.params import SimDriveParams

NS_PER_S = 1_000_000_000
#: fault codes of the program's own acts (a signal's stop request, an emergency stop): a
#: scenario cannot repeat them, so it ends at the first
EXTERNAL_CODES = (int(FaultKind.STOP_REQUESTED), int(FaultKind.ESTOP_REQUESTED))
#: candidate closed-loop delays of the simulated drives, s (one motion period apart)
DELAY_CANDIDATES = 40


@dataclass
class LogTicks:
    """A recording on its deadline grid (indexes from the run's first motion tick)."""

    phase_ns: int                                  # the first motion tick's time (run ns)
    motion: dict[int, MotionRecord]                # motion deadline index -> its tick
    intent_samples: dict[int, AdcSample]           # intent index -> sample first read there
    missed: list[int]                              # motion deadlines without a tick
    boots: list[int]                               # motion indexes entering BOOT (0 first)
    up: list[int]                                  # motion indexes leaving BOOT
    last: int                                      # the last motion index


def _grid_index(t_ns: int, phase_ns: int, rate_hz: int) -> int:
    return round((t_ns - phase_ns) * rate_hz / NS_PER_S)


def read_ticks(rec: Recording, vehicle: VehicleConfig) -> LogTicks:
    """The recording's motion ticks and samples by deadline index, and its starts.

    Raises:
        ConfigError: no motion tick recorded.
    """
    file = str(rec.paths[0])
    records: list[MotionRecord] = []
    samples: dict[int, AdcSample] = {}
    pending: AdcSample | None = None
    intents: list[tuple[int, AdcSample | None]] = []
    external: int | None = None
    for r in rec.records(frozenset({"/qolo/motion", "/qolo/adc", "/qolo/intent",
                                    "/qolo/transition"})):
        if r.topic == "/qolo/motion":
            records.append(r.fields)
        elif r.topic == "/qolo/transition":
            if external is None and r.fields[4] in EXTERNAL_CODES and records:
                external = len(records) - 1  # after this tick's record, the program acted
        elif r.topic == "/qolo/adc":
            pending = AdcSample(r.fields[0], r.fields[1])
        else:
            intents.append((r.t_ns, pending))
            pending = None
    if not records:
        raise ConfigError(file, "/qolo/motion", "no motion tick recorded")
    phase = records[0].t_ns
    motion = {_grid_index(m.t_ns, phase, vehicle.motion.rate_hz): m for m in records}
    for t, s in intents:
        if s is not None:
            samples[_grid_index(t, phase, vehicle.intent.rate_hz)] = s
    last = max(motion)
    missed = [k for k in range(last + 1) if k not in motion]
    boot = ControllerState.BOOT
    boots = [0] + [k for k in range(1, last + 1) if k in motion and k - 1 in motion
                   and motion[k].state == boot and motion[k - 1].state != boot]
    up = [k for k in range(1, last + 1) if k in motion and k - 1 in motion
          and motion[k - 1].state == boot and motion[k].state != boot]
    if external is not None:  # the program's own act (a stop request) ends what is replayable
        last = _grid_index(records[external].t_ns, phase, vehicle.motion.rate_hz)
        motion = {k: m for k, m in motion.items() if k <= last}
        missed = [k for k in missed if k <= last]
    return LogTicks(phase, motion, samples, missed, boots, up, last)


def sim_boot_ticks(vehicle: VehicleConfig, profile: RiderProfile, first: AdcSample,
                   delay_s: float) -> int | None:
    """Motion ticks the simulated drives take to come up (None: not within the start-up
    timeout), with ``closed_loop_delay_s`` = ``delay_s``; the rider neutral."""
    t = np.array([0], dtype=np.int64)
    adc = ReplayAdc(vehicle.channels, t, np.array([first.values]))
    sched = Scheduler(SimClock())
    rig = Rig(vehicle, profile, adc, sched, simulate_drives=True, frame_stats=False,
              keep_signals=False, sim_params=SimDriveParams(closed_loop_delay_s=delay_s))
    rig.add_tasks()
    period = NS_PER_S // vehicle.motion.rate_hz
    limit = round((vehicle.drive.startup_timeout_s + 0.1) * NS_PER_S)
    try:
        sched.run(until_ns=limit)
    finally:
        rig.shutdown(limit)
    for tr in rig.controller.transitions:
        if tr.src == ControllerState.BOOT and tr.dst != ControllerState.BOOT:
            if tr.dst != ControllerState.WAIT_NEUTRAL:
                return None
            return tr.t_ns // period
    return None


@dataclass
class LogScenario:
    """What :func:`make_scenario` wrote."""

    scenario: Path
    start_s: float
    end_s: float
    shift_ticks: int
    delay_s: float


def _pattern(vehicle: VehicleConfig) -> tuple[int, int]:
    """(motion, intent) ticks of one repeat of the interleaving pattern."""
    mr, ir = vehicle.motion.rate_hz, vehicle.intent.rate_hz
    g = math.gcd(mr, ir)
    return mr // g, ir // g


def make_scenario(rec: Recording, vehicle: VehicleConfig, profile: RiderProfile, out: Path,
                  name: str, *, from_s: float | None = None,
                  until_s: float | None = None) -> LogScenario:
    """Write the scenario of a recording (or of the window ``[from_s, until_s]`` s).

    Raises:
        ConfigError: the window is outside the recording, the recording cannot be
            reproduced in simulated time (see the module docstring).
    """
    file = str(rec.paths[0])
    ticks = read_ticks(rec, vehicle)
    period = NS_PER_S // vehicle.motion.rate_hz
    n = ticks.last + 1
    end_s = ticks.motion[ticks.last].t_ns / NS_PER_S
    lo_s = ticks.motion[0].t_ns / NS_PER_S
    if from_s is not None and not lo_s <= from_s < end_s:
        raise ConfigError(file, "--from-s", f"{from_s:g} s is outside the recording "
                          f"({lo_s:.3f} to {end_s:.3f} s)")
    if until_s is not None and not (from_s or lo_s) < until_s <= end_s + 1e-9:
        raise ConfigError(file, "--until-s", f"{until_s:g} s is outside the recording "
                          f"(after --from-s, at most {end_s:.3f} s)")
    start_k = max([b for b in ticks.boots
                   if from_s is None or ticks.motion[b].t_ns <= from_s * NS_PER_S + period],
                  default=0)
    stop_k = n if until_s is None else min(n, 1 + _grid_index(
        round(until_s * NS_PER_S), ticks.phase_ns, vehicle.motion.rate_hz))
    pm, pi = _pattern(vehicle)
    if start_k % pm:
        raise ConfigError(file, "--from-s", f"the start at t = "
                          f"{ticks.motion[start_k].t_ns / NS_PER_S:.3f} s is not on the "
                          f"{pm}-tick pattern of the loop; choose an earlier --from-s")
    up = next((u for u in ticks.up if u > start_k), None)
    if up is None or up >= stop_k:
        raise ConfigError(file, "/qolo/motion", "the drives never came up in the window: "
                          "nothing but start-up to replay")
    gaps = [k for k in ticks.missed if up <= k < stop_k]
    if gaps:
        raise ConfigError(file, "/qolo/motion", f"the loop missed {len(gaps)} motion "
                          f"deadline(s) after the start-up, the first near t = "
                          f"{(ticks.phase_ns + gaps[0] * period) / NS_PER_S:.3f} s (an "
                          "overrun): simulated time cannot reproduce the gap")
    for m in (ticks.motion[k] for k in range(start_k, up) if k in ticks.motion):
        if (m.v_cmd_mps, m.omega_cmd_radps, m.wheel_left_cmd_radps,
                m.wheel_right_cmd_radps) != (0.0, 0.0, 0.0, 0.0):
            raise ConfigError(file, "/qolo/motion", f"a non-zero command during start-up "
                              f"at t = {m.t_ns / NS_PER_S:.3f} s")
    boot_f = up - start_k
    first = ticks.intent_samples.get(min(ticks.intent_samples, default=-1))
    if first is None:
        raise ConfigError(file, "/qolo/adc", "no ADC sample recorded")
    delay, boot_s = _matching_delay(vehicle, profile, first, boot_f, pm, period)
    shift = boot_s - boot_f  # sim tick = recorded tick - start_k + shift
    _write(out, name, rec, vehicle, profile, ticks, start_k, stop_k, shift, boot_s, pm, pi,
           delay)
    return LogScenario(out / f"{name}.yaml", ticks.motion[start_k].t_ns / NS_PER_S,
                       ticks.motion[stop_k - 1].t_ns / NS_PER_S, shift, delay)


def _matching_delay(vehicle: VehicleConfig, profile: RiderProfile, first: AdcSample,
                    boot_f: int, pm: int, period: int) -> tuple[float, int]:
    """A closed-loop delay with which the simulated drives come up on the same tick of the
    pattern as the recorded ones (and not before them: the shift is whole patterns)."""
    for j in range(DELAY_CANDIDATES):
        delay = j * period / NS_PER_S
        boot_s = sim_boot_ticks(vehicle, profile, first, delay)
        if boot_s is not None and (boot_s - boot_f) % pm == 0:
            return delay, boot_s
    raise ConfigError("closed_loop_delay_s", "", f"no simulated drive start-up matches the "
                      f"recorded one ({boot_f} motion ticks) on the {pm}-tick pattern")


def _write(out: Path, name: str, rec: Recording, vehicle: VehicleConfig,
           profile: RiderProfile, ticks: LogTicks, start_k: int, stop_k: int, shift: int,
           boot_s: int, pm: int, pi: int, delay: float) -> None:
    period = NS_PER_S // vehicle.motion.rate_hz
    ir = vehicle.intent.rate_hz
    shift_i = shift // pm * pi
    start_i = -(-start_k * pi // pm)  # intent ticks of the window, same shift
    n_sim = stop_k - start_k + shift
    # the replay CSV: each sample at the (shifted) intent tick that first read it
    rows_t: list[float] = []
    rows_v: list[tuple[float, ...]] = []
    keys = sorted(i for i in ticks.intent_samples if i >= start_i)
    for i in keys:
        j = i - start_i + shift_i
        if j < 0:
            continue
        if not rows_t and j > 0:  # before it, the first sample (the drives are starting)
            rows_t.append(0.0)
            rows_v.append(ticks.intent_samples[i].values)
        t_ns = j * NS_PER_S // ir
        if t_ns >= n_sim * period:
            break
        sample = ticks.intent_samples[i]
        if not all(map(math.isfinite, sample.values)):
            n = next(n for n, x in enumerate(sample.values) if not math.isfinite(x))
            raise ConfigError(str(rec.paths[0]), "/qolo/adc", f"the sample at t = "
                              f"{sample.t_ns / NS_PER_S:.6f} s reads {vehicle.channels[n]} = "
                              f"{sample.values[n]}: a replay CSV holds finite values only; "
                              "end the window before it (--until-s)")
        rows_t.append(t_ns / NS_PER_S)
        rows_v.append(sample.values)
    # the golden: simulated start-up ticks (BOOT, zero), then the recorded ticks
    gold = GoldenStream(step=max(1, vehicle.motion.rate_hz // 50))
    t_s = np.array([(k * period) / NS_PER_S for k in range(n_sim)])
    state = np.empty(n_sim, dtype=np.int8)
    cols = {c: np.zeros(n_sim) for c in ("v_cmd_mps", "omega_cmd_radps",
                                         "wheel_left_cmd_radps", "wheel_right_cmd_radps")}
    state[:boot_s] = int(ControllerState.BOOT)
    for k in range(boot_s, n_sim):
        m = ticks.motion[k - shift + start_k]
        state[k] = m.state
        cols["v_cmd_mps"][k] = m.v_cmd_mps
        cols["omega_cmd_radps"][k] = m.omega_cmd_radps
        cols["wheel_left_cmd_radps"][k] = m.wheel_left_cmd_radps
        cols["wheel_right_cmd_radps"][k] = m.wheel_right_cmd_radps
    gold.feed({"t_s": t_s, "state": state, **cols})
    for sub in ("vehicles", "profiles"):
        (out / sub).mkdir(parents=True, exist_ok=True)
    vname = f"{name}.vehicle.yaml"
    pname = f"{name}.profile.yaml"
    vtext = re.sub(r"(?m)^nominal_profile:.*$", f"nominal_profile: ../profiles/{pname}",
                   rec.vehicle_text)
    (out / "vehicles" / vname).write_text(vtext, encoding="utf-8")
    (out / "profiles" / pname).write_text(rec.profile_text, encoding="utf-8")
    csv = CsvRecording(np.array(rows_t), tuple(vehicle.channels), np.array(rows_v))
    write_recording_csv(csv, out / f"{name}.csv")
    meta = rec.meta
    t0 = ticks.motion[start_k].t_ns / NS_PER_S
    doc = {
        "description": (f"From the flight recording {rec.paths[0].name} (run "
                        f"{meta.get('session_id', '')[:8]}, {meta.get('program')}, vehicle "
                        f"{vehicle.name}, rider {profile.rider}), {t0:.3f} s to "
                        f"{ticks.motion[stop_k - 1].t_ns / NS_PER_S:.3f} s: the raw samples "
                        "the controller read, replayed; the golden reference is the "
                        "commands it sent (hil scenario-from-log)."),
        "vehicle": f"vehicles/{vname}", "profile": f"profiles/{pname}",
        "duration_s": round(n_sim * period / NS_PER_S, 9), "seed": 0,
        "replay": f"{name}.csv",
        "drives": {"closed_loop_delay_s": delay},
    }
    (out / f"{name}.yaml").write_text(
        "# Made by hil scenario-from-log from a flight recording.\n"
        + yaml.safe_dump(doc, sort_keys=False, width=100), encoding="utf-8")
    write_golden_stream(out / f"{name}.golden.npz", gold)


__all__ = ["LogScenario", "LogTicks", "make_scenario", "read_ticks", "sim_boot_ticks"]
