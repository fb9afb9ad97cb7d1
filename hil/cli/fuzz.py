"""``hil fuzz``: a campaign of generated scenarios, each failure shrunk.

Exit 0 when every generated scenario passes, 1 when any fails (each one is
shrunk to a small YAML under ``OUT/shrunk/``), 2 on bad input (nothing run),
130 when interrupted (what finished is written, marked not OK).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from hil.campaign.fuzz import DEFAULT_DURATION_S, make_spec
from hil.campaign.fuzz_campaign import run_fuzz
from hil.campaign.reports import worst_stop, write_reports
from hil.campaign.shrink import DEFAULT_MAX_RUNS
from hil.outputs.console import print_summary
from hil.outputs.outdir import add_output_arguments, claim_output_dir
from hil.outputs.report import ScenarioResult
from hil.run.executor_choice import add_executor_args, make_executor
from hil.run.runner import RunOptions
from hil.run.suite import timestamp_dir
from hil.scenario.schema import DEFAULT_RIDER


def add_subparser(sub: Any) -> None:
    p = sub.add_parser(
        "fuzz",
        help="run generated scenarios and shrink each failure",
        description="Generate N random scenarios from a seed (the same on every machine and "
        "executor), validate them, run them with every always-on check, and shrink each "
        "failing one to a minimal YAML that still fails the same check (OUT/shrunk/).",
    )
    p.add_argument("--vehicle", required=True, metavar="NAME",
                   help="shipped vehicle name or path to a vehicle file")
    p.add_argument("--n", type=int, required=True, metavar="N", help="scenarios to generate")
    p.add_argument("--seed", type=int, required=True, metavar="S", help="campaign seed")
    lo, hi = DEFAULT_DURATION_S
    p.add_argument("--duration-s", default=None, metavar="A..B",
                   help=f"run length range, s (default {lo:g}..{hi:g})")
    p.add_argument("--faults", default="all", metavar="KINDS|all|none",
                   help="fault kinds to inject, comma-separated (default all)")
    p.add_argument("--rider", default=DEFAULT_RIDER, metavar="R|all",
                   help=f"rider(s) to draw from, comma-separated (default {DEFAULT_RIDER})")
    p.add_argument("--checks-vehicle", default=None, metavar="NAME",
                   help="judge the always-on checks against this vehicle's limits "
                   "(default: --vehicle)")
    p.add_argument("--no-shrink", action="store_true", help="do not shrink failures")
    p.add_argument("--shrink-runs", type=int, default=DEFAULT_MAX_RUNS, metavar="K",
                   help=f"most runs spent shrinking one failure (default {DEFAULT_MAX_RUNS})")
    p.add_argument("--trace", action="store_true",
                   help="write trace.rrd and the CAN log for every run (shrunk runs always)")
    add_executor_args(p)
    add_output_arguments(p)
    p.add_argument("-q", "--quiet", action="store_true", help="no progress lines")
    p.set_defaults(func=_do_fuzz)


def _progress(quiet: bool):
    start = time.monotonic()

    def show(done: int, total: int, res: ScenarioResult) -> None:
        if not quiet:
            print(f"{done:>5}/{total} {res.name:<24} {res.outcome:<6} "
                  f"{time.monotonic() - start:7.1f} s", file=sys.stderr, flush=True)

    return show


def _do_fuzz(args: argparse.Namespace) -> int:
    spec, vehicle = make_spec(args.vehicle, args.n, args.seed, args.duration_s, args.faults,
                              args.rider)
    if args.checks_vehicle is not None:
        from firmware_bridge.config import load_vehicle

        load_vehicle(args.checks_vehicle)
    if args.shrink_runs < 1:
        print("hil fuzz: error: --shrink-runs: expected a whole number >= 1", file=sys.stderr)
        return 2
    executor = make_executor(args.executor, args.jobs, args.address)  # before any output
    out = args.out if args.out is not None else timestamp_dir(Path("runs"))
    claim_output_dir(out, force=args.force)
    opts = RunOptions(trace=args.trace, can_log_suffix=".blf" if args.trace else None)
    t0 = time.monotonic()
    quiet = args.quiet

    def log(line: str) -> None:
        if not quiet:
            print(line, file=sys.stderr, flush=True)

    with executor:
        outcome = run_fuzz(spec, vehicle, out, executor, opts,
                           checks_vehicle=args.checks_vehicle, do_shrink=not args.no_shrink,
                           shrink_max_runs=args.shrink_runs, progress=_progress(quiet), log=log)
    meta = {"command": "fuzz", "vehicle": args.vehicle, "n": spec.n, "seed": spec.seed,
            "duration_s": list(spec.duration_s), "faults": list(spec.faults),
            "riders": list(spec.riders), "checks_vehicle": args.checks_vehicle,
            "out": str(out), **executor.describe(), "wall_s": round(time.monotonic() - t0, 3)}
    stop = worst_stop(outcome.results)
    write_reports(out, outcome.results, meta, interrupted=outcome.interrupted,
                  total=outcome.total, shrunk=[s.as_dict() for s in outcome.shrunk], stop=stop)
    print_summary(outcome.results)
    if stop["scenario"] is not None:
        print(f"worst stopping distance: {stop['distance_m']:.4g} m (bound "
              f"{stop['bound_m']:.4g} m) in {stop['scenario']} at t = {stop['t_s']:.4g} s, "
              f"over {stop['scenarios']} scenario(s) with a stop")
    for s in outcome.shrunk:
        print(f"shrunk: {s.name} fails {s.check}: {s.yaml_path} (run: {s.run_dir}/)")
    print(f"outputs: {out}/ (report.json, junit.xml, scenarios/, shrunk/)")
    if outcome.interrupted:
        print(f"hil fuzz: interrupted after {len(outcome.results)} of {outcome.total} "
              "scenarios", file=sys.stderr)
        return 130
    return 0 if all(r.suite_passed for r in outcome.results) else 1


__all__ = ["add_subparser"]
