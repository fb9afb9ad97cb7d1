"""``python -m bench.host_stalls [--seconds S] [--json out.json]``: what stalls a real-time
thread on this machine. A witness at SCHED_FIFO 90 (where permitted) sleeps 1 ms at a
time for S seconds and records how late each wake-up is, first with nothing beside it,
then beside each load in turn: two busy loops at idle priority (SCHED_IDLE, as scripts/test
runs its parallel pass), writes to a file on disk (1 MiB blocks, flushed with fdatasync
every 256 MiB), and the same writes to a file on tmpfs (/dev/shm). Benchmark, not a
test: nothing here asserts a bound. On the 2-core virtual machines this project is
developed on, a write to disk stalls the witness for up to 11 ms, a write to tmpfs and
busy loops do not (docs/development.md, "Disk writes stall the machine").
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

#: the witness's wake-up period (s) and the lateness that counts as a stall (s): the
#: values of the tests' witness (tests/support/host_stall.py, not imported: it needs
#: pytest), which counts the gap between two wake-ups instead (period plus lateness), so
#: a stall here is 1 ms longer than one there
WAKE_S = 0.001
STALL_S = 0.005
WITNESS_PRIORITY = 90
BLOCK = b"\0" * (1 << 20)
SYNC_EVERY_BLOCKS = 256


def _busy() -> None:
    os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
    while True:
        pass


def _writer(folder: str) -> None:
    path = Path(folder) / f"host_stalls.{os.getpid()}.tmp"
    try:
        while True:
            with path.open("wb") as f:
                for k in range(1, 4 * SYNC_EVERY_BLOCKS + 1):
                    f.write(BLOCK)
                    if k % SYNC_EVERY_BLOCKS == 0:
                        f.flush()
                        os.fdatasync(f.fileno())
            path.unlink()
    finally:
        path.unlink(missing_ok=True)


def witness(seconds: float) -> dict[str, Any]:
    """Wake every WAKE_S for ``seconds``; the lateness figures (ms) and the stall count."""
    realtime = True
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(WITNESS_PRIORITY))
    except (PermissionError, OSError):
        realtime = False
    late: list[float] = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        t = time.monotonic()
        time.sleep(WAKE_S)
        late.append(time.monotonic() - t - WAKE_S)
    if realtime:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    late.sort()
    n = len(late)
    return {"realtime": realtime, "wakeups": n,
            "p99_ms": late[int(n * 0.99)] * 1e3, "max_ms": late[-1] * 1e3,
            "stalls": sum(x >= STALL_S for x in late)}


def _beside(load: str, seconds: float, disk_dir: str) -> dict[str, Any]:
    ctx = mp.get_context("fork")
    procs: list[Any] = []
    if load == "idle_busy_loops":
        procs = [ctx.Process(target=_busy, daemon=True) for _ in range(2)]
    elif load == "disk_writes":
        procs = [ctx.Process(target=_writer, args=(disk_dir,), daemon=True)]
    elif load == "tmpfs_writes":
        procs = [ctx.Process(target=_writer, args=("/dev/shm",), daemon=True)]
    for p in procs:
        p.start()
    try:
        time.sleep(0.5 if procs else 0.0)
        return witness(seconds)
    finally:
        for p in procs:
            p.terminate()
            p.join(5)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.host_stalls", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=20.0,
                    help="how long the witness runs beside each load (s, 1-600; default 20)")
    ap.add_argument("--disk-dir", default=None,
                    help="a folder on disk for the disk writes (default: the system's temp "
                         "folder, /var/tmp if that is tmpfs)")
    ap.add_argument("--json", type=Path, default=None, help="write the figures here too")
    args = ap.parse_args(argv)
    if not 1.0 <= args.seconds <= 600.0:
        print(f"python -m bench.host_stalls: --seconds {args.seconds}: expected 1 to 600",
              file=sys.stderr)
        return 2
    disk_dir = args.disk_dir or tempfile.gettempdir()
    if args.disk_dir is None and disk_dir.startswith("/dev/shm"):
        disk_dir = "/var/tmp"
    rows = {}
    for load in ("nothing", "idle_busy_loops", "disk_writes", "tmpfs_writes"):
        print(f"host_stalls: witness beside {load.replace('_', ' ')} for {args.seconds:g} s",
              file=sys.stderr)
        rows[load] = _beside(load, args.seconds, disk_dir)
    prio = f"SCHED_FIFO {WITNESS_PRIORITY}" if rows["nothing"]["realtime"] else "normal priority"
    print(f"witness at {prio}, waking every {WAKE_S * 1e3:g} ms; a stall: {STALL_S * 1e3:g} ms "
          f"late or more; disk writes to {disk_dir}")
    print(f"{'beside':<18}{'wake-ups':>10}{'p99 ms':>9}{'max ms':>9}{'stalls':>8}"
          f"{'max vs nothing':>16}")
    base = rows["nothing"]["max_ms"]
    for load, r in rows.items():
        print(f"{load.replace('_', ' '):<18}{r['wakeups']:>10}{r['p99_ms']:>9.2f}"
              f"{r['max_ms']:>9.1f}{r['stalls']:>8}{r['max_ms'] / base:>15.1f}x")
    if args.json is not None:
        args.json.write_text(json.dumps({"seconds": args.seconds, "disk_dir": disk_dir,
                                         "rows": rows}, indent=2), encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
