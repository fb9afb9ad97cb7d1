"""A scenario's stimulus: the raw ADC samples the replay ADC feeds the controller.

:func:`build_stimulus` turns a scenario's ``input`` segments (or its
``replay`` recording), ``thumbs`` presses and sensor ``faults`` into arrays at
the ADC rate (``vehicle.intent.rate_hz``; sample k at ``(k * 1e9) // rate_hz``
ns, k = 0 .. while before ``duration_s``), all vectorised numpy.

Rules, per sample time t:

- before the first segment the rider is neutral (pressure 0, COP 0);
- a segment sets a target COP δ and pressure (fraction of the profile's
  ``p_max``): a posture's δ comes from the profile's β points
  (:func:`hil.riders.contact.posture_cop`), its pressure from ``POSTURE_PRESSURE`` unless given;
  ``neutral`` (and a ``channels``-only segment) is pressure 0 with the COP held;
- with ``ramp_s`` the COP and pressure blend linearly from the previous
  segment's target over ``ramp_s`` seconds (from zero pressure the COP starts
  at the target: only the pressure ramps);
- the rider model turns (COP, pressure, thumbs) into channel values; a
  segment's raw ``channels`` then replace those channels for the segment's
  whole span (no ramp);
- a ``replay`` recording delivers every row at the ADC tick nearest its own
  time (its first row at t = 0; :mod:`hil.scenario.replay_timing`), or, with
  ``replay_timing: resample``, is resampled by hold-last at the sample times;
- sensor faults act in ``[t_s, until_s)``: ``sensor_stuck`` holds the value
  of the first sample in the window, ``sensor_nan`` writes NaN,
  ``sensor_out_of_range`` writes its value, ``sensor_stale`` sets ``frozen``
  (the replay ADC keeps serving the last fresh sample).

:func:`sweep_recordings` makes Algorithm 1's neutral and maximum-press sweep
recordings from the same rider model.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from firmware_bridge.config import RiderProfile, VehicleConfig
from firmware_bridge.recording import Recording
from hil.riders.contact import RiderModel, RiderSpec, load_rider, posture_cop
from hil.scenario.faults import SensorNan, SensorOutOfRange, SensorStale, SensorStuck
from hil.scenario.replay_adc import ReplayAdc
from hil.scenario.replay_timing import replay_values
from hil.scenario.schema import POSTURE_PRESSURE, Scenario, Segment

NS_PER_S = 1_000_000_000
#: Algorithm 1's sweep: five postures out (spin CW … spin CCW) and back
SWEEP_POSTURES: tuple[str, ...] = (
    "spin_right", "turn_right", "forward", "turn_left", "spin_left",
    "spin_left", "turn_left", "forward", "turn_right", "spin_right",
)


@dataclass(frozen=True, eq=False)
class Stimulus:
    """The ADC samples of a run, plus what was asked of the rider (for reference).

    ``t_ns`` (T,) int64 sample times; ``values`` (T, n) float64 raw ADC units in
    ``channels`` order; ``frozen`` (T,) bool: sample not refreshed (stale
    sensor); ``cop`` (T,) requested δ, ``pressure`` (T,) requested pressure
    (fraction of p_max; both NaN for a replay), ``thumb_left`` / ``thumb_right``
    (T,) requested thumb presses (fractions of a full press).
    """

    t_ns: np.ndarray
    values: np.ndarray
    frozen: np.ndarray
    cop: np.ndarray
    pressure: np.ndarray
    thumb_left: np.ndarray
    thumb_right: np.ndarray
    channels: tuple[str, ...]

    def __len__(self) -> int:
        return int(self.t_ns.shape[0])

    def adc(self) -> ReplayAdc:
        """The replay ADC serving these samples (the controller's ADC seam)."""
        return ReplayAdc(self.channels, self.t_ns, self.values, self.frozen)


def sample_times_ns(duration_s: float, rate_hz: int) -> np.ndarray:
    """Sample deadlines ``(k * 1e9) // rate_hz`` ns for every k with a time before duration_s."""
    dur_ns = round(duration_s * NS_PER_S)
    n = -(-dur_ns * rate_hz // NS_PER_S)  # ceil: k * 1e9 // rate < dur_ns
    return (np.arange(n, dtype=np.int64) * NS_PER_S) // rate_hz


def _ns(t_s: float) -> int:
    return round(t_s * NS_PER_S)


def _span(t_ns: np.ndarray, t0_s: float, t1_s: float | None) -> slice:
    """Sample indices with t0 <= t < t1 (t1 None: to the end)."""
    lo = int(np.searchsorted(t_ns, _ns(t0_s), side="left"))
    hi = len(t_ns) if t1_s is None else int(np.searchsorted(t_ns, _ns(t1_s), side="left"))
    return slice(lo, hi)


def _targets(segs: Sequence[Segment], beta: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """Target COP and pressure per segment, index 0 being the neutral before the first."""
    cop, prs = [0.0], [0.0]
    for s in segs:
        if s.cop is not None:
            c, p = s.cop, float(s.pressure or 0.0)
        elif s.posture is not None and s.posture != "neutral":
            c = posture_cop(s.posture, beta)
            p = POSTURE_PRESSURE[s.posture] if s.pressure is None else s.pressure
        else:  # neutral or channels-only: no press, the COP stays where it was
            c, p = cop[-1], 0.0
        cop.append(c)
        prs.append(p)
    return np.asarray(cop), np.asarray(prs)


def timeline(segs: Sequence[Segment], t_ns: np.ndarray,
             beta: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """Requested COP δ and pressure (fraction of p_max) at each sample time (ns)."""
    b_c, b_p = _targets(segs, beta)
    starts = np.asarray([0] + [_ns(s.t_s) for s in segs], dtype=np.int64)
    ramps = np.asarray([0] + [_ns(s.ramp_s) for s in segs], dtype=np.int64)
    a_c = np.concatenate(([0.0], b_c[:-1]))
    a_p = np.concatenate(([0.0], b_p[:-1]))
    a_c = np.where(a_p == 0.0, b_c, a_c)  # from no press: only the pressure ramps
    j = np.searchsorted(starts[1:], t_ns, side="right")  # 0: before the first segment
    ramp = ramps[j]
    el = (t_ns - starts[j]).astype(np.float64)
    u = np.where(ramp > 0, np.clip(el / np.maximum(ramp, 1), 0.0, 1.0), 1.0)
    cop = a_c[j] + (b_c[j] - a_c[j]) * u
    prs = a_p[j] + (b_p[j] - a_p[j]) * u
    return cop, prs


def _thumbs(scn: Scenario, t_ns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    left = np.zeros(len(t_ns))
    right = np.zeros(len(t_ns))
    for th in scn.thumbs:
        sl = _span(t_ns, th.t_s, th.until_s)
        left[sl] = th.left
        right[sl] = th.right
    return left, right


def apply_sensor_faults(scn: Scenario, vehicle: VehicleConfig, t_ns: np.ndarray,
                        values: np.ndarray, frozen: np.ndarray, *,
                        stuck: dict[int, float] | None = None) -> None:
    """Apply the scenario's sensor faults in place (in file order).

    ``t_ns`` may be one block of the run's samples (:class:`StreamedStimulus`):
    ``stuck`` then carries each ``sensor_stuck`` fault's held value (fault index ->
    value) from the block holding the fault's first sample to the later ones."""
    adc = vehicle.adc
    held = {} if stuck is None else stuck
    for k, f in enumerate(scn.sensor_faults):
        sl = _span(t_ns, f.t_s, f.until_s)
        if sl.start >= sl.stop:
            continue
        if isinstance(f, SensorStale):
            frozen[sl] = True
            continue
        c = vehicle.channel_index(f.channel)
        if isinstance(f, SensorStuck):
            if k not in held:  # this block holds the window's first sample
                held[k] = float(values[sl.start, c])
            values[sl, c] = held[k]
        elif isinstance(f, SensorNan):
            values[sl, c] = np.nan
        elif isinstance(f, SensorOutOfRange):
            default = adc.max_value + 0.1 * (adc.max_value - adc.min_value)
            values[sl, c] = default if f.value is None else f.value


def _rider_values(scenario: Scenario, vehicle: VehicleConfig, profile: RiderProfile,
                  model: RiderModel, t_ns: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(values, cop, pressure, thumb left, thumb right) of the rider model at these
    sample times (the whole run or one block of it, in order: the model's noise
    draws go on where the last block stopped)."""
    tl, tr = _thumbs(scenario, t_ns)
    segs = scenario.input or []
    cop, prs = timeline(segs, t_ns, profile.beta)
    values = np.asarray(model.channels(cop, prs, tl, tr), dtype=np.float64)
    for i, seg in enumerate(segs):
        if seg.channels:
            end = segs[i + 1].t_s if i + 1 < len(segs) else None
            sl = _span(t_ns, seg.t_s, end)
            for name, v in seg.channels.items():
                values[sl, vehicle.channel_index(name)] = v
    return values, cop, prs, tl, tr


def build_stimulus(scenario: Scenario, vehicle: VehicleConfig, profile: RiderProfile,
                   rng: np.random.Generator) -> Stimulus:
    """Build the whole run's ADC samples for a loaded scenario.

    ``profile`` gives the β points of the postures (the nominal or the
    calibrated one); ``rng`` drives the rider model's noise (same seed, same
    arrays).

    Raises:
        ConfigError: the scenario's rider is unknown or bad.
    """
    t_ns = sample_times_ns(scenario.duration_s, vehicle.intent.rate_hz)
    n = len(t_ns)
    rec = scenario.resolved.recording
    if rec is not None:
        tl, tr = _thumbs(scenario, t_ns)
        values, fresh = replay_values(rec, t_ns, vehicle.intent.rate_hz,
                                      resample=scenario.replay_timing == "resample",
                                      file=scenario.resolved.replay_path or "recording")
        cop = np.full(n, np.nan)
        prs = np.full(n, np.nan)
    else:
        fresh = None
        model = RiderModel(vehicle, scenario.resolved.rider, rng, p_max=profile.p_max)
        values, cop, prs, tl, tr = _rider_values(scenario, vehicle, profile, model, t_ns)
    frozen = np.zeros(n, dtype=bool) if fresh is None else ~fresh  # a row once, at its tick
    apply_sensor_faults(scenario, vehicle, t_ns, values, frozen)
    return Stimulus(t_ns, values, frozen, cop, prs, tl, tr, tuple(vehicle.channels))


#: ADC samples generated at a time by :class:`StreamedStimulus` (55 s at 150 Hz)
STIM_BLOCK = 8192


class StreamedStimulus:
    """The same samples as :func:`build_stimulus` for a rider-model scenario (not a
    replay recording, which is held whole), made block by block as the run reads
    forward, so a long run holds :data:`STIM_BLOCK` samples, not all of them
    (docs/memory.md). Iterating gives ``(t_ns, values, frozen)`` per block, in order.

    Raises:
        ConfigError: the scenario's rider is unknown or bad.
    """

    def __init__(self, scenario: Scenario, vehicle: VehicleConfig, profile: RiderProfile,
                 rng: np.random.Generator, block: int = STIM_BLOCK) -> None:
        if scenario.resolved.recording is not None:
            raise ValueError("a replay recording is not streamed (use build_stimulus)")
        self.scenario, self.vehicle, self.profile = scenario, vehicle, profile
        self.model = RiderModel(vehicle, scenario.resolved.rider, rng, p_max=profile.p_max)
        dur_ns = round(scenario.duration_s * NS_PER_S)
        rate = vehicle.intent.rate_hz
        self.n = -(-dur_ns * rate // NS_PER_S)  # as sample_times_ns
        self.block = block
        self._stuck: dict[int, float] = {}

    def __iter__(self) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        rate = self.vehicle.intent.rate_hz
        for k0 in range(0, self.n, self.block):
            k = np.arange(k0, min(k0 + self.block, self.n), dtype=np.int64)
            t_ns = (k * NS_PER_S) // rate
            values = _rider_values(self.scenario, self.vehicle, self.profile, self.model,
                                   t_ns)[0]
            frozen = np.zeros(len(t_ns), dtype=bool)
            apply_sensor_faults(self.scenario, self.vehicle, t_ns, values, frozen,
                                stuck=self._stuck)
            yield t_ns, values, frozen


def sweep_recordings(vehicle: VehicleConfig, profile: RiderProfile,
                     rider: RiderSpec | str | Mapping[str, Any], rng: np.random.Generator,
                     neutral_s: float, segment_s: float) -> tuple[Recording, Recording]:
    """Algorithm 1's recordings from the synthetic rider, at the ADC rate.

    The neutral recording is ``neutral_s`` seconds relaxed (no press); the
    sweep is 10 segments of ``segment_s`` seconds with maximum press (pressure
    1.0 of p_max): spin_right, turn_right, forward, turn_left, spin_left and
    back (:data:`SWEEP_POSTURES`), each posture's COP from ``profile``'s β.
    Both start at t_s = 0 (seconds); values in ADC units, vehicle.channels order.

    Raises:
        ConfigError: unknown or bad rider.
    """
    rate = vehicle.intent.rate_hz
    spec = rider if isinstance(rider, RiderSpec) else load_rider(rider)
    model = RiderModel(vehicle, spec, rng, p_max=profile.p_max)
    t0 = sample_times_ns(neutral_s, rate)
    z = np.zeros(len(t0))
    neutral = Recording(t0 / NS_PER_S, tuple(vehicle.channels),
                        np.array(model.channels(z, z, z, z), dtype=np.float64))
    t1 = sample_times_ns(segment_s * len(SWEEP_POSTURES), rate)
    seg = np.minimum(t1 // _ns(segment_s), len(SWEEP_POSTURES) - 1)
    cops = np.asarray([posture_cop(p, profile.beta) for p in SWEEP_POSTURES])
    z1 = np.zeros(len(t1))
    sweep = Recording(t1 / NS_PER_S, tuple(vehicle.channels),
                      np.array(model.channels(cops[seg], np.ones(len(t1)), z1, z1),
                               dtype=np.float64))
    return neutral, sweep


__all__ = [
    "STIM_BLOCK",
    "SWEEP_POSTURES",
    "Stimulus",
    "StreamedStimulus",
    "apply_sensor_faults",
    "build_stimulus",
    "sample_times_ns",
    "sweep_recordings",
    "timeline",
]
