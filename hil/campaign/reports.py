"""``report.json`` and ``junit.xml`` of a campaign (``hil fuzz``) or a sweep (``hil sweep``).

The layout of ``hil run``'s report (:func:`hil.outputs.report.report_dict`), with
``meta.interrupted``, ``summary.interrupted`` (whether it was) and
``summary.planned`` (how many scenarios it planned), then the campaign's own
section: ``shrunk`` (``hil fuzz``) or ``cells`` (``hil sweep``). An interrupted run
is not OK: ``summary.ok`` false, and in junit.xml one more test case,
``(interrupted)``, with an error saying how many of the planned finished.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, TypedDict

from hil.campaign.fuzz_campaign import ShrinkSummary
from hil.campaign.sweep import CellRow
from hil.outputs.junit import write_junit_xml
from hil.outputs.report import Report, ScenarioResult, report_dict


class WorstStop(TypedDict):
    """The longest stopping distance of a campaign (``stop.distance``): the scenario,
    the stop's time (s), distance (m) and bound (m), its check's detail, and over how
    many scenarios that judged a stop."""

    scenario: str | None
    t_s: float | None
    distance_m: float | None
    bound_m: float | None
    detail: str
    scenarios: int


class CampaignReport(Report, total=False):
    """report.json of a campaign (``shrunk``, ``worst_stop``) or a sweep (``cells``)."""

    shrunk: list[ShrinkSummary]
    cells: list[CellRow]
    worst_stop: WorstStop


def worst_stop(results: Sequence[ScenarioResult]) -> WorstStop:
    """The longest stopping distance over the results' ``stop.distance`` checks (a
    failed one first: the one most over its bound)."""
    found = [(r.name, c) for r in results for c in r.checks
             if c.name == "stop.distance" and c.value is not None]
    if not found:
        return WorstStop(scenario=None, t_s=None, distance_m=None, bound_m=None,
                         detail="no stop in any scenario", scenarios=0)
    failed = [(n, c) for n, c in found if c.failed]
    if failed:
        name, c = max(failed, key=lambda nc: (nc[1].value or 0.0) - (nc[1].bound or 0.0))
    else:
        name, c = max(found, key=lambda nc: nc[1].value or 0.0)
    return WorstStop(scenario=name, t_s=c.t_s, distance_m=c.value, bound_m=c.bound,
                     detail=c.detail, scenarios=len(found))


def write_reports(out: Path, results: Sequence[ScenarioResult], meta: Mapping[str, Any], *,
                  interrupted: bool, total: int, shrunk: list[ShrinkSummary] | None = None,
                  cells: list[CellRow] | None = None,
                  stop: WorstStop | None = None) -> CampaignReport:
    """Write ``out/report.json`` and ``out/junit.xml`` (module docstring) of ``total``
    planned scenarios, of which ``results`` finished; returns the report.

    Raises:
        OSError: a file cannot be written.
    """
    base = report_dict(results, {**meta, "interrupted": interrupted})
    rep = CampaignReport(**base)
    rep["summary"]["interrupted"] = interrupted
    rep["summary"]["planned"] = total
    if interrupted:
        rep["summary"]["ok"] = False
    if shrunk is not None:
        rep["shrunk"] = shrunk
    if cells is not None:
        rep["cells"] = cells
    if stop is not None:
        rep["worst_stop"] = stop
    (out / "report.json").write_text(
        json.dumps(rep, indent=2, ensure_ascii=False, allow_nan=False) + "\n", encoding="utf-8")
    write_junit_xml(out / "junit.xml", results,
                    unfinished=(len(results), total) if interrupted else None)
    return rep


__all__ = ["CampaignReport", "WorstStop", "worst_stop", "write_reports"]
