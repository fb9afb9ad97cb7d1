"""The controller's safety invariants restated as a second specification (the limits declared
independently of the vehicle file, as opendbc's safety tests do), the case strategies
that drive a controller through them, and the invariant checker; used by the property
tests (tests/firmware_bridge/test_controller_properties.py) and the stateful machine
(tests/firmware_bridge/test_controller_stateful.py)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from hypothesis import strategies as st

from firmware_bridge.can.odrive.codec import AxisState
from firmware_bridge.clock import SimClock
from firmware_bridge.config import load_vehicle_and_profile
from firmware_bridge.controller import Transition
from firmware_bridge.intent_trigger import add_intent_task
from firmware_bridge.scheduler import Scheduler
from firmware_bridge.states import ControllerState as S
from hil.dut.rig import Rig, TimedAction
from hil.riders.contact import RiderModel, load_rider
from hil.scenario.replay_adc import ReplayAdc, sample_times_ns

# -- the second specification: limits restated (docs/design.md, the reference vehicle) -----
V_MAX_MPS = 1.5

V_BACK_MAX_MPS = 0.7

OMEGA_MAX_RADPS = 1.178  # 4.124 / 3.5

A_MAX_MPS2 = 1.5

ALPHA_MAX_RADPS2 = 4.5

A_EMERGENCY_MPS2 = 3.0

ALPHA_EMERGENCY_RADPS2 = 9.0

WHEEL_RADIUS_M = 0.152

TRACK_M = 0.548

GEAR_RATIO = 12.64

MOTOR_RPM_MAX = 1200.0

WHEEL_MAX_RADPS = MOTOR_RPM_MAX / GEAR_RATIO * 2.0 * math.pi / 60.0

P_NEUTRAL = 700.0

K1_MPS_PER_UNIT = 0.000625

NEUTRAL_HOLD_S = 1.0

STALE_SAMPLE_S = 0.02

THUMB_THRESHOLD = 1500.0

THUMB_FULL_PRESS = 4000.0

THUMB_DEBOUNCE_S = 0.05

STANDSTILL_V_MPS = 0.05

STANDSTILL_OMEGA_RADPS = 0.1

ADC_MIN, ADC_MAX, ADC_SATURATION = 0.0, 5000.0, 4990.0

INTENT_HZ = 150

MOTION_HZ = 500

HEARTBEAT_PERIOD_S = 0.1

FEEDBACK_TIMEOUT_S = 0.05

COMMAND_WATCHDOG_S = 0.1

NS = 1_000_000_000

T_NS = NS // MOTION_HZ  # 2 ms exactly

DT = T_NS / NS

HOLD_NS = round(NEUTRAL_HOLD_S * NS)

STALE_NS = round(STALE_SAMPLE_S * NS)

DEBOUNCE_NS = round(THUMB_DEBOUNCE_S * NS)

#: the intent step runs on each sample, at most this often (intent.max_rate_hz)
MAX_RATE_HZ = 200

#: the ADC delivers at the vehicle's sample rate (intent.rate_hz): each sample is an intent step
ADC_HZ = INTENT_HZ

EPS = 1e-9  # m/s, rad/s: float rounding only (one accel step is 3e-3 m/s)

REL = 1e-9  # relative slack on step counts: a float quotient just above an integer

STOPPING = (int(S.FAULT), int(S.ESTOP))

MOVING = (int(S.READY), int(S.DRIVING))

WATCHING = (int(S.WAIT_NEUTRAL), int(S.READY), int(S.DRIVING), int(S.CALIBRATING))

IDLE = int(AxisState.IDLE)

VEHICLE, PROFILE = load_vehicle_and_profile("qolo")

CH = VEHICLE.channels

FSR_IDX = [VEHICLE.channel_index(c.channels[0]) for c in VEHICLE.sensors.columns]

THUMB_L = VEHICLE.channel_index(VEHICLE.sensors.thumbs.left)

THUMB_R = VEHICLE.channel_index(VEHICLE.sensors.thumbs.right)

RIDER = RiderModel(VEHICLE, load_rider("nominal"), np.random.default_rng(0),
                   p_max=PROFILE.p_max)

SENSOR_VALUE_FAULTS = {"sensor_nan": math.nan, "sensor_high": 6000.0, "sensor_low": -50.0,
                       "sensor_saturated": 4995.0}

DRIVE_FAULTS = {"drive_silent": "silent", "drive_error": "error",
                "drive_no_feedback": "no_feedback"}

FAULT_KINDS = [*SENSOR_VALUE_FAULTS, "sensor_stale", *DRIVE_FAULTS, "can_send_failure",
               "estop"]

# -- generated cases ---------------------------------------------------------------------
MAX_PRESSURE_FRACTION = 1.4  # of p_max 3000: P up to 4200 > 2400 (v_m saturates at v_max)

@dataclass(frozen=True)
class Segment:
    dur_ms: int
    pressure: float  # fraction of p_max
    cop: float
    thumb_l: float  # fraction of thumb_full_press
    thumb_r: float

@dataclass(frozen=True)
class Fault:
    kind: str
    t0_ms: int  # even: on a motion tick
    t1_ms: int | None  # None: until the end
    side: str = "left"
    channel: int = 0

@dataclass(frozen=True)
class Case:
    segments: tuple[Segment, ...]
    duration_ms: int
    fault: Fault | None
    resets_ms: tuple[int, ...]  # multiples of 10 ms
    seed: int

_thumb = st.one_of(st.just(0.0), st.just(0.0), st.floats(0.25, 1.0))

_pressure = st.one_of(st.just(0.0), st.floats(0.0, 0.3), st.floats(0.2, MAX_PRESSURE_FRACTION))

def _segment(min_ms: int, max_ms: int) -> st.SearchStrategy[Segment]:
    return st.builds(Segment, st.integers(min_ms, max_ms), _pressure, st.floats(-1.0, 1.0),
                     _thumb, _thumb)

_NEUTRAL = Segment(1, 0.0, 0.0, 0.0, 0.0)

@st.composite
def _fault(draw: st.DrawFn, t_lo_ms: int, t_hi_ms: int) -> Fault:
    kind = draw(st.sampled_from(FAULT_KINDS))
    t0 = 2 * draw(st.integers(t_lo_ms // 2, t_hi_ms // 2))
    length = draw(st.one_of(st.none(), st.integers(1, 400)))
    t1 = None if length is None else t0 + 2 * length
    return Fault(kind, t0, t1, draw(st.sampled_from(["left", "right"])),
                 draw(st.integers(0, len(CH) - 1)))

@st.composite
def riding_cases(draw: st.DrawFn) -> Case:
    """Power-up (neutral, or leaning / thumbs for a while), then free riding; maybe a fault."""
    duration = 2200
    first = draw(st.one_of(st.builds(Segment, st.integers(1150, 1400), st.just(0.0),
                                     st.floats(-1, 1), st.just(0.0), st.just(0.0)),
                           _segment(20, 1100)))
    rest = draw(st.lists(_segment(10, 400), min_size=1, max_size=10))
    fault = draw(st.one_of(st.none(), st.none(), _fault(100, duration - 50)))
    return Case((first, *rest), duration, fault, (), draw(st.integers(0, 2**31)))

@st.composite
def fault_reset_cases(draw: st.DrawFn) -> Case:
    """A fault early on, reset requests at random times, a rider who may or may not be neutral."""
    duration = 1800
    lead = draw(st.one_of(st.just(_NEUTRAL), _segment(20, 600)))
    rest = draw(st.lists(st.one_of(st.just(_NEUTRAL), _segment(10, 400)), min_size=1,
                         max_size=8))
    fault = draw(_fault(100, 700))
    resets = draw(st.lists(st.integers(1, duration // 10 - 1), max_size=6, unique=True))
    return Case((lead, *rest), duration, fault, tuple(10 * r for r in sorted(resets)),
                draw(st.integers(0, 2**31)))

# -- running one case --------------------------------------------------------------------
@dataclass
class Trace:
    case: Case
    rows: dict[str, np.ndarray]
    transitions: list[Transition]
    requests: list[tuple[int, bool, bool, float, float]]  # t_ns, ok, latched before, v, ω
    t_samples: np.ndarray
    values: np.ndarray
    src: np.ndarray  # per sample index: the sample actually returned (frozen faults)
    intent_t: np.ndarray = field(default_factory=lambda: np.empty(0, np.int64))

def build_stimulus(case: Case) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    end_ns = case.duration_ms * 1_000_000
    t = sample_times_ns(ADC_HZ, end_ns + 10 * T_NS)
    n = t.size
    pr, cop, tl, tr = (np.zeros(n) for _ in range(4))
    i = 0
    segs = list(case.segments)
    for k, sgm in enumerate(segs):
        j = n if k == len(segs) - 1 else min(n, i + sgm.dur_ms * ADC_HZ // 1000)
        pr[i:j], cop[i:j], tl[i:j], tr[i:j] = sgm.pressure, sgm.cop, sgm.thumb_l, sgm.thumb_r
        i = j
        if i >= n:
            break
    RIDER.rng = np.random.default_rng(case.seed)
    values = RIDER.channels(cop, pr, tl, tr)
    frozen = np.zeros(n, dtype=bool)
    f = case.fault
    if f is not None:
        a = np.searchsorted(t, f.t0_ms * 1_000_000)
        b = n if f.t1_ms is None else np.searchsorted(t, f.t1_ms * 1_000_000)
        if f.kind in SENSOR_VALUE_FAULTS:
            values[a:b, f.channel] = SENSOR_VALUE_FAULTS[f.kind]
        elif f.kind == "sensor_stale":
            frozen[a:b] = True
    return t, values, frozen

def intent_times(t_samples: np.ndarray, src: np.ndarray, end_ns: int) -> np.ndarray:
    """When the sample-driven intent step runs before ``end_ns`` (its rules restated,
    for samples at the vehicle's rate): at every sample taken (not frozen); after one,
    with none newer, at the first instant it is stale (its time + STALE_NS + 1 ns), then
    every 1/INTENT_HZ until the next sample is taken."""
    taken = t_samples[src == np.arange(src.size)]
    taken = taken[taken < end_ns]
    out: list[int] = []
    for a, b in zip(taken, [*taken[1:], end_ns], strict=True):
        out.append(int(a))
        w = int(a) + STALE_NS + 1
        while w < b:
            out.append(w)
            w += NS // INTENT_HZ
    return np.asarray(out, dtype=np.int64)

def run_case(case: Case) -> Trace:
    t, values, frozen = build_stimulus(case)
    adc = ReplayAdc(CH, t, values, frozen)
    sched = Scheduler(SimClock())
    rig = Rig(VEHICLE, PROFILE, adc, sched)
    c, sims = rig.controller, rig.sims
    assert sims is not None
    f = case.fault
    if f is not None:
        t0, t1 = f.t0_ms * 1_000_000, None if f.t1_ms is None else f.t1_ms * 1_000_000
        acts: list[TimedAction] = []
        if f.kind in DRIVE_FAULTS:
            kind, side = DRIVE_FAULTS[f.kind], f.side

            def on() -> None:
                sims.set_fault(kind, side)

            def off() -> None:
                sims.clear_fault(kind, side)
            acts.append(TimedAction(t0, f.kind, on))
            if t1 is not None:
                acts.append(TimedAction(t1, "clear", off))
        elif f.kind == "can_send_failure":
            acts.append(TimedAction(t0, f.kind, lambda: setattr(rig.link_bus, "failing", True)))
            if t1 is not None:
                acts.append(TimedAction(t1, "clear",
                                        lambda: setattr(rig.link_bus, "failing", False)))
        elif f.kind == "estop":
            acts.append(TimedAction(t0, f.kind, lambda: c.estop(t0)))
        rig.add_actions(acts)
    rows: list[tuple[float, ...]] = []
    left, right = sims.left, sims.right

    def record(now: int) -> None:
        cmd = c.cmd
        rows.append((now, int(c.state), c.v_ref_mps, c.omega_ref_radps, cmd.v_mps,
                     cmd.omega_radps, cmd.left_radps, cmd.right_radps, float(c.gate_open),
                     float(c.latch.latched), left.vel_turns_s, right.vel_turns_s,
                     left.axis_state, right.axis_state))

    requests: list[tuple[int, bool, bool, float, float]] = []
    reset_at = {r * 1_000_000 for r in case.resets_ms}

    def resets(now: int) -> None:
        if now in reset_at:
            latched, v, w = c.latch.latched, c.cmd.v_mps, c.cmd.omega_radps
            requests.append((now, c.request_reset(now), latched, v, w))

    if rig._actions:
        sched.add_task("faults", MOTION_HZ, rig._fault_task, order=5)
    sims.add_to(sched, order=10)
    add_intent_task(sched, c, order=20)
    if reset_at:
        sched.add_task("reset", 100, resets, order=25)
    sched.add_task("motion", MOTION_HZ, c.motion_task, order=30)
    sched.add_task("record", MOTION_HZ, record, order=40)
    end_ns = case.duration_ms * 1_000_000
    try:
        sched.run(end_ns)
    finally:
        rig.shutdown(end_ns)
    arr = np.array(rows, dtype=float)
    names = ("t", "state", "vref", "wref", "v", "w", "wl", "wr", "gate", "latched",
             "simvl", "simvr", "siml", "simr")
    cols = {n: arr[:, i] for i, n in enumerate(names)}
    cols["t"] = np.array([r[0] for r in rows], dtype=np.int64)
    cols["state"] = cols["state"].astype(int)
    src = np.arange(t.size)
    src = np.maximum.accumulate(np.where(frozen, -1, src))
    return Trace(case, cols, list(c.transitions), requests, t, values, src,
                 intent_times(t, src, end_ns))

# -- the independent view of the stimulus ------------------------------------------------
@dataclass
class Seen:
    """What the controller should see at each intent tick (computed from the arrays)."""

    t: np.ndarray
    healthy: np.ndarray
    neutral: np.ndarray
    released: np.ndarray
    thumb_held: np.ndarray  # some thumb above threshold at every tick for the debounce time
    bad_value: np.ndarray  # the newest sample has a NaN / out-of-range / saturated value
    stale: np.ndarray

def sample_at(tr: Trace, t_ns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(index of the sample returned at t_ns or -1, its healthy-value flag)."""
    i = np.searchsorted(tr.t_samples, t_ns, side="right") - 1
    j = np.where(i >= 0, tr.src[np.maximum(i, 0)], -1)
    vals = tr.values[np.maximum(j, 0)]
    ok_vals = np.all((vals >= ADC_MIN) & (vals < ADC_SATURATION), axis=1) & (j >= 0)
    return j, ok_vals

def seen(tr: Trace) -> Seen:
    t = tr.intent_t
    j, ok_vals = sample_at(tr, t)
    age = t - tr.t_samples[np.maximum(j, 0)]
    stale = (j < 0) | (age > STALE_NS)
    healthy = ok_vals & ~stale
    vals = tr.values[np.maximum(j, 0)]
    p = np.max(np.maximum(vals[:, FSR_IDX], 0.0), axis=1)
    neutral = healthy & (p < P_NEUTRAL)
    thumbs_up = vals[:, [THUMB_L, THUMB_R]] > THUMB_THRESHOLD
    released = neutral & ~thumbs_up.any(axis=1)
    held = np.zeros(t.size, dtype=bool)
    for side in (0, 1):
        up = thumbs_up[:, side] & healthy
        since = np.full(t.size, -1, dtype=np.int64)
        start = -1
        for k in range(t.size):
            if up[k]:
                if start < 0:
                    start = int(t[k])
                since[k] = start
            else:
                start = -1
        held |= up & (since >= 0) & (t - since >= DEBOUNCE_NS)
    return Seen(t, healthy, neutral, released, held, ~ok_vals & (j >= 0), stale)

# -- the checks --------------------------------------------------------------------------
def _n_ticks(v: float, w: float, a: float, alpha: float) -> int:
    """Ticks a stop from (v, ω) takes: ceil(max(|v|/(a·T), |ω|/(α·T))), one more when the
    quotient is (within float rounding) an integer, as the remainder may be 1e-17 over."""
    q = max(abs(v) / (a * DT), abs(w) / (alpha * DT))
    return math.floor(q * (1.0 + REL)) + 1 if q > 0 else 0

def check_limits(r: dict[str, np.ndarray]) -> None:
    v, w = r["v"], r["w"]
    assert v.max(initial=0.0) <= V_MAX_MPS + EPS
    assert v.min(initial=0.0) >= -V_BACK_MAX_MPS - EPS
    assert np.abs(w).max(initial=0.0) <= OMEGA_MAX_RADPS + EPS
    assert np.abs(r["wl"]).max(initial=0.0) <= WHEEL_MAX_RADPS + EPS
    assert np.abs(r["wr"]).max(initial=0.0) <= WHEEL_MAX_RADPS + EPS
    em = np.isin(r["state"][1:], STOPPING)
    dv, dw = np.abs(np.diff(v)), np.abs(np.diff(w))
    bound_v = np.where(em, A_EMERGENCY_MPS2, A_MAX_MPS2) * DT * (1 + REL) + EPS
    bound_w = np.where(em, ALPHA_EMERGENCY_RADPS2, ALPHA_MAX_RADPS2) * DT * (1 + REL) + EPS
    bad = np.flatnonzero((dv > bound_v) | (dw > bound_w))
    assert bad.size == 0, f"accel bound broken at t={r['t'][bad[0] + 1]} ns"

def check_gate(tr: Trace, sn: Seen) -> None:
    r = tr.rows
    vref, gate, v, w = r["vref"], r["gate"], r["v"], r["w"]
    neg = np.flatnonzero(vref < -EPS)
    assert np.all(gate[neg] == 1.0), "negative v_ref while the gate is closed"
    # the intent tick each row's reference came from: the latest at or before the row
    k = np.searchsorted(sn.t, r["t"], side="right") - 1
    assert np.all(sn.thumb_held[k[neg]]), "negative v_ref without a debounced thumb press"
    closed_rev = np.flatnonzero((gate[1:] == 0.0) & (v[1:] < -EPS)) + 1
    assert np.all(v[closed_rev] >= v[closed_rev - 1] - EPS), "reverse grew while gate closed"
    opened = np.flatnonzero((gate[1:] == 1.0) & (gate[:-1] == 0.0)) + 1
    for i in opened:
        assert abs(v[i - 1]) < STANDSTILL_V_MPS and abs(w[i - 1]) < STANDSTILL_OMEGA_RADPS, (
            f"gate opened at speed at t={r['t'][i]}")

def check_release(tr: Trace, sn: Seen) -> None:
    r = tr.rows
    t, v, w = r["t"], r["v"], r["w"]
    rel = sn.released
    starts = np.flatnonzero(rel & ~np.concatenate(([False], rel[:-1])))
    for k in starts:
        k_end = k
        while k_end + 1 < rel.size and rel[k_end + 1]:
            k_end += 1
        run_end_ns = sn.t[k_end + 1] if k_end + 1 < sn.t.size else None
        j0 = int(np.searchsorted(t, sn.t[k]))
        if j0 >= t.size:
            continue
        v0, w0 = (v[j0 - 1], w[j0 - 1]) if j0 > 0 else (0.0, 0.0)
        jz = j0 + max(_n_ticks(v0, w0, A_MAX_MPS2, ALPHA_MAX_RADPS2) - 1, 0)
        hi = t.size if run_end_ns is None else int(np.searchsorted(t, run_end_ns))
        if jz >= hi:
            continue  # released too briefly (or the run ended) to judge
        seg_v, seg_w = v[jz:hi], w[jz:hi]
        assert np.all(seg_v == 0.0) and np.all(seg_w == 0.0), (
            f"released at {sn.t[k]} ns (v={v0:.4f}, w={w0:.4f}) but moving at "
            f"t={t[jz + int(np.flatnonzero((seg_v != 0) | (seg_w != 0))[0])]}")

def check_fault_stop(tr: Trace) -> None:
    r = tr.rows
    t, v, w, st_, lat = r["t"], r["v"], r["w"], r["state"], r["latched"]
    for trn in tr.transitions:
        if trn.dst not in (S.FAULT, S.ESTOP) or trn.src in (S.FAULT, S.ESTOP):
            continue
        assert trn.fault is not None and trn.reason == str(trn.fault), "a fault without a cause"
        j = int(np.searchsorted(t, trn.t_ns))
        if j < t.size and t[j] == trn.t_ns and lat[j] == 0.0:
            j += 1  # latched between ticks (an estop request) after the row of that time was taken
        if j >= t.size:
            continue
        if lat[j] == 0.0 and any(trn.t_ns <= q <= t[j] for q in accepted_resets(tr)):
            continue  # cleared again before the next row by an accepted reset (legitimate)
        assert lat[j] == 1.0 and st_[j] in STOPPING
        end = j
        while end < t.size and st_[end] in STOPPING:
            end += 1
        jz = j + _n_ticks(v[j], w[j], A_EMERGENCY_MPS2, ALPHA_EMERGENCY_RADPS2)
        if jz < end:
            assert np.all(v[jz:end] == 0.0) and np.all(w[jz:end] == 0.0), (
                f"fault at {trn.t_ns} ns not stopped by t={t[jz]} ns")
        ji = jz + math.ceil(COMMAND_WATCHDOG_S / DT) + 2
        if ji < end:
            assert np.all(r["siml"][ji:end] == IDLE) and np.all(r["simr"][ji:end] == IDLE), (
                f"drives not IDLE after the fault stop at {trn.t_ns} ns")

def _row_before(t: np.ndarray, t_ns: int) -> int:
    return int(np.searchsorted(t, t_ns)) - 1

def check_detection(tr: Trace, sn: Seen) -> None:
    f = tr.case.fault
    if f is None:
        return
    r = tr.rows
    t, st_, lat = r["t"], r["state"], r["latched"]
    t0 = f.t0_ms * 1_000_000
    t1 = None if f.t1_ms is None else f.t1_ms * 1_000_000
    if f.kind in SENSOR_VALUE_FAULTS or f.kind == "sensor_stale":
        mask = sn.bad_value if f.kind in SENSOR_VALUE_FAULTS else sn.stale & (sn.t >= t0)
        for k in np.flatnonzero(mask):
            i = _row_before(t, int(sn.t[k]))
            if i < 0 or st_[i] not in WATCHING or lat[i]:
                continue
            j = i + 1
            assert j < t.size and lat[j] == 1.0, (
                f"{f.kind}: sample seen at {sn.t[k]} ns did not latch a fault")
            break
        return
    bound_ns = {"drive_silent": FEEDBACK_TIMEOUT_S, "drive_no_feedback": FEEDBACK_TIMEOUT_S,
                "drive_error": HEARTBEAT_PERIOD_S, "can_send_failure": 0.0, "estop": 0.0}[f.kind]
    due = t0 + round(bound_ns * NS) + 2 * T_NS
    if t1 is not None and t1 < due:
        return  # shorter than its detection bound: it need not fault
    i0, i1 = _row_before(t, t0), int(np.searchsorted(t, due, side="right"))
    if i1 >= t.size or i0 < 0:
        return
    watched = np.isin(st_[i0 : i1], WATCHING).all() and lat[i0] == 0.0
    if f.kind in ("can_send_failure", "estop"):
        watched = lat[i0] == 0.0 and st_[i0] != int(S.BOOT)
    if watched:
        hit = np.flatnonzero(lat[i0 + 1 : i1] == 1.0)
        if not hit.size and any(t0 <= q <= due for q in accepted_resets(tr)):
            return  # latched and cleared again by an accepted reset between two rows
        assert hit.size, f"{f.kind} at {t0} ns not latched by {due} ns"
        if lat[i1 - 1] != 1.0:
            # latched in time, then cleared within the window: only an accepted reset
            # request may clear a latch
            t_hit, t_end = t[i0 + 1 + hit[0]], t[i1 - 1]
            assert any(t_hit <= q <= t_end for q in accepted_resets(tr)), (
                f"{f.kind} at {t0} ns latched at {t_hit} ns, cleared by {t_end} ns "
                "without an accepted reset")

def accepted_resets(tr: Trace) -> list[int]:
    return [q for q, ok, latched, _, _ in tr.requests if ok and latched]

def check_interlock(tr: Trace, sn: Seen) -> None:
    r = tr.rows
    t, st_, v, w = r["t"], r["state"], r["v"], r["w"]
    epochs = [0, *accepted_resets(tr)]
    for e, t_e in enumerate(epochs):
        t_next = epochs[e + 1] if e + 1 < len(epochs) else int(t[-1]) + 1
        wn = [x.t_ns for x in tr.transitions
              if x.dst == S.WAIT_NEUTRAL and x.src == S.BOOT and t_e <= x.t_ns < t_next]
        armed = t_next
        if wn:
            t_wn = wn[0]
            ks = np.flatnonzero(sn.t > t_wn)
            start = None
            for k in ks:
                if not sn.neutral[k]:
                    start = None
                    continue
                if start is None:
                    start = int(sn.t[k])
                if sn.t[k] - start >= HOLD_NS:
                    armed = int(sn.t[k])
                    break
        lo, hi = int(np.searchsorted(t, t_e)), int(np.searchsorted(t, min(armed, t_next)))
        assert np.all(v[lo:hi] == 0.0) and np.all(w[lo:hi] == 0.0), (
            f"moved before the start interlock armed (epoch at {t_e} ns, armed {armed} ns)")
        assert not np.isin(st_[lo:hi], MOVING).any(), "READY/DRIVING before neutral was held"
        if e == 0:
            assert np.all(r["simvl"][lo:hi] == 0.0) and np.all(r["simvr"][lo:hi] == 0.0)
        if armed < t_next and hi < t.size and t[hi] < t_next:
            assert st_[hi] in MOVING or r["latched"][hi] == 1.0, (
                f"neutral held until {armed} ns but the controller did not become READY")

def check_latch(tr: Trace, sn: Seen) -> None:
    r = tr.rows
    t, lat = r["t"], r["latched"]
    f = tr.case.fault
    ok_times = set(accepted_resets(tr))
    falls = np.flatnonzero((lat[:-1] == 1.0) & (lat[1:] == 0.0)) + 1
    for i in falls:
        assert any(t[i - 1] < q <= t[i] for q in ok_times), (
            f"fault latch cleared at t={t[i]} ns without an accepted reset")
    boots = [x.t_ns for x in tr.transitions[1:] if x.dst == S.BOOT]
    assert sorted(boots) == sorted(ok_times), "restart without an accepted reset"
    rises = np.flatnonzero((lat[1:] == 1.0) & (lat[:-1] == 0.0)) + 1
    fault_t = [x.t_ns for x in tr.transitions if x.dst in (S.FAULT, S.ESTOP)]
    for i in rises:
        assert any(t[i - 1] < q <= t[i] for q in fault_t), "latch rose without a fault state"
    if not tr.requests:
        return
    q_ns = np.array([q for q, *_ in tr.requests], dtype=np.int64)
    k = np.searchsorted(sn.t, q_ns, side="right") - 1
    _, ok_vals = sample_at(tr, q_ns)
    j, _ = sample_at(tr, q_ns)
    stale_now = (j < 0) | (q_ns - tr.t_samples[np.maximum(j, 0)] > STALE_NS)
    sensor_bad = ~ok_vals | stale_now
    for n, (q, ok, latched, v, w) in enumerate(tr.requests):
        if not latched:
            assert ok
            continue
        neutral = bool(sn.neutral[k[n]])
        stopped = v == 0.0 and w == 0.0
        if ok:
            assert neutral and stopped and not sensor_bad[n], (
                f"reset accepted at {q} ns (neutral={neutral}, stopped={stopped}, "
                f"sensor fault present={sensor_bad[n]})")
        clear = _fault_surely_clear(f, q)
        if neutral and stopped and not sensor_bad[n] and clear:
            assert ok, f"reset refused at {q} ns although neutral, stopped and clear"

def _fault_surely_clear(f: Fault | None, q_ns: int) -> bool:
    """The fault condition is over for certain at q_ns (drives: frames resumed)."""
    if f is None:
        return True
    if f.kind in ("estop", "can_send_failure", "drive_error") or f.kind.startswith("sensor"):
        return True  # sensor: judged from the sample; the others are not conditions at reset
    return f.t1_ms is not None and q_ns >= f.t1_ms * 1_000_000 + 120_000_000

def check_transitions(tr: Trace) -> None:
    prev = tr.transitions[0]
    assert (prev.src, prev.dst, prev.t_ns) == (S.BOOT, S.BOOT, 0)
    for x in tr.transitions[1:]:
        assert x.src == prev.dst and x.t_ns >= prev.t_ns and x.reason
        # a typed cause exactly on the transitions into FAULT / ESTOP
        assert (x.fault is not None) == (x.dst in (S.FAULT, S.ESTOP)), x
        prev = x

def check_all(tr: Trace) -> None:
    sn = seen(tr)
    check_transitions(tr)
    check_limits(tr.rows)
    check_gate(tr, sn)
    check_release(tr, sn)
    check_fault_stop(tr)
    check_detection(tr, sn)
    check_interlock(tr, sn)
    check_latch(tr, sn)
