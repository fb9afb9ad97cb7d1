"""The always-on checks of every run (DESIGN.md section 7), over a Signals table."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

Verdict = Literal["pass", "fail"]


@dataclass(frozen=True, slots=True)
class CheckResult:
    """One check's verdict with its evidence.

    ``t_s``, ``value`` and ``bound`` are the worst (or first) violation on a
    fail, and the point of smallest margin on a pass (``None`` when there is no
    such point, e.g. nothing to check); units are those of the checked signal.
    """

    name: str
    verdict: Verdict
    detail: str
    t_s: float | None = None
    value: float | None = None
    bound: float | None = None

    @property
    def passed(self) -> bool:
        return self.verdict == "pass"
