"""``hil run``: run scenarios on virtual CAN with simulated drives.

Exit 0 when every scenario meets its expected verdict, 1 when any does not,
2 on bad input (nothing run, nothing written), 130 when interrupted by SIGINT
and 143 by SIGTERM (what was recorded is written; the report lists the
unfinished scenarios as interrupted and is not OK).

Every option, every scenario file and the bus of every vehicle used are
validated before the output folder is touched; ``--out`` must be new or
empty (or ``--force``).
"""

from __future__ import annotations

import argparse
import sys
import time
import traceback
from dataclasses import replace
from pathlib import Path
from typing import Any

from firmware_bridge.bounds import MAX_SEED
from firmware_bridge.can.bus import probe_bus
from firmware_bridge.errors import ConfigError, QoloError
from hil.checks.bench import BenchParams, load_bench_params
from hil.outputs.console import SuiteProgress, print_summary
from hil.outputs.junit import write_junit_xml
from hil.outputs.live import add_live_arguments, resolve_live
from hil.outputs.outdir import add_output_arguments, check_output_dir, claim_output_dir
from hil.outputs.report import write_report_json
from hil.run.executor_choice import add_executor_args, make_executor
from hil.run.interruption import exit_code, interrupted_result, signal_name, stop_signals_interrupt
from hil.run.runner import RunOptions, suite_meets_expectations
from hil.run.suite import display_names, load_suite, run_suite, timestamp_dir


def add_subparser(sub: Any) -> None:
    p = sub.add_parser(
        "run",
        help="run scenarios in simulated (or wall-clock) time and check them",
        description="Run scenario files or folders on virtual CAN with simulated drives; "
        "write report.json, junit.xml and per scenario signals.csv, the CAN log and a "
        "Rerun trace.",
    )
    p.add_argument("paths", nargs="+", metavar="PATH", help="scenario file or folder")
    add_output_arguments(p)
    p.add_argument("--realtime", action="store_true", help="run in wall-clock time")
    p.add_argument("--seed", type=int, default=None, help="override every scenario's seed")
    p.add_argument("-k", dest="patterns", action="append", default=[], metavar="PATTERN",
                   help="only scenarios whose name or path contains PATTERN (repeatable)")
    add_executor_args(p)
    p.add_argument("--update-golden", action="store_true",
                   help="store each scenario's command stream as its golden reference")
    p.add_argument("--no-trace", action="store_true", help="do not write trace.rrd")
    p.add_argument("--can-log", choices=["blf", "asc", "none"], default="blf",
                   help="CAN log format (default blf); none writes no CAN log")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress lines")
    p.add_argument("--dut", choices=["in-process", "process"], default="in-process",
                   help="the controller in the bench's process (default, simulated time) or "
                   "qolo-controller as its own process, observed on the bus (wall clock)")
    p.add_argument("--stimulus", choices=["inject", "dac"], default="inject",
                   help="with --dut process: the samples to the program's injection port "
                   "(default, --adc inject) or through the emulated DAC, analog path and "
                   "ADS1256 at the ADC's pins (the program on --adc ads1256; "
                   "docs/hil-wiring.md)")
    p.add_argument("--bench-config", type=Path, default=None, metavar="FILE",
                   help="the bench's settings (BenchParams, as hil bench): with --realtime "
                   "its jitter_bound_ns, with --dut process also its observation: section")
    p.add_argument("--skip-unsupported", action="store_true",
                   help="with --dut process: skip the scenarios the mode cannot run (each "
                   "named with its reason, and listed in report.json) instead of refusing "
                   "the run")
    add_live_arguments(p)
    p.set_defaults(func=_do_run)


#: the most worker processes ``-j`` may ask for
MAX_JOBS = 256


def validate_options(args: argparse.Namespace) -> None:
    """Every option's range, before anything is read or written.

    Raises:
        ConfigError: naming the option and what was expected.
    """
    if not 1 <= args.jobs <= MAX_JOBS:
        raise ConfigError("-j", "", f"expected a whole number in 1..{MAX_JOBS}, got {args.jobs}")
    if args.seed is not None and not 0 <= args.seed <= MAX_SEED:
        raise ConfigError("--seed", "", f"expected a whole number in 0..{MAX_SEED}, "
                          f"got {args.seed}")
    if args.out is not None:
        check_output_dir(args.out, force=args.force)
    if args.bench_config is not None and not (args.realtime or args.dut == "process"):
        raise ConfigError("--bench-config", "", "only with --realtime or --dut process (a "
                          "run in simulated time reads none of the bench's settings)")
    if args.stimulus != "inject" and args.dut != "process":
        raise ConfigError("--stimulus", "", "only with --dut process (in-process, the "
                          "controller reads the stimulus directly)")
    if args.skip_unsupported and args.dut != "process":
        raise ConfigError("--skip-unsupported", "", "only with --dut process (in-process, "
                          "every scenario runs)")


def _do_run(args: argparse.Namespace) -> int:
    validate_options(args)
    bench = None if args.bench_config is None else load_bench_params(args.bench_config)
    entries = load_suite(args.paths, args.patterns)
    if not entries:
        print("hil run: error: -k: no scenario matches", file=sys.stderr)
        return 2
    if args.live is not None and args.no_trace:
        print("hil run: error: --live: needs the trace (drop --no-trace)", file=sys.stderr)
        return 2
    if args.dut == "process":
        return _do_run_process(args, entries, bench)
    live_url = resolve_live(args.live, optional=args.live_optional)
    executor = make_executor(args.executor, args.jobs, args.address)  # before any output
    buses = {e.scenario.resolved.vehicle_path.resolve(): e.scenario.resolved.vehicle.can
             for e in entries}
    for can_cfg in buses.values():
        probe_bus(can_cfg)
    out = args.out if args.out is not None else timestamp_dir(Path("runs"))
    claim_output_dir(out, force=args.force)
    opts = RunOptions(realtime=args.realtime, seed=args.seed, trace=not args.no_trace,
                      can_log_suffix=None if args.can_log == "none" else "." + args.can_log,
                      update_golden=args.update_golden, live_url=live_url, bench=bench)
    t0 = time.monotonic()
    with executor, SuiteProgress(len(entries), quiet=args.quiet) as progress, \
            stop_signals_interrupt():
        outcome = run_suite(entries, out, opts, progress=progress, executor=executor)
    meta = {"paths": [str(p) for p in args.paths], "out": str(out), "jobs": args.jobs,
            **executor.describe(),
            "realtime": args.realtime, "seed": args.seed, "interrupted": outcome.interrupted,
            "signal": outcome.signame, "wall_s": round(time.monotonic() - t0, 3)}
    write_report_json(out / "report.json", outcome.results, meta)
    write_junit_xml(out / "junit.xml", outcome.results)
    print_summary(outcome.results)
    print(f"outputs: {out}/ (report.json, junit.xml, one folder per scenario)")
    if outcome.interrupted:
        done = sum(r.verdict != "interrupted" for r in outcome.results)
        print(f"hil run: interrupted ({outcome.signame}) after {done} of {len(entries)} "
              "scenarios", file=sys.stderr)
        return exit_code(outcome.signame or "SIGINT")
    return 0 if suite_meets_expectations(outcome.results) else 1


#: options ``--dut process`` cannot honour: (flag, is it given, why)
def _process_refusals(args: argparse.Namespace) -> list[tuple[str, bool, str]]:
    return [("--live", args.live is not None,
             ("the trace is written after the wall-clock run, from the frames observed "
              "on the bus; nothing is streamed while it runs")),
            ("--update-golden", args.update_golden,
             "a wall-clock run is not repeatable (no golden stream)"),
            ("-j", args.jobs != 1, "process runs are wall-clock: one at a time"),
            ("--executor", args.executor != "local", "process runs are local")]


def _do_run_process(args: argparse.Namespace, entries: list[Any],
                    bench: BenchParams | None) -> int:
    """``hil run --dut process``: each scenario against ``qolo-controller`` as its own
    process (hil/dut/process.py), one after the other."""
    from hil.dut.process import process_unsupported, run_scenario_process
    from hil.outputs.report import ScenarioResult

    for flag, given, why in _process_refusals(args):
        if given:
            print(f"hil run: error: {flag}: not with --dut process ({why})", file=sys.stderr)
            return 2
    skipped: list[dict[str, str]] = []
    for e in entries:
        refused = process_unsupported(e.scenario, args.stimulus)
        if refused is not None and not args.skip_unsupported:
            print(f"hil run: error: {e.path}: {refused}; not with --dut process "
                  "(--skip-unsupported runs the others)", file=sys.stderr)
            return 2
        if refused is not None:
            print(f"hil run: skipped {e.path}: {refused}", file=sys.stderr)
            skipped.append({"file": str(e.path), "why": refused})
    entries = [e for e in entries if str(e.path) not in {k["file"] for k in skipped}]
    if not entries:
        print("hil run: error: --dut process: every scenario was skipped", file=sys.stderr)
        return 2
    out = args.out if args.out is not None else timestamp_dir(Path("runs"))
    claim_output_dir(out, force=args.force)
    suffix = None if args.can_log == "none" else "." + args.can_log
    results: list[ScenarioResult] = []
    interrupted = False
    t0 = time.monotonic()
    signame = "SIGINT"
    names = display_names(entries)
    with SuiteProgress(len(entries), quiet=args.quiet) as progress, stop_signals_interrupt():
        for e in entries:
            try:
                res = run_scenario_process(e.scenario, out / e.out_name, seed=args.seed,
                                           can_log_suffix=suffix, trace=not args.no_trace,
                                           params=bench, stimulus=args.stimulus)
            except KeyboardInterrupt as exc:
                interrupted, signame = True, signal_name(exc)
                break
            except QoloError as err:
                res = ScenarioResult(name=names[str(e.path)], file=str(e.path),
                                     verdict="error", expected_verdict=e.scenario.expected_verdict,
                                     error=str(err))
            except Exception:  # noqa: BLE001 - a crashing scenario must not stop the suite
                res = ScenarioResult(name=names[str(e.path)], file=str(e.path),
                                     verdict="error", expected_verdict=e.scenario.expected_verdict,
                                     error=traceback.format_exc())
            if res.name != names[str(e.path)]:
                res = replace(res, name=names[str(e.path)])
            results.append(res)
            progress(len(results), len(entries), res)
    for e in entries[len(results):] if interrupted else ():  # never reported as OK
        results.append(interrupted_result(
            names[str(e.path)], e.path, e.scenario.expected_verdict,
            f"interrupted by {signame} (this scenario did not finish or did not start)",
            out / e.out_name))
    meta = {"paths": [str(p) for p in args.paths], "out": str(out), "jobs": 1, "dut": "process",
            "skipped": skipped,
            "realtime": True, "seed": args.seed, "interrupted": interrupted, "signal": signame,
            "wall_s": round(time.monotonic() - t0, 3)}
    write_report_json(out / "report.json", results, meta)
    write_junit_xml(out / "junit.xml", results)
    print_summary(results)
    print(f"outputs: {out}/ (report.json, junit.xml, one folder per scenario)")
    if interrupted:
        done = sum(r.verdict != "interrupted" for r in results)
        print(f"hil run: interrupted ({signame}) after {done} of {len(entries)} scenarios",
              file=sys.stderr)
        return exit_code(signame)
    return 0 if suite_meets_expectations(results) else 1
