"""The bench's injection client: a scenario's stimulus or a recording CSV sent to a
running program's injection port (``qolo-controller --adc inject``, docs/inject.md)
in wall-clock time, one datagram per sample.

:func:`scenario_stream` and :func:`recording_stream` make the samples (the same
arrays ``hil run`` feeds the controller: :func:`hil.scenario.stimulus.build_stimulus`);
:func:`send_stream` paces them on ``time.monotonic_ns`` (sample k leaves at
``start + t_ns[k]``; a late sender sends at once and counts the lateness, it never
compresses or skips the timeline), stamps each with its send time, and reports.
A scenario sends only what reaches the program through its ADC: its postures,
thumbs, replay rows and sensor faults; a drive or bus fault, a calibration or a
closed-loop rider needs the bench (``hil run --dut process``) and is refused.
"""

from __future__ import annotations

import socket
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from firmware_bridge.adc.inject import encode_datagram
from firmware_bridge.clock import NS_PER_S
from firmware_bridge.config import VehicleConfig, split_host_port
from firmware_bridge.errors import ConfigError
from firmware_bridge.recording import read_recording_csv
from hil.scenario.faults import SensorNan, SensorOutOfRange, SensorStale, SensorStuck
from hil.scenario.load import load_scenario
from hil.scenario.replay_timing import replay_values
from hil.scenario.stimulus import build_stimulus, sample_times_ns

#: the faults that reach the program through its ADC (the rest need the bench)
SENSOR_FAULTS = (SensorNan, SensorOutOfRange, SensorStale, SensorStuck)


@dataclass(frozen=True, eq=False)
class InjectStream:
    """Samples to send: ``t_ns`` (T,) int64 ns from the stream's start, ``values``
    (T, n) ADC units in ``channels`` order, ``frozen`` (T,) bool (not sent: a
    stale sensor), and where they came from (``source``)."""

    t_ns: np.ndarray
    values: np.ndarray
    frozen: np.ndarray
    channels: tuple[str, ...]
    source: str

    @property
    def duration_s(self) -> float:
        """The time the stream covers, s (its last sample's time)."""
        return float(self.t_ns[-1]) / NS_PER_S if len(self.t_ns) else 0.0


def scenario_stream(path: str | Path, seed: int | None = None) -> tuple[InjectStream,
                                                                        VehicleConfig]:
    """A scenario's stimulus (its rider, postures, thumbs, replay and sensor faults)
    and its vehicle (at its ``limits_scale``).

    Raises:
        ConfigError: a bad scenario, or one that needs the bench (drive or bus faults,
            ``calibrate``, a closed-loop rider), naming the file and the key.
    """
    scn = load_scenario(path)
    res = scn.resolved
    file = str(path)
    for i, f in enumerate(scn.faults):
        if not isinstance(f, SENSOR_FAULTS):
            raise ConfigError(file, f"faults[{i}].kind", (
                f"{f.kind} needs the bench's simulated drives or bus; hil inject sends the "
                "stimulus only (sensor faults): run it with hil run --dut process"))
    if scn.calibrate is not None or res.profile is None:
        raise ConfigError(file, "calibrate", "a calibrating scenario needs the bench's "
                          "sweep first: run it with hil run --dut process")
    if res.closed_loop is not None:
        raise ConfigError(file, "rider", "a closed-loop rider reacts to the vehicle's "
                          "motion, which hil inject does not see: run it with hil run")
    rng = np.random.default_rng(scn.seed if seed is None else seed)
    _cal, rng_stim, _sim = rng.spawn(3)   # as hil run --dut process draws them
    stim = build_stimulus(scn, res.vehicle, res.profile, rng_stim)
    return InjectStream(stim.t_ns, stim.values, stim.frozen, stim.channels, file), res.vehicle


def recording_stream(path: str | Path, vehicle: VehicleConfig) -> InjectStream:
    """A recording CSV (``t_s`` and the vehicle's channels, docs/scenarios.md) as
    samples at the vehicle's ADC rate, each row at the tick nearest its own time.

    Raises:
        ConfigError: a bad recording (file, line and column), or rows the ADC rate
            cannot carry.
    """
    rec = read_recording_csv(path, vehicle)
    rate = vehicle.intent.rate_hz
    t_ns = sample_times_ns(rec.duration_s, rate)
    values, fresh = replay_values(rec, t_ns, rate, resample=False, file=str(path))
    frozen = np.zeros(len(t_ns), dtype=bool) if fresh is None else ~fresh
    return InjectStream(t_ns, values, frozen, tuple(vehicle.channels), str(path))


def inject_address(text: str, what: str) -> tuple[str, int]:
    """``HOST:PORT`` as (host, port).

    Raises:
        ConfigError: not ``HOST:PORT`` (naming ``what``: the option or the key).
    """
    try:
        return split_host_port(text)
    except ValueError as err:
        raise ConfigError(what, "", str(err)) from None


@dataclass(frozen=True)
class InjectSummary:
    """What :func:`send_stream` did: datagrams sent, samples not sent (stale), the
    latest a datagram left behind its time (s), the time covered (s), and whether
    it was stopped before the end."""

    sent: int
    frozen: int
    late_max_s: float
    elapsed_s: float
    interrupted: bool


def send_stream(stream: InjectStream, address: tuple[str, int], *,
                should_stop: Callable[[], bool] = lambda: False,
                progress: Callable[[float, int], None] | None = None,
                progress_every_s: float = 1.0) -> InjectSummary:
    """Send ``stream`` to ``address`` in wall-clock time (see the module docstring);
    ``progress(t_s, sent)`` about every ``progress_every_s``; ``should_stop``
    polled between samples. Sequence numbers start at 0 and count datagrams sent.

    Raises:
        OSError: the datagram could not be sent (no route, the address unusable).
    """
    family = socket.AF_INET6 if ":" in address[0] else socket.AF_INET
    sent = frozen = 0
    late_max_ns = 0
    next_report_ns = 0
    interrupted = False
    with socket.socket(family, socket.SOCK_DGRAM) as tx:
        start = time.monotonic_ns()
        for k in range(len(stream.t_ns)):
            due = start + int(stream.t_ns[k])
            while True:
                if should_stop():
                    interrupted = True
                    break
                now = time.monotonic_ns()
                if now >= due:
                    break
                time.sleep(min(due - now, 50_000_000) / NS_PER_S)
            if interrupted:
                break
            late_max_ns = max(late_max_ns, now - due)
            if stream.frozen[k]:
                frozen += 1
            else:
                tx.sendto(encode_datagram(sent & 0xFFFFFFFF, now,
                                          stream.values[k].tolist()), address)
                sent += 1
            if progress is not None and now - start >= next_report_ns:
                progress((now - start) / NS_PER_S, sent)
                next_report_ns += round(progress_every_s * NS_PER_S)
        elapsed = (time.monotonic_ns() - start) / NS_PER_S
    return InjectSummary(sent, frozen, late_max_ns / NS_PER_S, elapsed, interrupted)


__all__ = ["SENSOR_FAULTS", "InjectStream", "InjectSummary", "inject_address",
           "recording_stream", "scenario_stream", "send_stream"]
