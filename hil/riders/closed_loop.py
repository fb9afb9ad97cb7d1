"""The closed-loop rider: sees the pose and the course, drives round it.

Each intent tick (the ADC rate, 150 Hz) :class:`ClosedLoopAdc` produces one
ADC sample from a rider who:

1. **perceives** the vehicle's pose and speed (from :class:`hil.sim.plant.Plant`)
   ``reaction_delay_s`` late (a delay line of perceptions);
2. **corrects intermittently** (Craik 1947, as confirmed by Miall, Weir & Stein
   1993; the refractory duration of sustained control of a first-order system,
   Loram et al. 2012): it decides a new wish (v*, ω*) only every
   ``refractory_s`` and holds it in between;
3. **decides** (v*, ω*) by preview steering, the comfort speed law and practice
   (:class:`hil.riders.pursuit.PathFollower`). After the end of the centreline
   (the last circuit's finish) it lets go (neutral);
4. **turns (v*, ω*) into an input** through its *own* model of the input
   device: for the torso bar the intent law's inverse with the β points the
   rider believes in (the postures it made in its calibration sweep; with
   ``beta_error`` added, and with ``swap_turns`` its turn-left and turn-right
   postures exchanged) and its belief ``gain_belief`` of k1, k2: pressure
   ``P = v*/k1 + |ω*|/k2`` (at least 1.05·p_neutral: the rider knows a light
   touch does not move the vehicle; at most the press at which the law
   saturates), blend fraction ``c = (|ω*|/k2)/P`` placed on the turn band's
   raised cosine; with ω* = 0 the middle of the forward band. For the joystick:
   ``x = ω*/ω_max``, ``y = v*/v_max`` (scaled into the unit circle), past the
   dead zone it knows of;
5. reaches that posture with **motor noise** drawn once per correction
   (``cop_noise`` and ``deflection_noise`` constant, ``pressure_noise`` ∝ the
   press: signal-dependent) through a **first-order neuromuscular lag**
   (``trunk_lag_s`` for the torso, ``hand_lag_s`` for the joystick);
6. its posture becomes ADC values: through the contact model of its body
   (:class:`hil.riders.contact.RiderModel`) for the torso bar; the stick's two
   potentiometers (``centre + d·(full − centre)`` plus ``joystick_adc_noise``)
   for the joystick, the torso bar then carrying the relaxed lean.

The rider stands neutral until ``start_after_s`` (the drives' start-up and the
start interlock's hold), then drives. Its parameters live in
``hil/riders/riders.yaml`` (section ``control``: defaults, each parameter's
source or status under ``sources``); any can be given in a scenario's
``rider: {closed_loop: {...}}``.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from typing import Literal

import numpy as np

from firmware_bridge.adc import AdcSample, AdcSource
from firmware_bridge.clock import NS_PER_S
from firmware_bridge.config import RiderProfile, VehicleConfig
from firmware_bridge.errors import ConfigError
from hil.riders.contact import RiderModel, RiderSpec
from hil.riders.control import ControlParams
from hil.riders.pursuit import PathFollower
from hil.sim.course import Course
from hil.sim.plant import Plant

#: the rider presses at least this much above the neutral threshold to move at all
_PAST_NEUTRAL = 1.05


# -- the rider's internal models of the input devices -----------------------------------


class TorsoInverse:
    """The rider's model of the torso intent law: (v*, ω*) → (COP δ, pressure fraction)."""

    def __init__(self, vehicle: VehicleConfig, beta: list[float], p_max: float,
                 params: ControlParams) -> None:
        cal = params.calibration
        self.beta = [b + e for b, e in zip(beta, cal.beta_error, strict=True)]
        self.k1 = vehicle.intent.k1_mps_per_unit * cal.gain_belief
        self.k2 = vehicle.intent.k2_radps_per_unit * cal.gain_belief
        self.p_max = p_max
        #: the press at which the law saturates (v_m = v_max or ω_m = ω_max): nobody
        #: presses harder than what still changes the command
        self.p_cap = min(p_max, max(vehicle.limits.v_max_mps / self.k1,
                                    vehicle.limits.omega_max_radps / self.k2))
        self.p_min = _PAST_NEUTRAL * vehicle.intent.p_neutral
        self.swap = cal.swap_turns

    def __call__(self, v: float, w: float) -> tuple[float, float]:
        b1, b2, b3, b4 = self.beta
        if v <= 0.0 and w == 0.0:
            return (b2 + b3) / 2.0, 0.0
        aw = abs(w)
        if aw == 0.0:  # straight on: the middle of the forward band, no ω asked
            p = max(v / self.k1, self.p_min)
            return (b2 + b3) / 2.0, min(p, self.p_cap) / self.p_max
        p = max(v, 0.0) / self.k1 + aw / self.k2
        c = (aw / self.k2) / p
        p = max(p, self.p_min)
        left = (w > 0.0) != self.swap
        if left:  # [β3, β4): v = v_m(1 − c), ω = ω_m·c
            u = math.acos(1.0 - 2.0 * c) / math.pi
            cop = b3 + u * (b4 - b3)
        else:  # [β1, β2): v = v_m·c', ω = −ω_m(1 − c')
            u = math.acos(1.0 - 2.0 * (1.0 - c)) / math.pi
            cop = b1 + u * (b2 - b1)
        return cop, min(p, self.p_cap) / self.p_max


class JoystickInverse:
    """The rider's model of the joystick: (v*, ω*) → (x, y) deflections."""

    def __init__(self, vehicle: VehicleConfig, params: ControlParams) -> None:
        joy = vehicle.joystick
        assert joy is not None
        g = params.calibration.gain_belief
        self.v_max = joy.v_max_mps * g
        self.w_max = joy.omega_max_radps * g
        self.dz = joy.dead_zone
        self.swap = params.calibration.swap_turns

    def __call__(self, v: float, w: float) -> tuple[float, float]:
        x, y = w / self.w_max, max(v, 0.0) / self.v_max
        r = math.hypot(x, y)
        if r < 1e-9:
            return 0.0, 0.0
        if r > 1.0:
            x, y, r = x / r, y / r, 1.0
        k = (self.dz + r * (1.0 - self.dz)) / r
        return (-x if self.swap else x) * k, y * k


# -- the ADC source ------------------------------------------------------------------------


class OneSampleContact:
    """:meth:`hil.riders.contact.RiderModel.channels` for one sample, no thumbs, in plain floats
    (the closed loop calls it every intent tick; the array form costs ~10x more).
    Same formulas, same noise draws from the model's generator; equal to it within
    one ADC step (pinned by a test)."""

    def __init__(self, model: RiderModel) -> None:
        self.model = model
        self._x = model._x.tolist()
        self._two_sigma2 = 2.0 * model.rider.contact_sigma_m ** 2
        self._tab_cop = model._cop_tab
        self._tab_x = model._x_tab
        self._idx = model._sensor_idx.tolist()
        self._col = model._sensor_col.tolist()
        self._sens = model.sensitivity.tolist()
        base = [model.zero_offset_adc] * model.n_channels
        for j, i in enumerate(self._idx):
            base[i] += self._sens[j] * model.rider.baseline_adc
        self._base = base
        self._noise = model.rider.noise_std_adc
        self._p_max = model.p_max

    def values(self, cop: float, pressure: float) -> list[float]:
        """Raw ADC values (vehicle.channels order) for COP δ* and pressure fraction."""
        xc = float(np.interp(cop, self._tab_cop, self._tab_x))
        logg = [-((x - xc) * (x - xc)) / self._two_sigma2 for x in self._x]
        mx = max(logg)
        amp = max(0.0, pressure) * self._p_max
        blob = [math.exp(lg - mx) * amp for lg in logg]
        out = list(self._base)
        col, sens = self._col, self._sens
        for j, i in enumerate(self._idx):
            out[i] += blob[col[j]] * sens[j]
        if self._noise > 0.0:
            noise = self.model.rng.normal(0.0, self._noise, size=(1, len(out)))[0].tolist()
            out = [v + e for v, e in zip(out, noise, strict=True)]
        return self.quantise(out)

    def quantise(self, values: list[float]) -> list[float]:
        """:meth:`hil.riders.contact.RiderModel.quantise` on a list (same float operations)."""
        adc = self.model.vehicle.adc
        lo, hi, lsb = adc.min_value, adc.max_value, adc.lsb
        out = []
        for v in values:
            q = round((v - lo) / lsb) * lsb + lo
            out.append(lo if q < lo else min(q, hi))
        return out



class ClosedLoopAdc(AdcSource):
    """An :class:`AdcSource` whose samples come from a closed-loop rider (module docstring).

    Args:
        vehicle, profile: the configuration (the profile's P_max scales the body's press).
        body: the rider's body (contact model parameters).
        params: its control parameters.
        course: the course to drive.
        believed_beta: the β points the rider believes in (its calibration postures).
        rng: the only source of noise.
        interface: ``torso`` or ``joystick``.

    Call :meth:`bind` with the rig's plant before the first read; :meth:`close`
    lets go of the plant and of ``on_done``. It measures nothing (its
    :meth:`~firmware_bridge.adc.AdcSource.figures` are empty). It knows its sample
    times ahead (one every ``1 / intent.rate_hz``).
    """

    knows_sample_times = True

    def __init__(self, vehicle: VehicleConfig, profile: RiderProfile, body: RiderSpec,
                 params: ControlParams, course: Course, believed_beta: list[float],
                 rng: np.random.Generator, interface: Literal["torso", "joystick"]) -> None:
        self.channels = tuple(vehicle.channels)
        self.vehicle = vehicle
        self.params = params
        self.interface = interface
        rng_adc, self._rng = rng.spawn(2)
        self.model = RiderModel(vehicle, body, rng_adc, p_max=profile.p_max)
        self._contact = OneSampleContact(self.model)
        self.follower = PathFollower(course, vehicle, params)
        rate = vehicle.intent.rate_hz
        self._rate = rate
        dt = 1.0 / rate
        #: the plant's (x_m, y_m, heading_rad, v_mps) as the rider perceives it, late
        self._delay: deque[tuple[float, float, float, float]] = deque(
            maxlen=max(1, round(params.reaction_delay_s * rate)) + 1)
        self._start_ns = round(params.start_after_s * NS_PER_S)
        if interface == "torso":
            self._inverse: Callable[[float, float], tuple[float, float]] = TorsoInverse(
                vehicle, believed_beta, profile.p_max, params)
            lag = params.trunk_lag_s
            noise = (params.cop_noise, params.pressure_noise)
            self._posture = [self._inverse(0.0, 0.0)[0], 0.0]
        else:
            if vehicle.joystick is None:
                raise ConfigError(vehicle.name, "joystick", "the vehicle has no joystick "
                                  "section (joystick channels missing)")
            self._inverse = JoystickInverse(vehicle, params)
            lag = params.hand_lag_s
            noise = (params.deflection_noise, params.deflection_noise)
            joy = vehicle.joystick
            self._ix = vehicle.channel_index(joy.x.channel)
            self._iy = vehicle.channel_index(joy.y.channel)
            self._axes = ((joy.x.centre_value, joy.x.full_value - joy.x.centre_value),
                          (joy.y.centre_value, joy.y.full_value - joy.y.centre_value))
            self._posture = [0.0, 0.0]
        self._a = 1.0 - math.exp(-dt / lag)
        self._noise_in = noise
        #: the intermittent controller: the next correction's time, the held target
        self._next_ns = 0
        self._refractory_ns = round(params.refractory_s * NS_PER_S)
        self._held: tuple[float, float] = (self._posture[0], 0.0)
        self._held_vw = (0.0, 0.0)
        self._plant: Plant | None = None
        self._on_done: Callable[[], None] | None = None
        self._k = 0
        self._latest: AdcSample | None = None
        self.finished_ns: int | None = None
        #: per sample: t_s, wanted v and ω, input target (2), posture (2)
        self.log: list[tuple[float, float, float, float, float, float, float]] = []

    def bind(self, plant: Plant, on_done: Callable[[], None] | None = None) -> None:
        """Attach the plant whose pose the rider sees; ``on_done`` is called once the
        rider has finished the lap and the vehicle is still (e.g. a scheduler's stop)."""
        self._plant = plant
        self._on_done = on_done

    def _release(self) -> None:
        """Unbind the plant and ``on_done`` (a closed rider stops nothing any more)."""
        self._plant = None
        self._on_done = None

    def _sample_ns(self, k: int) -> int:
        return (k * NS_PER_S) // self._rate

    def next_sample_ns(self, after_ns: int) -> int:
        """The rider's first sample time after ``after_ns`` (one every 1/rate_hz)."""
        k = -((-(after_ns + 1) * self._rate) // NS_PER_S)  # smallest k: t_k >= after + 1
        return self._sample_ns(max(k, 0))

    def read(self, now_ns: int) -> AdcSample | None:
        """The newest sample at or before ``now_ns``; the rider acts once per sample time."""
        while self._sample_ns(self._k) <= now_ns:
            self._latest = self._step(self._sample_ns(self._k))
            self._k += 1
        return self._latest

    def _step(self, t_ns: int) -> AdcSample:
        plant = self._plant
        if plant is None:
            raise RuntimeError("ClosedLoopAdc: no plant (bind(plant) not called, or closed)")
        self._delay.append((plant.x_m, plant.y_m, plant.heading_rad, plant.v_mps))
        x, y, h, v_now = self._delay[0]
        if t_ns < self._start_ns:
            v, w = 0.0, 0.0
            ta, tb = (self._posture[0], 0.0) if self.interface == "torso" else (0.0, 0.0)
        else:
            if t_ns >= self._next_ns:  # a correction: decide, then hold for the refractory
                self._next_ns = t_ns + self._refractory_ns
                self._held_vw = self.follower.command(x, y, h, v_now)
                self._held = self._noisy(self._inverse(*self._held_vw))
            v, w = self._held_vw
            ta, tb = self._held
            if self.follower.finished:
                ta, tb = (ta, 0.0) if self.interface == "torso" else (0.0, 0.0)
        target = (ta, tb)
        a = self._a
        pa, pb = self._posture
        pa += a * (ta - pa)
        pb += a * (tb - pb)
        self._posture = [pa, pb]
        self.log.append((t_ns / NS_PER_S, v, w, target[0], target[1], pa, pb))
        values = self._channels(pa, pb)
        if self.follower.finished and self.finished_ns is None:
            self.finished_ns = t_ns
        if (self._on_done is not None and self.finished_ns is not None
                and abs(plant.v_mps) < 1e-3 and abs(plant.omega_radps) < 1e-3
                and t_ns - self.finished_ns > NS_PER_S // 2):
            self._on_done()
            self._on_done = None
        return AdcSample(t_ns, values)

    def _noisy(self, target: tuple[float, float]) -> tuple[float, float]:
        """The posture the rider reaches for a target: motor noise about it (COP or
        deflection: constant; the press: ∝ the press, signal-dependent)."""
        n0, n1 = self._noise_in
        rng = self._rng
        ta, tb = target
        if n0 > 0.0:
            ta += rng.normal(0.0, n0)
        if n1 > 0.0 and (self.interface == "joystick" or tb > 0.0):
            tb += rng.normal(0.0, n1 * (tb if self.interface == "torso" else 1.0))
        return ta, tb

    def _channels(self, pa: float, pb: float) -> tuple[float, ...]:
        if self.interface == "torso":
            cop = -1.0 if pa < -1.0 else (1.0 if pa > 1.0 else pa)  # noqa: FURB136
            return tuple(self._contact.values(cop, max(pb, 0.0)))
        row = self._contact.values(0.0, 0.0)
        for idx, d, (centre, span) in ((self._ix, pa, self._axes[0]),
                                       (self._iy, pb, self._axes[1])):
            d = -1.0 if d < -1.0 else (1.0 if d > 1.0 else d)  # noqa: FURB136
            noise = self._rng.normal(0.0, self.params.joystick_adc_noise) if (
                self.params.joystick_adc_noise > 0.0) else 0.0
            row[idx] = centre + d * span + noise
        return tuple(self._contact.quantise(row))


__all__ = ["ClosedLoopAdc", "JoystickInverse", "OneSampleContact", "TorsoInverse"]
