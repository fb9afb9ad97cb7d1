"""How long the flight recorder's writer takes to start, beside a bare Python start.

``python -m bench.recorder_start_bench [--runs N] [--json out.json]`` prints a table.
Benchmark, not a test: nothing asserts.

Method: ``open_recorder`` of the reference vehicle (the program's call), timed until
its writer process serves (it has opened its first file), ``--runs`` times, each into a
fresh temporary folder; beside it, in the same run, the writer's imports alone
(``python -c 'from firmware_bridge.recorder.host import child_main'``) and a bare
``python -c pass``, so the figures are read as ratios to the interpreter's own start on
this machine (under the VM lane's emulation every figure is about 100 times larger,
docs/vm_lane.md). Medians and extremes, ms.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from firmware_bridge.config import load_vehicle
from firmware_bridge.recorder import open_recorder

WRITER_IMPORTS = "from firmware_bridge.recorder.host import child_main"


def _stats(ts: list[float]) -> dict[str, float]:
    s = sorted(ts)
    return {"median_ms": round(s[len(s) // 2] * 1e3, 1), "min_ms": round(s[0] * 1e3, 1),
            "max_ms": round(s[-1] * 1e3, 1)}


def _python(code: str) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], check=True)
    return time.perf_counter() - t0


def run(runs: int) -> dict[str, Any]:
    """The three figures over ``runs`` runs each, interleaved (a change in the host's
    load falls on all three)."""
    vehicle = load_vehicle("qolo")
    start, imports, bare = [], [], []
    for _ in range(runs):
        with tempfile.TemporaryDirectory() as d:
            t0 = time.perf_counter()
            rec = open_recorder(vehicle, "bench", "bench", "bench", run_now_ns=0,
                                folder=Path(d))
            start.append(time.perf_counter() - t0)
            if rec is not None:
                rec.close()
        imports.append(_python(WRITER_IMPORTS))
        bare.append(_python("pass"))
    out = {"runs": runs, "writer_start": _stats(start), "writer_imports": _stats(imports),
           "python_bare": _stats(bare)}
    base = out["python_bare"]["median_ms"]
    out["ratios_to_bare"] = {k: round(out[k]["median_ms"] / base, 2)
                             for k in ("writer_start", "writer_imports")}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=10, help="runs of each (default 10; 1-200)")
    ap.add_argument("--json", type=Path, default=None, help="also write the figures here")
    args = ap.parse_args()
    if not 1 <= args.runs <= 200:
        ap.error("--runs: 1 to 200")
    r = run(args.runs)
    print(f"{'(ms)':40}{'median':>10}{'min':>10}{'max':>10}{'/ bare':>10}")
    for k, label in (("writer_start", "open_recorder until the writer serves"),
                     ("writer_imports", "the writer's imports (python -c)"),
                     ("python_bare", "python -c pass")):
        s = r[k]
        ratio = r["ratios_to_bare"].get(k, 1.0)
        print(f"{label:40}{s['median_ms']:>10}{s['min_ms']:>10}{s['max_ms']:>10}{ratio:>10}")
    if args.json is not None:
        args.json.write_text(json.dumps(r, indent=2) + "\n")


if __name__ == "__main__":
    main()
