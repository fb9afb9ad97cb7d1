"""The CiA 402 simulator's tick for a pair of drives, paired before/after:
``python -m bench.cia402_tick_bench [--before REV] [--rounds N] [--ticks N] [--max-ratio R]``.

Method. The simulator of another revision (``--before``, a git revision of this
repository, default ``main``) is exported with ``git archive`` (its ``firmware_bridge``
and ``hil``) into a temporary folder; the same worker (this file run as a script,
``--worker``) then runs once on it (``PYTHONPATH`` = that folder, ahead of the installed
tree) and once on this working tree, alternately, ``rounds`` times. A worker brings
``qolo_cia402``'s two drives up with the CiA 402 master on ``virtual`` (in simulated
time, 2 ms ticks), then drives them for ``ticks`` ticks: each tick the master sends its
RPDOs (a slow sine of wheel speed) and polls, and only ``Cia402SimPair.tick`` (the
pair: both drives' frames in, the motor, the TPDOs, heartbeats out) is timed with
``time.perf_counter_ns``. It prints µs per pair tick. The result is the ratio of the
medians (after / before), paired by round; exit 1 when it is over ``--max-ratio``
(1.5: the bound the simulator's tick keeps).

A benchmark: run it alone on a quiet machine; under load the ratio of medians of
interleaved rounds is what to read, not the absolute figures.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TICK_NS = 2_000_000


def _from_master(cob: int) -> bool:
    """NMT, SYNC, an RPDO1 or an SDO request: the master's frames, not the pair's."""
    return cob in (0x000, 0x080) or 0x200 < cob < 0x280 or 0x600 < cob < 0x680


def worker(ticks: int) -> tuple[float, float]:
    """µs per ``Cia402SimPair.tick`` (median of 10 blocks) with the master driving, and
    the frames the pair sent per tick (the same work before and after)."""
    import time
    import uuid

    import can
    import numpy as np

    from firmware_bridge.can import make_drive_protocol
    from firmware_bridge.config import load_vehicle
    from hil.sim.cia402 import Cia402SimPair

    veh = load_vehicle("qolo_cia402")
    ch = f"bench-cia-tick-{uuid.uuid4().hex}"
    a, b, wire = (can.Bus(interface="virtual", channel=ch) for _ in range(3))
    try:
        proto = make_drive_protocol(veh, a)   # the vehicle's: CiA 402
        pair = Cia402SimPair(b, veh, rng=np.random.default_rng(0), tick_rate_hz=500)
        t = 0
        for _ in range(2000):
            pair.tick(t)
            st = proto.startup_step(t)
            t += TICK_NS
            if st.done:
                break
        if not st.ready:
            raise RuntimeError(f"start-up failed: {st.message}")
        block = max(ticks // 10, 1)
        per_block: list[float] = []
        while wire.recv(0) is not None:
            pass
        sent = 0
        for _ in range(10):
            spent = 0
            for _ in range(block):
                w = 6.0 * math.sin(t * 1e-9)
                proto.command(w, w, t)
                t0 = time.perf_counter_ns()
                pair.tick(t)
                spent += time.perf_counter_ns() - t0
                proto.poll(t)
                while (m := wire.recv(0)) is not None:
                    sent += not _from_master(m.arbitration_id)
                t += TICK_NS
            per_block.append(spent / block / 1000.0)
        return statistics.median(per_block), sent / (10 * block)
    finally:
        for bus in (a, b, wire):
            bus.shutdown()


def _export(rev: str, dest: Path) -> None:
    """``firmware_bridge`` and ``hil`` of ``rev`` into ``dest``."""
    tar = dest / "src.tar"
    subprocess.run(["git", "-C", str(ROOT), "archive", "-o", str(tar), rev,
                    "firmware_bridge", "hil"], check=True)
    with tarfile.open(tar) as tf:
        tf.extractall(dest, filter="data")
    tar.unlink()


def _run(src: Path | None, ticks: int) -> tuple[float, float]:
    env = dict(os.environ)
    if src is not None:
        env["PYTHONPATH"] = str(src) + (os.pathsep + env["PYTHONPATH"]
                                        if env.get("PYTHONPATH") else "")
    out = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--worker",
                          "--ticks", str(ticks)], env=env, cwd=src or ROOT, check=True,
                         capture_output=True, text=True)
    us, frames = out.stdout.strip().splitlines()[-1].split()
    return float(us), float(frames)


def main(argv: list[str] | None = None) -> int:
    """The paired benchmark (see the module); 1 when over ``--max-ratio``."""
    ap = argparse.ArgumentParser(prog="python -m bench.cia402_tick_bench",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("--before", default="main", help="git revision of the 'before' simulator")
    ap.add_argument("--rounds", type=int, default=5, help="paired rounds (before, after)")
    ap.add_argument("--ticks", type=int, default=5000, help="timed pair ticks per run")
    ap.add_argument("--max-ratio", type=float, default=1.5, help="after/before bound")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        us, frames = worker(args.ticks)
        print(f"{us:.3f} {frames:.3f}")
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        before_src = Path(tmp)
        _export(args.before, before_src)
        before: list[float] = []
        after: list[float] = []
        for _ in range(args.rounds):
            us, fb = _run(before_src, args.ticks)
            before.append(us)
            us, fa = _run(None, args.ticks)
            after.append(us)
    b, a = statistics.median(before), statistics.median(after)
    ratio = a / b
    print(f"CiA 402 pair tick, {args.ticks} ticks x {args.rounds} rounds (µs per tick)")
    print(f"  before ({args.before}): median {b:.1f}  " + " ".join(f"{x:.1f}" for x in before)
          + f"  ({fb:.2f} frames sent per tick)")
    print(f"  after (this tree):   median {a:.1f}  " + " ".join(f"{x:.1f}" for x in after)
          + f"  ({fa:.2f} frames sent per tick)")
    print(f"  ratio after/before: {ratio:.2f} (bound {args.max_ratio})")
    return 0 if ratio <= args.max_ratio else 1


if __name__ == "__main__":
    raise SystemExit(main())
