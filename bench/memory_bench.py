"""Peak RSS of a whole ``hil run`` against the scenario's length (issue 15, step 10).

Runs the benchmark drive (``bench/scenario_gen.py``) at each length in a fresh
child process (``hil run --no-trace --can-log none``) and reports the child's
peak resident set size (``ru_maxrss``), MB, and the growth from the shortest.
The goal of bounded memory is peak RSS within 30 MB across 60 s, 600 s and
3,600 s; docs/memory.md has the figures (142.8 / 145.8 / 150.0 MB) and how the
table streams.

    .venv/bin/python -m bench.memory_bench 60 600 [3600]
"""

from __future__ import annotations

import json
import resource
import subprocess
import sys
import tempfile
from pathlib import Path

from bench.scenario_gen import write_scenario

_CHILD = ("import resource, sys; from hil.cli.main import main; rc = main(sys.argv[1:]); "
          "print('MAXRSS_KB', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss); "
          "sys.exit(rc)")


def peak_rss_mb(duration_s: float) -> float:
    """Peak RSS (MB) of ``hil run`` on the benchmark drive of ``duration_s`` seconds."""
    with tempfile.TemporaryDirectory(prefix="qolo-mem-") as tmp:
        scn = write_scenario(duration_s, Path(tmp))
        out = subprocess.run([sys.executable, "-c", _CHILD, "run", str(scn), "--out",
                              str(Path(tmp) / "out"), "--no-trace", "--can-log", "none", "-q"],
                             capture_output=True, text=True, check=False)
        for line in out.stdout.splitlines():
            if line.startswith("MAXRSS_KB"):
                return int(line.split()[1]) / 1024.0
        raise RuntimeError(f"no RSS figure (exit {out.returncode}): {out.stderr[-500:]}")


def main(argv: list[str]) -> int:
    lengths = [float(a) for a in argv] or [60.0, 600.0]
    rows = [(d, peak_rss_mb(d)) for d in lengths]
    base = rows[0][1]
    for d, mb in rows:
        print(f"{d:8.0f} s  peak RSS {mb:8.1f} MB  (+{mb - base:6.1f} MB)")
    print(json.dumps({"peak_rss_mb": {str(int(d)): round(mb, 1) for d, mb in rows},
                      "ru_maxrss_self": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
