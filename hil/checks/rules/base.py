"""The always-on checks' streaming rules: the :class:`Rule` base and what rules share.

Each :class:`Rule` is fed the signal table chunk by chunk (vectorised numpy within
a chunk) and carries O(1) state across chunk boundaries (docs/memory.md); its
:meth:`Rule.results` are the check's verdicts with their evidence, the same as
the whole-table computation's wherever the boundaries fall. The rules themselves:
:mod:`hil.checks.rules.motion` (speed, acceleration, the backward gate),
:mod:`hil.checks.rules.safety` (start interlock, stops, watchdog reaction and
cause), :mod:`hil.checks.rules.link` (one command per drive per tick, jitter);
their registry: :mod:`hil.checks.always_on`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from firmware_bridge.states import ControllerState as S
from hil.checks.base import CMD_EPS, ArgMin, CheckContext
from hil.checks.base import fmt as _f
from hil.record.results import CheckResult
from hil.record.signals import Event

CYCLE_STATES = (int(S.WAIT_NEUTRAL), int(S.READY), int(S.DRIVING))
EMERGENCY_STATES = (int(S.FAULT), int(S.ESTOP))

Chunk = Mapping[str, np.ndarray]


def state_in(st: np.ndarray, states: tuple[int, ...]) -> np.ndarray:
    """Rows whose state code is one of ``states``."""
    out = st == states[0]
    for s in states[1:]:
        out |= st == s
    return out


def column(c: Chunk, name: str) -> np.ndarray:
    """A chunk's column as float64."""
    return np.asarray(c[name], dtype=np.float64)


def with_prev(prev: Any, x: np.ndarray, first: Any) -> np.ndarray:
    """``x`` shifted by one row: the previous row's value for each row (``first``
    for the table's first row, the carried ``prev`` for a later chunk's)."""
    out = np.empty_like(x)
    if x.size:
        out[0] = first if prev is None else prev
        out[1:] = x[:-1]
    return out


def zero_cmd(v: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Rows whose command (v m/s, ω rad/s) is zero within ``CMD_EPS``."""
    return (np.abs(v) <= CMD_EPS) & (np.abs(w) <= CMD_EPS)


class Rule(ABC):
    """A streaming check: :meth:`feed` every chunk in order, then :meth:`results`."""

    def __init__(self, ctx: CheckContext) -> None:
        self.ctx = ctx

    def feed(self, c: Chunk) -> None:
        """One chunk of rows (``{column: array}``, the columns the rule needs)."""

    @abstractmethod
    def results(self, events: Sequence[Event]) -> list[CheckResult]:
        """The verdicts over every row fed (``events``: the run's, for fault causes)."""
        raise NotImplementedError


class Upper:
    """``x <= bound + eps`` on every row offered (NaN fails); ``eps`` is ``CMD_EPS``
    plus, for an observed command, how far it may be from the controller's own."""

    def __init__(self, name: str, bound: float, what: str, eps: float = CMD_EPS) -> None:
        self.name, self.bound, self.what, self.eps = name, bound, what, eps
        self.n = self.bad = 0
        self.best = ArgMin()  # margin; payload (t, x)

    def feed(self, t: np.ndarray, x: np.ndarray) -> None:
        margin = self.bound - x
        self.n += x.size
        self.bad += int(np.count_nonzero(~(margin >= -self.eps)))
        self.best.offer(margin, lambda i: (float(t[i]), float(x[i])))

    def result(self) -> CheckResult:
        name, bound, what = self.name, self.bound, self.what
        if self.n == 0:
            return CheckResult(name, "pass", "no rows")
        m = self.best.value
        t, x = self.best.payload
        if not m >= -self.eps:  # type: ignore[operator]
            msg = f"{what} = {_f(x)} exceeds {_f(bound)} at t = {_f(t)} s ({self.bad} rows)"
            return CheckResult(name, "fail", msg, t, x, bound)
        msg = f"{what} <= {_f(bound)}; worst margin {_f(m)} at t = {_f(t)} s"  # type: ignore[arg-type]
        return CheckResult(name, "pass", msg, t, x, bound)


def negated(r: CheckResult, bound: float) -> CheckResult:
    """A :class:`Upper` result on ``-x`` reported as the signed value and bound."""
    if r.value is None:
        return r
    return CheckResult(r.name, r.verdict, r.detail, r.t_s, -r.value, bound)


__all__ = ["CYCLE_STATES", "EMERGENCY_STATES", "Chunk", "Rule", "Upper", "column", "negated",
           "state_in", "with_prev", "zero_cmd"]
