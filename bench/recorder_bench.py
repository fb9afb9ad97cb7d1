"""The flight recorder's cost to the control loop, and its disk per hour of driving.

``python -m bench.recorder_bench [--seconds S] [--rounds N] [--disk-seconds S]
[--interleaved S] [--rt-priority N] [--cpu N] [--json out.json]`` prints a table.
Benchmark, not a test: nothing asserts.

Method. The real controller with the real ODrive link and two simulated drives
(:class:`hil.dut.rig.Rig`, a ``virtual`` bus) rides a replayed figure-8 session
(scenarios/endurance/figure8_10min.yaml) on a **wall clock** at 500/150 Hz, as the
program runs, in three modes: without the recorder, with it as the program runs it
(the taps on the control thread, the writer in a process of its own writing zstd MCAP
to a temporary folder) and with its writer on a thread of the program (``in_process``:
the design before, which shares the interpreter), in ``--rounds`` rounds of one run of
each mode (the order turning from round to round) so that a change in the shared
host's load falls on all; each round's figures with the recorder are also given as
ratios to that round's without (paired):

* the program's motion task's cost and the intent task's, around each call: the
  control thread's CPU time (``thread_time_ns``: its own work, the taps included, not
  the time it waited for the host or the writer) and the wall time
  (``perf_counter_ns``: that wait included), p50 and p99 over the DRIVING ticks (the
  simulated drives' tick and the bench's plant are not timed); a tick is the motion
  task plus 150/500 of the intent task; the recorder's cost is the tick's p50 with it
  minus without, as a share of the tick and of the 2 ms period;
* the writer's CPU time over the run (its process's, or its thread's), as a share of
  one core;
* the loop's start jitter p99 and its overruns from the scheduler (a writer that
  held the interpreter too long would show here).

Interleaved (``--interleaved S``): one more wall-clock run per round with the writer
process, the taps (tasks, frames, status frames) switched on and off in alternate
blocks of :data:`BLOCK_TICKS` motion ticks, so a change in the host's load falls on
both kinds of tick alike; the tick's CPU p50 and p99 with the taps and without, and
their ratio. On a shared host this is the figure that resolves a few per cent (the
separate runs' ratios move by 10 to 20 % from round to round with the load).

Disk per hour: the first ``--disk-seconds`` of the session recorded in simulated time
(the same bytes as on a wall clock: the content is per tick; the run waits for the
writer whenever :data:`DRAIN_BELOW` records queue, so nothing is dropped), scaled to
an hour.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from firmware_bridge.clock import SimClock, WallClock
from firmware_bridge.recorder import FlightRecorder, SessionInfo
from firmware_bridge.recorder.files import recording_files
from firmware_bridge.rt import apply_realtime
from firmware_bridge.scheduler import Scheduler
from firmware_bridge.states import ControllerState
from hil.dut.rig import Rig
from hil.run.runner import prepare_inputs
from hil.scenario.load import load_scenario

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "endurance" / "figure8_10min.yaml"
NS = 1_000_000_000
#: the disk run (simulated time) waits for the writer while more records than this queue
DRAIN_BELOW = 4096


class _Timed:
    """Per-call CPU and wall durations (ns) of a task, kept for DRIVING ticks only."""

    def __init__(self, fn: Callable[[int], None], c: Any) -> None:
        self.fn, self.c = fn, c
        self.cpu_ns: list[int] = []
        self.wall_ns: list[int] = []

    def __call__(self, t: int) -> None:
        c0, w0 = time.thread_time_ns(), time.perf_counter_ns()
        self.fn(t)
        w1, c1 = time.perf_counter_ns(), time.thread_time_ns()
        if self.c.state == ControllerState.DRIVING:
            self.cpu_ns.append(c1 - c0)
            self.wall_ns.append(w1 - w0)


def _session(folder: Path, vehicle: Any, vpath: Path) -> SessionInfo:
    return SessionInfo(session_id="b" * 32, origin_unix_ns=time.time_ns(), vehicle_name=vehicle.name,
                       vehicle_text=vpath.read_text(), profile_text="bench\n", rider="bench",
                       channels=tuple(vehicle.channels), motion_rate_hz=vehicle.motion.rate_hz,
                       intent_rate_hz=vehicle.intent.rate_hz, program="bench")


#: the modes: no recorder, the writer in its own process, the writer on a thread
MODES = ("without", "process", "thread")


def _run(seconds: float, mode: str, wall: bool, folder: Path) -> dict[str, Any]:
    record = mode != "without"
    scn = load_scenario(SCENARIO)
    res = scn.resolved
    vehicle = res.vehicle
    profile, adc, rng = prepare_inputs(scn, vehicle, folder / "inputs", scn.seed)
    rec = (FlightRecorder(vehicle.recorder, folder, _session(folder, vehicle, res.vehicle_path),
                          vehicle.geometry, in_process=mode == "thread") if record else None)
    if rec is not None:  # before the clock: the writer's start-up is not the run's time
        rec.start()
    clock = WallClock(spin_ns=vehicle.motion.wall_spin_ns) if wall else SimClock()
    sched = Scheduler(clock)
    rig = Rig(vehicle, profile, adc, sched, frame_tap=None if rec is None else rec.on_frame,
              frame_stats=False, keep_signals=False, rng=rng)
    c = rig.controller
    # the program's tasks: the controller's (and, recording, its taps), timed alone
    intent = c.intent_task if rec is None else rec.tap_intent(c)
    motion = c.motion_task if rec is None else rec.tap_motion(c)
    ti, tm = _Timed(intent, c), _Timed(motion, c)
    sims = rig.sims
    assert sims is not None

    def bench_motion(t: int) -> None:  # the drives' tick and the plant: not the program's
        sims.tick(t)
        tm(t)
        rig.record_task(t)
    sched.add_task("intent", vehicle.intent.rate_hz, ti, order=20)
    sched.add_task("motion", vehicle.motion.rate_hz, bench_motion, order=30)
    if rec is not None and not wall:  # simulated time outruns the writer: wait for it
        def drain(_t: int) -> None:
            while rec.backlog > DRAIN_BELOW:
                time.sleep(0.002)
        sched.add_task("drain", 50, drain, order=99)
    gc.collect()
    gc.disable()
    t0 = time.perf_counter()
    writer_ns = 0
    try:
        sched.run(until_ns=round(seconds * NS))
    finally:
        gc.enable()
        rig.shutdown(sched.clock.now_ns())
        if rec is not None:
            rec.close()
            writer_ns = rec.writer_cpu_ns
    wall_s = time.perf_counter() - t0
    st = sched.stats()["motion"]
    out: dict[str, Any] = {
        "mode": mode, "seconds": seconds, "wall_s": round(wall_s, 2),
        "motion_cpu": tm.cpu_ns, "motion_wall": tm.wall_ns,
        "intent_cpu": ti.cpu_ns, "intent_wall": ti.wall_ns,
        "jitter_p99_us": round(st.jitter_p99_ns / 1e3, 1), "overruns": st.overruns,
        "writer_cpu_share": round(writer_ns / (wall_s * NS), 4)}
    if rec is not None:
        out.update({"recorder": rec.figures(),
                    "bytes": sum(p.stat().st_size for p in recording_files(folder))})
    return out


#: motion ticks of each block of the interleaved run (with the taps, then without, ...)
BLOCK_TICKS = 50
#: the interleaved run's kinds of block: every tap, none; with ``--frame-variants`` also
#: the task and status taps with the received frames only (``rx_frames``: what is left
#: if the command frames cost nothing, e.g. folded into the motion record) and with no
#: frame at all (``no_frames``: the task taps alone)
VARIANTS = ("with", "without")
FRAME_VARIANTS = ("with", "without", "rx_frames", "no_frames")


def _interleaved(seconds: float, folder: Path, wall: bool = True,
                 variants: tuple[str, ...] = VARIANTS) -> dict[str, Any]:
    """One wall-clock run with the writer process, its taps switched by block of
    :data:`BLOCK_TICKS` motion ticks, the ``variants`` in turn (``with``: the program's
    frame, status and task taps; ``without``: none; see :data:`FRAME_VARIANTS`), so the
    host's load falls on all alike: the CPU time of each task call, kept per block kind
    (DRIVING ticks)."""
    scn = load_scenario(SCENARIO)
    res = scn.resolved
    vehicle = res.vehicle
    profile, adc, rng = prepare_inputs(scn, vehicle, folder / "inputs", scn.seed)
    rec = FlightRecorder(vehicle.recorder, folder, _session(folder, vehicle, res.vehicle_path),
                         vehicle.geometry)
    rec.start()
    sched = Scheduler(WallClock(spin_ns=vehicle.motion.wall_spin_ns) if wall else SimClock())
    rig = Rig(vehicle, profile, adc, sched, frame_stats=False, keep_signals=False, rng=rng)
    c, drives, status, sims = rig.controller, rig.drives, rig.status, rig.sims
    assert sims is not None and drives._log is None  # nothing else taps the frames
    note_sent, on_tx = drives.note_sent, rec.on_tx

    def status_tapped(msg: Any) -> None:  # as the program tees the status frames
        on_tx(msg)
        note_sent(msg)
    on_frame = rec.on_frame

    def rx_frames(msg: Any) -> None:
        if msg.is_rx:
            on_frame(msg)
    t_intent_tap, t_motion_tap = rec.tap_intent(c), rec.tap_motion(c)
    kinds = {"without": (c.intent_task, c.motion_task, None, note_sent),
             "with": (t_intent_tap, t_motion_tap, on_frame, status_tapped),
             "rx_frames": (t_intent_tap, t_motion_tap, rx_frames, status_tapped),
             "no_frames": (t_intent_tap, t_motion_tap, None, status_tapped)}
    cpu: dict[str, dict[str, list[int]]] = {k: {"motion": [], "intent": []}
                                            for k in variants}
    mode: list[Any] = ["with", *kinds["with"]]
    n_tick = [0]

    def switch(label: str) -> None:
        mode[:] = [label, *kinds[label]]
        drives._log = mode[3]
        status._log = mode[4]

    def timed(kind: str) -> Callable[[int], None]:
        i = 1 if kind == "intent" else 2

        def call(t: int) -> None:
            fn, label = mode[i], mode[0]
            c0 = time.thread_time_ns()
            fn(t)  # type: ignore[operator]
            c1 = time.thread_time_ns()
            if c.state == ControllerState.DRIVING:
                cpu[label][kind].append(c1 - c0)  # type: ignore[index]
        return call
    t_intent, t_motion = timed("intent"), timed("motion")

    def bench_motion(t: int) -> None:
        n_tick[0] += 1
        if n_tick[0] % BLOCK_TICKS == 0:
            switch(variants[(n_tick[0] // BLOCK_TICKS) % len(variants)])
        sims.tick(t)
        t_motion(t)
        rig.record_task(t)
    switch("with")
    sched.add_task("intent", vehicle.intent.rate_hz, t_intent, order=20)
    sched.add_task("motion", vehicle.motion.rate_hz, bench_motion, order=30)
    gc.collect()
    gc.disable()
    try:
        sched.run(until_ns=round(seconds * NS))
    finally:
        gc.enable()
        switch("with")
        rig.shutdown(sched.clock.now_ns())
        rec.close()
    per = vehicle.intent.rate_hz / vehicle.motion.rate_hz
    out: dict[str, Any] = {"block_ticks": BLOCK_TICKS, "seconds": seconds,
                           "dropped": rec.dropped}
    for label in variants:
        m, i = cpu[label]["motion"], cpu[label]["intent"]
        out[label] = {"driving_ticks": len(m), **{
            f"tick_cpu_{q}_us": round(_pct(m, float(q[1:])) + per * _pct(i, float(q[1:])), 2)
            for q in ("p50", "p99")}}
    return out


def _pct(ns: list[int], q: float) -> float:
    return round(float(np.percentile(ns, q)) / 1e3, 2) if ns else float("nan")


def _figures(runs: list[dict[str, Any]], intent_per_motion: float) -> dict[str, Any]:
    """The figures of runs together (µs; jitter: the worst run's)."""
    out: dict[str, Any] = {"driving_ticks": sum(len(r["motion_cpu"]) for r in runs)}
    for k in ("motion_cpu", "motion_wall", "intent_cpu", "intent_wall"):
        xs = [x for r in runs for x in r[k]]
        out[f"{k}_p50_us"], out[f"{k}_p99_us"] = _pct(xs, 50), _pct(xs, 99)
    for kind in ("cpu", "wall"):
        for q in ("p50", "p99"):
            out[f"tick_{kind}_{q}_us"] = round(
                out[f"motion_{kind}_{q}_us"] + out[f"intent_{kind}_{q}_us"] * intent_per_motion, 2)
    out["jitter_p99_us"] = max(r["jitter_p99_us"] for r in runs)
    out["overruns"] = sum(r["overruns"] for r in runs)
    out["writer_cpu_share"] = max(r["writer_cpu_share"] for r in runs)
    out["dropped"] = sum(r.get("recorder", {}).get("dropped", 0) for r in runs)
    return out


#: the figures compared round by round (with / without the recorder)
PAIRED = ("tick_cpu_p50_us", "tick_cpu_p99_us", "tick_wall_p99_us", "jitter_p99_us")


def run(seconds: float = 30.0, rounds: int = 3, disk_seconds: float = 180.0,
        rt_priority: int | None = None, cpu: int | None = None,
        interleaved_s: float = 0.0, frame_variants: bool = False) -> dict[str, Any]:
    """The figures (µs, bytes) of the three modes, the paired ratios, the disk per hour.

    ``seconds``: wall-clock seconds of each mode, split into ``rounds`` rounds;
    ``disk_seconds``: simulated seconds of the session recorded for the disk rate
    (first, at the caller's policy: simulated time never sleeps, so never at FIFO);
    ``rt_priority``, ``cpu``: the wall-clock runs at SCHED_FIFO / pinned, where permitted;
    ``interleaved_s``: wall-clock seconds of the interleaved run (:func:`_interleaved`),
    split over the rounds (0: none); ``frame_variants``: its blocks of
    :data:`FRAME_VARIANTS`, not only with and without.
    """
    with tempfile.TemporaryDirectory() as d:
        disk = _run(disk_seconds, "process", False, Path(d))
    policy = os.sched_getscheduler(0), os.sched_getparam(0)
    rt = apply_realtime(rt_priority, cpu)
    scn = load_scenario(SCENARIO)
    v = scn.resolved.vehicle
    per = v.intent.rate_hz / v.motion.rate_hz
    runs: dict[str, list[dict[str, Any]]] = {m: [] for m in MODES}
    inter: list[dict[str, Any]] = []
    try:
        for i in range(rounds):
            for mode in MODES[i % 3:] + MODES[:i % 3]:
                with tempfile.TemporaryDirectory() as d:
                    runs[mode].append(_run(seconds / rounds, mode, True, Path(d)))
            if interleaved_s > 0:
                with tempfile.TemporaryDirectory() as d:
                    inter.append(_interleaved(
                        interleaved_s / rounds, Path(d),
                        variants=FRAME_VARIANTS if frame_variants else VARIANTS))
    finally:
        if rt_priority is not None:
            os.sched_setscheduler(0, *policy)
    out: dict[str, Any] = {m: _figures(runs[m], per) for m in MODES}
    for m in MODES[1:]:  # paired: each round's figure with the recorder / without
        rows = [(_figures([w], per), _figures([o], per))
                for w, o in zip(runs[m], runs["without"], strict=True)]
        out[f"{m}_ratios"] = {k: [round(w[k] / o[k], 3) if o[k] else float("nan")
                                  for w, o in rows] for k in PAIRED}
        out[f"{m}_overruns"] = [(o["overruns"], w["overruns"]) for w, o in rows]
    out["interleaved"] = inter
    out.update({"rounds": rounds, "realtime": rt, "seconds_each": seconds,
                "disk_bytes_per_hour": round(disk["bytes"] * 3600 / disk_seconds),
                "disk_session_s": disk_seconds, "disk_records": disk["recorder"]["written"],
                "disk_dropped": disk["recorder"]["dropped"]})
    return out


def _print_interleaved(rounds: list[dict[str, Any]], clock: str) -> None:
    """Each interleaved round: tick CPU p50 and p99 of each kind of block and its ratio
    to the blocks without the taps."""
    for i, x in enumerate(rounds):
        o = x["without"]
        kinds = [k for k in FRAME_VARIANTS if k in x and k != "without"]
        print(f"interleaved round {i + 1} ({clock}, blocks of {x['block_ticks']} ticks): "
              f"tick CPU without p50 {o['tick_cpu_p50_us']} us, p99 {o['tick_cpu_p99_us']} us "
              f"({o['driving_ticks']} ticks); " + "; ".join(
                  f"{k} p50 {x[k]['tick_cpu_p50_us']} (ratio "
                  f"{x[k]['tick_cpu_p50_us'] / o['tick_cpu_p50_us']:.3f}), p99 "
                  f"{x[k]['tick_cpu_p99_us']} (ratio "
                  f"{x[k]['tick_cpu_p99_us'] / o['tick_cpu_p99_us']:.3f})" for k in kinds)
              + f"; {x['dropped']} dropped")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=30.0,
                    help="wall-clock seconds of each mode, all rounds together (default 30)")
    ap.add_argument("--rounds", type=int, default=3,
                    help="rounds of one run of each mode (default 3)")
    ap.add_argument("--disk-seconds", type=float, default=180.0,
                    help="simulated seconds of the session recorded for the disk rate "
                         "(default 180; at most 600)")
    ap.add_argument("--rt-priority", type=int, default=None, metavar="N",
                    help="run the control loop at SCHED_FIFO N, as qolo-controller "
                    "--rt-priority does (the writer leaves it for SCHED_OTHER)")
    ap.add_argument("--cpu", type=int, default=None, metavar="N",
                    help="pin to CPU N, as qolo-controller --cpu does")
    ap.add_argument("--interleaved", type=float, default=0.0, metavar="S",
                    help="also S wall-clock seconds (all rounds) of one run with the taps "
                    "on and off in alternate blocks of 50 ticks (default 0: none)")
    ap.add_argument("--frame-variants", action="store_true",
                    help="the interleaved run also has blocks with the task taps and the "
                    "received frames only, and with the task taps alone (what recording "
                    "the command frames costs)")
    ap.add_argument("--simulated", action="store_true",
                    help="only the interleaved run, in simulated time (--interleaved S of "
                    "simulated time per round; no wall-clock modes, no disk run)")
    ap.add_argument("--json", type=Path, default=None, help="also write the figures here")
    args = ap.parse_args()
    if not 0 < args.disk_seconds <= 600 or args.rounds < 1 or args.seconds <= 0:
        ap.error("--seconds > 0, --rounds >= 1, 0 < --disk-seconds <= 600")
    variants = FRAME_VARIANTS if args.frame_variants else VARIANTS
    if args.simulated:
        if args.interleaved <= 0:
            ap.error("--simulated: needs --interleaved S > 0")
        inter = []
        for _ in range(args.rounds):
            with tempfile.TemporaryDirectory() as d:
                inter.append(_interleaved(args.interleaved, Path(d), wall=False,
                                          variants=variants))
        _print_interleaved(inter, "simulated time")
        if args.json is not None:
            args.json.write_text(json.dumps({"interleaved": inter}, indent=2) + "\n")
        return
    r = run(args.seconds, args.rounds, args.disk_seconds, args.rt_priority, args.cpu,
            args.interleaved, args.frame_variants)
    print(f"real time: {r['realtime']['sched_fifo']}; {r['realtime']['affinity']}")
    print(f"{'(us; DRIVING ticks)':28}" + "".join(f"{m:>10}" for m in MODES))
    for k in ("motion_cpu_p50_us", "motion_cpu_p99_us", "motion_wall_p99_us",
              "intent_cpu_p50_us", "intent_cpu_p99_us", "tick_cpu_p50_us", "tick_cpu_p99_us",
              "tick_wall_p99_us", "jitter_p99_us", "overruns", "writer_cpu_share",
              "dropped", "driving_ticks"):
        print(f"{k:28}" + "".join(f"{r[m][k]:>10}" for m in MODES))
    for m in MODES[1:]:
        print(f"paired, {m} / without, per round: " + "; ".join(
            f"{k} {r[f'{m}_ratios'][k]}" for k in PAIRED)
            + f"; overruns (without, with) {r[f'{m}_overruns']}")
    _print_interleaved(r["interleaved"], "wall clock")
    print(f"disk per hour of driving: {r['disk_bytes_per_hour'] / 2**20:.1f} MiB "
          f"(the figure-8 session's first {r['disk_session_s']:g} s, zstd; "
          f"{r['disk_records']} records, {r['disk_dropped']} dropped)")
    if args.json is not None:
        args.json.write_text(json.dumps(r, indent=2) + "\n")


if __name__ == "__main__":
    main()
