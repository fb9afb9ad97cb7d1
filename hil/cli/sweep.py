"""``hil sweep SWEEP.yaml``: a grid of runs, a table of verdicts and metrics per cell.

Exit 0 when every cell is OK (each run met its expected verdict), 1 when any
is not, 2 on bad input (nothing run), 130 when interrupted (what finished is
written, marked not OK).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from hil.campaign.reports import write_reports
from hil.campaign.sweep import cell_table, cells_line, cells_table, load_sweep, write_runs
from hil.outputs.console import show_table
from hil.outputs.outdir import add_output_arguments, claim_output_dir
from hil.outputs.report import ScenarioResult
from hil.run.executor_choice import add_executor_args, make_executor
from hil.run.executors import Task
from hil.run.runner import RunOptions
from hil.run.suite import timestamp_dir


def add_subparser(sub: Any) -> None:
    p = sub.add_parser(
        "sweep",
        help="run a grid over riders, profiles, scenarios and vehicle parameters",
        description="Run every scenario of a sweep file in every cell of its grid (riders, "
        "profiles, vehicle parameters as dotted keys); print and write (report.json) a "
        "table of verdicts and metrics per cell.",
    )
    p.add_argument("sweep", type=Path, metavar="SWEEP.yaml", help="the sweep file")
    add_executor_args(p)
    p.add_argument("--trace", action="store_true", help="write trace.rrd and the CAN log per run")
    add_output_arguments(p)
    p.add_argument("-q", "--quiet", action="store_true", help="no progress lines")
    p.set_defaults(func=_do_sweep)


def _do_sweep(args: argparse.Namespace) -> int:
    sw, scenarios, cells = load_sweep(args.sweep)
    executor = make_executor(args.executor, args.jobs, args.address)  # before any output
    out = args.out if args.out is not None else timestamp_dir(Path("runs"))
    claim_output_dir(out, force=args.force)
    with executor:
        runs = write_runs(args.sweep, sw, scenarios, cells, out)
        tasks = [Task(i, r.path, out / r.out_name) for i, r in enumerate(runs)]
        opts = RunOptions(trace=args.trace, can_log_suffix=".blf" if args.trace else None)
        start = time.monotonic()

        def show(done: int, total: int, res: ScenarioResult) -> None:
            if not args.quiet:
                print(f"{done:>5}/{total} {res.name:<48.48} {res.outcome:<6} "
                      f"{time.monotonic() - start:7.1f} s", file=sys.stderr, flush=True)

        done = executor.run(tasks, opts, show)
        meta = {"command": "sweep", "sweep": str(args.sweep), "cells": len(cells),
                "runs": len(runs), "judge": sw.judge, "out": str(out), **executor.describe(),
                "wall_s": round(time.monotonic() - start, 3)}
    table = cell_table(runs, done.results)
    write_reports(out, done.results, meta, interrupted=done.interrupted, total=len(runs),
                  cells=table)
    show_table(cells_table(table), cells_line(table))
    print(f"outputs: {out}/ (report.json with a 'cells' table, junit.xml, cells/)")
    if done.interrupted:
        print(f"hil sweep: interrupted after {len(done.results)} of {len(runs)} runs",
              file=sys.stderr)
        return 130
    return 0 if all(r["ok"] for r in table) else 1
