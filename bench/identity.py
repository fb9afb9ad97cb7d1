"""The byte-identity check: a ``hil run`` output tree against a reference tree.

``python -m bench.identity OUT_DIR --against REF_DIR [--repo DIR]`` compares,
per scenario folder present in either tree:

- ``signals.csv``: the bytes;
- the CAN log (``can.blf`` / ``can.asc``, read with python-can's ``LogReader``):
  per frame the id, extended/remote/error/rx/FD flags, DLC, data, timestamp
  and channel, in order;
- ``report.json`` (the run's, at the top of the tree): each scenario's verdicts,
  checks, metrics, error and faults, everything but the wall times
  (``wall_time_s``, ``metrics.real_time_factor``, ``meta.wall_s``) and the
  output paths (``outputs``, ``meta.out``), which name the trees;

and that ``git status`` of the repository (``--repo``, default: the current
folder) shows no golden reference (``*.golden.npz``) changed. Traces
(``trace.rrd``) hold wall-clock data and are not compared.

Exit code 0 when everything is identical, 1 with one line per difference
(the first few of each kind), 2 for bad arguments. An optimisation that
claims "every output unchanged" passes this against a run of the code before it.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import can

#: report keys that measure the machine, not the run
_WALL_KEYS_SCENARIO = ("wall_time_s", "outputs")
_WALL_KEYS_METRICS = ("real_time_factor",)
_WALL_KEYS_META = ("wall_s", "out")
_LOG_NAMES = ("can.blf", "can.asc", "can.log")
_MAX_LINES_PER_KIND = 5


def _frames(path: Path) -> Iterator[tuple[Any, ...]]:
    """The comparable fields of every frame of a python-can log."""
    with can.LogReader(str(path)) as reader:
        for m in reader:
            yield (m.arbitration_id, m.is_extended_id, m.is_remote_frame, m.is_error_frame,
                   m.is_rx, m.is_fd, m.bitrate_switch, m.error_state_indicator, m.dlc,
                   bytes(m.data), m.timestamp, m.channel)


def compare_can_logs(out: Path, ref: Path) -> str | None:
    """None if both logs hold the same frames, else the first difference."""
    n = 0
    it_out, it_ref = _frames(out), _frames(ref)
    while True:
        a = next(it_out, None)
        b = next(it_ref, None)
        if a is None and b is None:
            return None
        if a != b:
            return f"frame {n}: {a!r} != reference {b!r}"
        n += 1


def _strip_report(d: dict[str, Any]) -> dict[str, Any]:
    d = dict(d)
    d["meta"] = {k: v for k, v in d.get("meta", {}).items() if k not in _WALL_KEYS_META}
    scenarios = []
    for s in d.get("scenarios", []):
        s = {k: v for k, v in s.items() if k not in _WALL_KEYS_SCENARIO}
        if isinstance(s.get("metrics"), dict):
            s["metrics"] = {k: v for k, v in s["metrics"].items()
                            if k not in _WALL_KEYS_METRICS}
        scenarios.append(s)
    d["scenarios"] = scenarios
    return d


def _scenario_key(s: dict[str, Any]) -> str:
    return f"{s.get('file')}::{s.get('name')}"


def compare_reports(out: Path, ref: Path) -> list[str]:
    """Differences between two ``report.json`` files, wall times ignored."""
    a = _strip_report(json.loads(out.read_text()))
    b = _strip_report(json.loads(ref.read_text()))
    diffs: list[str] = []
    sa = {_scenario_key(s): s for s in a["scenarios"]}
    sb = {_scenario_key(s): s for s in b["scenarios"]}
    for key in sorted(set(sa) | set(sb)):
        if key not in sa or key not in sb:
            diffs.append(f"report: scenario {key} only in {'reference' if key in sb else 'run'}")
            continue
        x, y = sa[key], sb[key]
        for field in sorted(set(x) | set(y)):
            if x.get(field) != y.get(field):
                diffs.append(f"report: {key} {field}: {json.dumps(x.get(field))[:200]} != "
                             f"reference {json.dumps(y.get(field))[:200]}")
    for field in ("meta", "summary", "version"):
        if a.get(field) != b.get(field):
            diffs.append(f"report: {field}: {a.get(field)!r} != reference {b.get(field)!r}")
    return diffs


def _scenario_dirs(root: Path) -> set[str]:
    return {p.name for p in root.iterdir() if p.is_dir()}


def compare_trees(out: Path, ref: Path) -> dict[str, list[str]]:
    """All differences between two ``hil run`` output trees, by kind."""
    diffs: dict[str, list[str]] = {"missing": [], "signals": [], "can_log": [], "report": []}
    do, dr = _scenario_dirs(out), _scenario_dirs(ref)
    for name in sorted(do ^ dr):
        diffs["missing"].append(f"{name}: only in {'reference' if name in dr else 'run'}")
    for name in sorted(do & dr):
        a, b = out / name, ref / name
        sa, sb = a / "signals.csv", b / "signals.csv"
        if sa.exists() != sb.exists():
            diffs["missing"].append(f"{name}/signals.csv: only in one tree")
        elif sa.exists() and sa.read_bytes() != sb.read_bytes():
            diffs["signals"].append(f"{name}/signals.csv: bytes differ")
        for log in _LOG_NAMES:
            la, lb = a / log, b / log
            if la.exists() != lb.exists():
                diffs["missing"].append(f"{name}/{log}: only in one tree")
            elif la.exists():
                why = compare_can_logs(la, lb)
                if why is not None:
                    diffs["can_log"].append(f"{name}/{log}: {why}")
    ra, rb = out / "report.json", ref / "report.json"
    if ra.exists() and rb.exists():
        diffs["report"] = compare_reports(ra, rb)
    elif ra.exists() or rb.exists():
        diffs["missing"].append("report.json: only in one tree")
    return diffs


def golden_changes(repo: Path) -> list[str] | None:
    """Golden references that ``git status`` shows changed (None: not a git tree)."""
    try:
        out = subprocess.run(["git", "status", "--porcelain", "--untracked-files=all"],
                             cwd=repo, capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return None
    return [line for line in out.splitlines() if line.rstrip().endswith(".golden.npz")]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.identity", description=__doc__.split(
        "\n\n")[0])
    ap.add_argument("out", type=Path, help="the hil run output folder to check")
    ap.add_argument("--against", type=Path, required=True,
                    help="the reference output folder (a run of the code before the change)")
    ap.add_argument("--repo", type=Path, default=Path("."),
                    help="the repository whose golden files must be unchanged (default .)")
    args = ap.parse_args(argv)
    for p in (args.out, args.against):
        if not (p / "report.json").is_file():
            print(f"bench.identity: {p}: not a hil run output folder (no report.json)",
                  file=sys.stderr)
            return 2
    diffs = compare_trees(args.out, args.against)
    goldens = golden_changes(args.repo)
    if goldens is None:
        print(f"bench.identity: {args.repo}: not a git work tree", file=sys.stderr)
        return 2
    diffs["golden"] = [f"golden changed: {g}" for g in goldens]
    n_scen = len(_scenario_dirs(args.out))
    total = 0
    for kind, lines in diffs.items():
        total += len(lines)
        for line in lines[:_MAX_LINES_PER_KIND]:
            print(f"DIFF {line}")
        if len(lines) > _MAX_LINES_PER_KIND:
            print(f"DIFF ... {len(lines) - _MAX_LINES_PER_KIND} more {kind} difference(s)")
    if total:
        print(f"bench.identity: {total} difference(s) against {args.against}")
        return 1
    print(f"bench.identity: identical: {n_scen} scenario folders (signals.csv bytes, CAN log "
          f"frames, report verdicts/checks/metrics), no golden changed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
