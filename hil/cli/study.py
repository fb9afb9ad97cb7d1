"""``hil study``: the paper's figure-8 study in closed loop (hil/study/).

``hil study figure8``: the study (riders × sessions × interfaces, six
continuous circuits each); ``hil study fit``: the free parameter fitted on
session 1 (hil/study/fit.py); ``hil study sensitivity``: one-at-a-time
sensitivity (hil/study/sensitivity.py).

Exit 0 when every run ran (a rider failing the course is a result, not an
error), 1 when a run crashed, 2 on bad input (nothing run), 130 when interrupted.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from firmware_bridge.errors import ConfigError
from hil.outputs.outdir import add_output_arguments, claim_output_dir
from hil.run.suite import timestamp_dir
from hil.sim.course import build_course, course_spec
from hil.study.execute import PlanOutcome, run_study
from hil.study.figure8 import STUDY_VERSION, band_count, documented_table, summarise
from hil.study.protocol import (
    CIRCUITS_PER_SESSION,
    INTERFACE_VEHICLES,
    PAPER,
    PAPER_TESTS,
    check_course,
    parse_interfaces,
    parse_riders,
    parse_sessions,
)

_MODES = ("fit", "sensitivity")
#: the default metric rate: the public Qolo code's control loop (docs/study.md)
DEFAULT_METRIC_RATE_HZ = 20.0


def add_subparser(sub: Any) -> None:
    p = sub.add_parser(
        "study",
        help="the paper's figure-8 study with closed-loop riders (torso bar vs joystick)",
        description="hil study COURSE: run riders x sessions x interfaces (six continuous "
        "circuits each) and print T, J, F per session and interface beside the paper's, with "
        "Wilcoxon tests over riders. hil study fit: fit the rider model's free parameter on "
        "session 1. hil study sensitivity: one-at-a-time sensitivity of T, J, F.",
    )
    p.add_argument("course", metavar="COURSE|fit|sensitivity",
                   help="the course (figure8), or fit, or sensitivity")
    p.add_argument("--riders", default=None, help="all (p1..p8) or a comma list "
                   "(default all; sensitivity: p1)")
    p.add_argument("--interfaces", default="torso,joystick",
                   help="comma list of: " + ", ".join(INTERFACE_VEHICLES))
    p.add_argument("--sessions", default="1,2", help="1, 2 or 1,2 (fit, sensitivity: 1)")
    p.add_argument("--circuits", type=int, default=None,
                   help=f"continuous circuits per run (default {CIRCUITS_PER_SESSION}; "
                   "sensitivity: 2)")
    p.add_argument("--metric-rate-hz", type=float, default=DEFAULT_METRIC_RATE_HZ,
                   help="rate at which J and F are taken (sample and hold; default 20 Hz, "
                   "the rate the study's data most likely had: docs/study.md)")
    p.add_argument("--fitted", type=Path, default=None,
                   help="fitted parameters (default hil/study/fitted.yaml)")
    p.add_argument("--start", type=float, default=None,
                   help="fit: start value of lateral_accel_mps2 (default riders.yaml's)")
    p.add_argument("--max-evals", type=int, default=5, help="fit: most session-1 runs")
    p.add_argument("--write", action="store_true",
                   help="fit: also write the result to hil/study/fitted.yaml")
    p.add_argument("--delta", type=float, default=0.2,
                   help="sensitivity: relative change of each parameter (default 0.2)")
    p.add_argument("--seed", type=int, default=0, help="base seed (run seeds derive from it)")
    p.add_argument("-j", dest="jobs", type=int, default=1, metavar="N",
                   help="run in N worker processes")
    add_output_arguments(p, "runs/study-<timestamp>/")
    p.add_argument("--trace", action="store_true", help="a Rerun trace.rrd per run (slower)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress lines")
    p.set_defaults(func=_do_study)


def _progress(args: argparse.Namespace, t0: float) -> Any:
    def progress(done: int, total: int, res: Any) -> None:
        if not args.quiet:
            ct = res.metrics.get("circuit_times_s") or (
                [res.metrics["lap_time_s"]] if res.metrics.get("lap_time_s") else [])
            laps = " ".join(f"{c:.1f}" for c in ct) or "no circuit finished"
            print(f"[{done:>3}/{total}] {res.name:<24} {laps:<40} "
                  f"{time.perf_counter() - t0:6.1f} s", file=sys.stderr, flush=True)
    return progress


def _check(args: argparse.Namespace) -> None:
    if args.jobs < 1:
        raise ConfigError("-j", str(args.jobs), "expected a whole number >= 1")
    if args.circuits is not None and args.circuits < 1:
        raise ConfigError("--circuits", str(args.circuits), "expected a whole number >= 1")
    if not args.metric_rate_hz > 0:
        raise ConfigError("--metric-rate-hz", str(args.metric_rate_hz), "expected > 0")
    if args.max_evals < 1:
        raise ConfigError("--max-evals", str(args.max_evals), "expected a whole number >= 1")
    if not 0.0 < args.delta < 1.0:
        raise ConfigError("--delta", str(args.delta), "expected a number in (0, 1)")


def _do_study(args: argparse.Namespace) -> int:
    _check(args)
    mode = args.course if args.course in _MODES else "study"
    course = "figure8" if mode != "study" else args.course
    check_course(course)
    riders = parse_riders(args.riders or ("p1" if mode == "sensitivity" else "all"))
    interfaces = parse_interfaces(args.interfaces)
    sessions = parse_sessions(args.sessions) if mode == "study" else [1]
    circuits = args.circuits or (2 if mode == "sensitivity" else CIRCUITS_PER_SESSION)
    out = args.out if args.out is not None else timestamp_dir(Path("runs"))
    claim_output_dir(out, force=args.force)
    setup = {"course": course, "riders": riders, "interfaces": interfaces,
             "sessions": sessions, "circuits": circuits}
    if mode == "fit":
        from hil.cli.study_modes import do_fit
        return do_fit(args, out, setup)
    if mode == "sensitivity":
        from hil.cli.study_modes import do_sensitivity
        return do_sensitivity(args, out, setup)
    from hil.study.fit import load_fitted

    fitted = load_fitted(args.fitted)
    control = {"lateral_accel_mps2": fitted.lateral_accel_mps2}
    _, res = run_study(course, riders, interfaces, sessions, circuits, args.seed, out,
                          control, rate_hz=args.metric_rate_hz, jobs=args.jobs,
                          trace=args.trace, progress=_progress(args, time.perf_counter()))
    summary = summarise(res.circuits, sessions, interfaces)
    summary_rec = summarise(res.circuits, sessions, interfaces, suffix="_record")
    inside, of = band_count(summary)
    doc = {
        "version": STUDY_VERSION, "command": _command(),
        "course": course_spec({"name": course, "laps": circuits}).model_dump(),
        "riders": riders, "interfaces": interfaces, "sessions": sessions,
        "circuits_per_run": circuits, "seed": args.seed, "jobs": args.jobs,
        "metric_rate_hz": args.metric_rate_hz, "record_rate_hz": 500.0,
        "vehicles": {i: INTERFACE_VEHICLES[i] for i in interfaces},
        "fitted": fitted.model_dump(), "paper": PAPER, "paper_tests": PAPER_TESTS,
        "cells_in_paper_band": [inside, of],
        **_timing(res), **summary, "at_record_rate": summary_rec,
        "runs": res.runs, "circuits": res.circuits,
    }
    (out / "study.json").write_text(json.dumps(doc, indent=1) + "\n")
    plots = _plots(res, sessions, interfaces, course, circuits, out)
    print(documented_table(doc), end="")
    print(f"outputs: {out}/ (study.json, runs/*/signals.csv, "
          + ", ".join(p.name for p in plots) + ")")
    return _exit(res)


def _command() -> str:
    return "hil study " + " ".join(sys.argv[2:]) if sys.argv[1:2] == ["study"] else ""


def _timing(res: PlanOutcome) -> dict[str, Any]:
    return {"wall_s": round(res.wall_s, 3), "simulated_s": round(res.simulated_s, 3),
            "interrupted": res.interrupted}


def _plots(res: PlanOutcome, sessions: list[int], interfaces: list[str], course: str,
           circuits: int, out: Path) -> list[Path]:
    from hil.study.plots import plot_learning, plot_paths, plot_session

    crs = build_course(course_spec({"name": course, "laps": circuits}))
    plots = [plot_paths(crs, res.runs, i, out) for i in interfaces]
    plots += [plot_session(res.circuits, s, interfaces, out) for s in sessions]
    plots.append(plot_learning(res.circuits, interfaces, out))
    return plots


def _exit(res: PlanOutcome) -> int:
    if res.interrupted:
        print("hil study: interrupted", file=sys.stderr)
        return 130
    return 1 if any(r["verdict"] == "error" for r in res.runs) else 0
