"""``hil bench``: run scenarios in wall-clock time against real drives on a CAN bus.

Example (wheels lifted, two ODrives on can0)::

    ip link set can0 up type can bitrate 500000
    hil bench scenarios/bench/forward.yaml --vehicle qolo --interface socketcan \\
        --channel can0 --wheels-lifted

At the ADC's pins (``--dut process --stimulus dac``, docs/hil-wiring.md): the vehicle
computer runs its own program, started by you with ``--adc ads1256`` on this bus and a
vehicle file at the bench's limits; the bench writes each scripted sample to its DAC
through spidev (``stimulus.dac`` of ``--bench-config``) and watches the bus::

    hil bench scenarios/bench/forward.yaml --vehicle qolo --dut process \\
        --stimulus dac --bench-config bench.yaml --interface socketcan --channel can0 \\
        --wheels-lifted

Refuses to start unless the wheels are confirmed off the ground
(``--wheels-lifted``, or typing ``lifted`` at the prompt on a terminal). The
vehicle's limits are scaled by ``--limits-scale`` (default 0.25, at most 1).
Exit 0 when every scenario meets its expected verdict, 1 when any does not or
a drive did not come up, 2 on bad input or a refused interlock (nothing sent),
130 when interrupted (the drives are stopped and the report is written).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, TextIO, TypedDict

import pydantic

from firmware_bridge import argtypes
from firmware_bridge.can.bus import check_bus, parse_can_options, probe_bus
from firmware_bridge.config import CanConfig, load_vehicle
from firmware_bridge.errors import ConfigError
from firmware_bridge.rt import apply_realtime, describe_realtime
from firmware_bridge.yamlio import validation_error
from hil.checks.bench import load_bench_params
from hil.outputs.console import print_summary, show_table
from hil.outputs.junit import write_junit_xml
from hil.outputs.live import add_live_arguments, resolve_live
from hil.outputs.outdir import add_output_arguments, check_output_dir, claim_output_dir
from hil.outputs.report import (
    Meta,
    ScenarioRecord,
    ScenarioResult,
    Summary,
    json_safe,
    report_dict,
)
from hil.outputs.tables import Column, TextTable
from hil.run.bench import run_bench
from hil.run.bench_session import (
    DEFAULT_LIMITS_SCALE,
    BenchOptions,
    BenchOutcome,
    BenchSection,
    scaled_vehicle,
)
from hil.run.runner import suite_meets_expectations
from hil.run.suite import SuiteEntry, load_suite, timestamp_dir
from hil.scenario import faults as sf

CONFIRM_WORD = "lifted"


def add_subparser(sub: Any) -> None:
    """Register ``bench`` on the ``hil`` parser."""
    p = sub.add_parser(
        "bench", help="run scenarios in real time against real drives (wheels lifted)",
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("paths", nargs="+", metavar="SCENARIO", help="scenario file or folder")
    p.add_argument("--vehicle", required=True,
                   help="vehicle name or YAML path (must match the scenarios' vehicle)")
    p.add_argument("--interface", default="socketcan",
                   help="python-can interface (default socketcan; any python-can name)")
    p.add_argument("--channel", default="can0", help="CAN channel (default can0)")
    p.add_argument("--bitrate", type=argtypes.bitrate, default=None,
                   help="bit/s (default: the vehicle file's can.bitrate)")
    p.add_argument("--can-option", action="append", default=[], metavar="KEY=VALUE",
                   help="python-can interface option (validated), repeatable")
    p.add_argument("--limits-scale", type=argtypes.float_in(0.0, 1.0), default=DEFAULT_LIMITS_SCALE,
                   help="fraction of the vehicle's speed and acceleration limits, in (0, 1] "
                   f"(default {DEFAULT_LIMITS_SCALE})")
    p.add_argument("--wheels-lifted", action="store_true",
                   help="confirm that the wheels are off the ground")
    p.add_argument("--bench-config", type=Path, default=None,
                   help="YAML overrides of the bench check parameters (BenchParams)")
    p.add_argument("--rt-priority", type=argtypes.rt_priority, default=None, metavar="N",
                   help="SCHED_FIFO priority N (1..99), where permitted")
    p.add_argument("--cpu", type=argtypes.cpu, default=None, metavar="N",
                   help="pin to CPU N (0..CPUs - 1)")
    p.add_argument("-k", dest="patterns", action="append", default=[], metavar="PATTERN",
                   help="only scenarios whose name or path contains PATTERN")
    add_output_arguments(p, "runs/bench-<timestamp>/")
    p.add_argument("--no-trace", action="store_true", help="do not write trace.rrd")
    add_live_arguments(p)
    p.add_argument("--can-log", choices=["blf", "asc"], default="blf",
                   help="CAN log format (default blf)")
    p.add_argument("--dut", choices=["in-process", "process"], default="in-process",
                   help="the controller in the bench's process (default) or qolo-controller "
                   "as its own process on this bus, observed on the bus (docs/observing.md)")
    p.add_argument("--stimulus", choices=["inject", "dac"], default="inject",
                   help="with --dut process: inject (default: the bench starts the program "
                   "and sends the samples to its injection port) or dac (the program runs "
                   "already on the vehicle computer with --adc ads1256; the bench writes the "
                   "samples to its DAC through spidev, at the ADC's pins)")
    p.set_defaults(func=_do_bench)


def process_realtime_plan() -> dict[str, str]:
    """``--dut process``: what each run asks for (the banner, and the report's
    ``meta.realtime``); what each got is in its ``bench.realtime``."""
    from hil.dut.process.setup import DUT_RT_PRIORITY, RT_PRIORITY

    return {"sched_fifo": f"asked per run: the bench's loop {RT_PRIORITY}, the program "
                          f"{DUT_RT_PRIORITY} (each scenario's report says what each got)",
            "affinity": "not pinned"}


def process_refusals(args: argparse.Namespace, entries: list[SuiteEntry]) -> None:
    """What ``--dut process`` cannot honour, before anything is sent or written.

    Raises:
        ConfigError: naming the option or the scenario file and why.
    """
    from hil.dut.process import (
        external_program_unsupported,
        external_unsupported,
        process_unsupported,
    )

    live_why = ("the trace is written after the wall-clock run, from the frames observed "
                "on the bus; nothing is streamed while it runs")
    rt_why = "the program runs at SCHED_FIFO 30 and the bench's observer at 20, where permitted"
    for flag, given, why in (("--live", args.live is not None, live_why),
                             ("--rt-priority", args.rt_priority is not None, rt_why),
                             ("--cpu", args.cpu is not None,
                              "the program and the bench are not pinned")):
        if given:
            raise ConfigError(flag, "", f"not with --dut process ({why})")
    for e in entries:
        refused = (process_unsupported(e.scenario, args.stimulus)
                   or external_unsupported(e.scenario)
                   or (external_program_unsupported(e.scenario) if args.stimulus == "dac"
                       else None))
        if refused is not None:
            raise ConfigError(str(e.path), "", f"{refused}; not with hil bench --dut process")


def refuse_simulator_faults(entries: list[SuiteEntry]) -> None:
    """Real drives cannot take injected drive faults (silence, error, frame loss...).

    Raises:
        ConfigError: a scenario injects one (names the file and the fault).
    """
    for e in entries:
        for i, f in enumerate(e.scenario.faults):
            if isinstance(f, sf.PIN_FAULTS):
                raise ConfigError(str(e.path), f"faults[{i}].kind", (
                    f"{f.kind} is set in the emulated chain (hil run --dut process "
                    "--stimulus dac); a real bench's pins are wired, not set"))
            if not isinstance(f, (*sf.SENSOR_FAULTS, sf.CanSendFailure)):
                raise ConfigError(str(e.path), f"faults[{i}].kind",
                                  f"{f.kind} needs simulated drives; not possible on the bench")


def refuse_scale_mismatch(entries: list[SuiteEntry], scale: float) -> None:
    """A scenario's expectations hold at the limits it is written for (its
    ``limits_scale``): the bench runs one with expectations only at that scale.
    (Without expectations the always-on checks judge the bench's own scaled limits.)

    Raises:
        ConfigError: naming the file, its scale and the bench's.
    """
    for e in entries:
        own = e.scenario.limits_scale
        if e.scenario.expect and own != scale:
            hint = (" (scenarios/bench/ are written for it)"
                    if scale == DEFAULT_LIMITS_SCALE else "")
            raise ConfigError(str(e.path), "limits_scale",
                              f"its expectations are written for the vehicle's limits "
                              f"x{own:g}, the bench runs at x{scale:g}: pass --limits-scale "
                              f"{own:g}, or run scenarios written for x{scale:g}{hint}")


class BenchScenarioRecord(ScenarioRecord):
    """A scenario of ``hil bench``'s report.json: ``hil run``'s, then its ``bench`` section."""

    bench: BenchSection


class BenchReport(TypedDict):
    """``hil bench``'s report.json: ``hil run``'s layout, a ``bench`` section in every scenario."""

    version: int
    meta: Meta
    scenarios: list[BenchScenarioRecord]
    summary: Summary


def bench_report_dict(outcome: BenchOutcome, meta: Meta) -> BenchReport:
    """``hil run``'s report layout, with a ``bench`` section in every scenario."""
    d = report_dict(outcome.results, meta)
    scenarios = [BenchScenarioRecord(**s, bench=json_safe(b))
                 for s, b in zip(d["scenarios"], outcome.benches, strict=True)]
    return {"version": d["version"], "meta": d["meta"], "scenarios": scenarios,
            "summary": d["summary"]}


def _fail(text: str) -> int:
    print(f"hil bench: error: {text}", file=sys.stderr)
    return 2


def confirm_wheels_lifted(flag: bool, stdin: TextIO, stderr: TextIO) -> bool:
    """True with ``--wheels-lifted``, or when a terminal user types ``lifted``."""
    if flag:
        return True
    if not stdin.isatty():
        return False
    stderr.write("The drives will turn the wheels. Are both wheels off the ground? "
                 f"Type '{CONFIRM_WORD}' to continue: ")
    stderr.flush()
    try:
        return stdin.readline().strip().lower() == CONFIRM_WORD
    except (EOFError, KeyboardInterrupt):
        return False


def bench_can_config(args: argparse.Namespace, vehicle_bitrate: int) -> CanConfig:
    """The bench's bus from ``--interface/--channel/--bitrate/--can-option``, checked
    (names and options, :func:`~firmware_bridge.can.bus.check_bus`) without opening it.

    Raises:
        ConfigError: a bad value or an option the interface does not take.
    """
    try:
        can_cfg = CanConfig(interface=args.interface, channel=args.channel,
                            bitrate=args.bitrate if args.bitrate is not None
                            else vehicle_bitrate,
                            options=parse_can_options(args.can_option))
    except pydantic.ValidationError as err:
        raise validation_error("command line", err) from None
    check_bus(can_cfg, command_line=True)
    return can_cfg


def _do_bench(args: argparse.Namespace) -> int:
    scale = args.limits_scale
    bench_can_config(args, 1)   # the bus options first: nothing is read before they hold
    if args.out is not None:
        check_output_dir(args.out, force=args.force)
    params = load_bench_params(args.bench_config)
    vehicle = load_vehicle(args.vehicle)
    entries = load_suite(args.paths, args.patterns)
    if not entries:
        return _fail("-k: no scenario matches")
    for e in entries:
        if e.scenario.resolved.vehicle.name != vehicle.name:
            raise ConfigError(str(e.path), "vehicle", f"scenario is for vehicle "
                              f"{e.scenario.resolved.vehicle.name!r}, not {vehicle.name!r}")
    refuse_simulator_faults(entries)
    if args.stimulus == "dac" and args.dut != "process":
        raise ConfigError("--stimulus", "", "dac: only with --dut process (the program at the "
                          "ADC's pins is its own process, observed on the bus)")
    if args.dut == "process":
        process_refusals(args, entries)
    refuse_scale_mismatch(entries, scale)
    if args.live is not None and args.no_trace:
        return _fail("--live: needs the trace (drop --no-trace)")
    live_url = resolve_live(args.live, optional=args.live_optional)  # before anything is sent
    can_cfg = bench_can_config(args, vehicle.can.bitrate)
    if not confirm_wheels_lifted(args.wheels_lifted, sys.stdin, sys.stderr):
        return _fail("refusing to start: confirm that the wheels are off the ground "
                     "(--wheels-lifted)")
    # --dut process: this process asks for nothing (--rt-priority and --cpu are refused);
    # each run's loop and the program ask for their own, and the report says what they got
    realtime = (process_realtime_plan() if args.dut == "process"
                else apply_realtime(args.rt_priority, args.cpu))
    opts = BenchOptions(vehicle=scaled_vehicle(vehicle, scale), can_cfg=can_cfg,
                        limits_scale=scale, params=params, trace=not args.no_trace,
                        can_log_suffix="." + args.can_log, realtime=realtime,
                        live_url=live_url, stimulus=args.stimulus)
    probe_bus(can_cfg)  # a bad interface, option or channel: refused before any output
    if args.stimulus == "dac":   # no DAC (no spidev, no device, no shim): refused here too
        from hil.dut.pins.sink import DacSink

        DacSink.open(vehicle, params.stimulus, str(args.vehicle)).close()
    out = args.out if args.out is not None else timestamp_dir(Path("runs") / "bench")
    claim_output_dir(out, force=args.force)
    print(f"hil bench: {len(entries)} scenario(s) on {can_cfg.interface}:{can_cfg.channel}, "
          f"limits x{scale:g}; {describe_realtime(realtime)}",
          file=sys.stderr, flush=True)
    t0 = time.monotonic()
    if args.dut == "process":
        from hil.run.bench_process import run_bench_process

        outcome = run_bench_process(entries, out, opts)
    else:
        outcome = run_bench(entries, out, opts)
    meta = {"command": "bench", "dut": args.dut, **({"stimulus": "dac"} if args.stimulus == "dac" else {}),
            "paths": [str(p) for p in args.paths],
            "out": str(out),
            "vehicle": vehicle.name, "limits_scale": scale, "interface": can_cfg.interface,
            "channel": str(can_cfg.channel), "bitrate": can_cfg.bitrate,
            "realtime": realtime, "interrupted": outcome.interrupted,
            "aborted": outcome.aborted, "wall_s": round(time.monotonic() - t0, 3)}
    text = json.dumps(bench_report_dict(outcome, meta), indent=2, ensure_ascii=False,
                      allow_nan=False)
    (out / "report.json").write_text(text + "\n", encoding="utf-8")
    write_junit_xml(out / "junit.xml", outcome.results, suite_name="qolo-hil-bench")
    if outcome.results:
        print_summary(outcome.results)
        show_table(loop_table(outcome.results, outcome.benches))
    print(f"outputs: {out}/ (report.json, junit.xml, one folder per scenario)")
    if outcome.interrupted:
        print(f"hil bench: interrupted after {len(outcome.results)} of {len(entries)} "
              "scenarios; drives stopped (zero velocity, IDLE)", file=sys.stderr)
        return 130
    if outcome.aborted is not None:
        print(f"hil bench: aborted: {outcome.aborted}", file=sys.stderr)
        return 1
    return 0 if suite_meets_expectations(outcome.results) else 1


def loop_table(results: Sequence[ScenarioResult], benches: Sequence[BenchSection]) -> TextTable:
    """Per scenario the motion loop on the real bus: ticks, jitter p50, p99 and max (µs),
    overruns, and how the scenario ended."""
    table = TextTable([Column("scenario"), Column("motion ticks", "right"),
                       Column("jitter p50 us", "right"), Column("p99 us", "right"),
                       Column("max us", "right"), Column("overruns", "right"),
                       Column("ended")])

    def us(x: float | None) -> str:
        return "-" if x is None or not math.isfinite(x) else f"{x / 1e3:.0f}"
    for res, bench in zip(results, benches, strict=True):
        m = bench.get("loop", {}).get("tasks", {}).get("motion")
        ended = bench.get("ended", {}).get("reason", "not run")
        if not m:
            table.add_row([res.name, "-", "-", "-", "-", "-", ended])
            continue
        table.add_row([res.name, str(m["calls"]), us(m["jitter_p50_ns"]),
                       us(m["jitter_p99_ns"]), us(m["jitter_max_ns"]), str(m["overruns"]),
                       ended])
    return table