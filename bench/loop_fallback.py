"""Fallback wall-clock loop measurement (used only while bench/loop_jitter_bench.py
is missing or broken; labelled as such in the report).

Both loops send one Set_Input_Vel frame per 2 ms period on a python-can
``virtual`` bus for ``seconds`` s, one after the other; a second virtual bus
receives. Jitter is taken from the same place for both: the sender-side
timestamp python-can's virtual bus puts on each frame (``time.time()`` in
``send``), as the distance of each frame from its nearest ideal time
``t0 + k·T`` (no drift allowed for either; slots with no frame are counted as
missed) and as period deviation ``|Δt − T|``. An overrun is a gap between two
frames longer than two periods (``|Δt − T| > T``).

* ours: :class:`firmware_bridge.scheduler.Scheduler` on a
  :class:`~firmware_bridge.clock.WallClock` (``spin_ns`` from the vehicle file);
* peer: ``bus.send_periodic(msg, period)`` (python-can's thread-based cyclic task).
"""

from __future__ import annotations

import time
import uuid
from typing import Any

import can
import numpy as np

from firmware_bridge.can.odrive import codec as oc
from firmware_bridge.clock import WallClock
from firmware_bridge.config import load_vehicle
from firmware_bridge.scheduler import Scheduler


def _frame() -> can.Message:
    return can.Message(arbitration_id=oc.arbitration_id(1, oc.CMD_SET_INPUT_VEL),
                       is_extended_id=False, data=oc.pack_set_input_vel(0.5))


def _drain(rx: can.BusABC) -> list[float]:
    ts = []
    while (m := rx.recv(0.0)) is not None:
        ts.append(m.timestamp)
    return ts


def _stats(ts: list[float], period_s: float) -> dict[str, Any]:
    t = np.asarray(ts)
    slot = np.rint((t - t[0]) / period_s).astype(np.int64)   # nearest ideal time t0 + k·T
    dev_us = np.abs(t - t[0] - slot * period_s) * 1e6
    per_us = np.abs(np.diff(t) * 1e6 - period_s * 1e6)
    slots = int(slot[-1]) + 1
    return {"frames": len(t), "slots": slots,
            "missed_slots": slots - len(np.unique(slot)),
            "deadline_jitter_p50_us": round(float(np.percentile(dev_us, 50)), 1),
            "deadline_jitter_p99_us": round(float(np.percentile(dev_us, 99)), 1),
            "deadline_jitter_max_us": round(float(dev_us.max()), 1),
            "period_jitter_p50_us": round(float(np.percentile(per_us, 50)), 1),
            "period_jitter_p99_us": round(float(np.percentile(per_us, 99)), 1),
            "period_jitter_max_us": round(float(per_us.max()), 1),
            "overruns": int((per_us > period_s * 1e6).sum())}


def loop_jitter(seconds: float, vehicle: str = "qolo") -> dict[str, Any]:
    veh = load_vehicle(vehicle)
    rate = veh.motion.rate_hz
    period_s = 1.0 / rate
    out: dict[str, Any] = {
        "source": "fallback: bench/loop_fallback.py (bench/loop_jitter_bench.py missing or "
                  "broken)", "rate_hz": rate, "seconds_each": seconds}
    ch = f"jit-{uuid.uuid4().hex}"
    with can.Bus(interface="virtual", channel=ch) as tx, \
            can.Bus(interface="virtual", channel=ch) as rx:
        msg = _frame()
        sched = Scheduler(WallClock(spin_ns=veh.motion.wall_spin_ns))
        ts: list[float] = []

        def task(t_ns: int) -> None:
            tx.send(msg)
            if len(ts) % 64 == 0:
                ts.extend(_drain(rx))
        ts.append(-1.0)   # keeps len % 64 meaningful from the first call
        sched.add_task("motion", rate, task)
        sched.run(until_ns=round(seconds * 1e9))
        ts = ts[1:] + _drain(rx)
        out["ours"] = _stats(ts, period_s)
        st = sched.stats()["motion"]
        out["ours"]["scheduler_stats"] = {
            "jitter_p50_us": round(st.jitter_p50_ns / 1e3, 1),
            "jitter_p99_us": round(st.jitter_p99_ns / 1e3, 1),
            "jitter_max_us": round(st.jitter_max_ns / 1e3, 1), "overruns": st.overruns}
        _drain(rx)
        task_p = tx.send_periodic(msg, period_s)
        peer: list[float] = []
        t_end = time.monotonic() + seconds
        while time.monotonic() < t_end:
            time.sleep(0.05)
            peer.extend(_drain(rx))
        task_p.stop()
        peer.extend(_drain(rx))
        out["peer_send_periodic"] = _stats(peer, period_s)
    o, p = out["ours"], out["peer_send_periodic"]
    out["p99_ratio_ours_vs_peer"] = round(
        o["period_jitter_p99_us"] / p["period_jitter_p99_us"], 3) if p["period_jitter_p99_us"] \
        else None
    return out
