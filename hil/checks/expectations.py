"""A scenario's own checks (its ``expect:`` entries) and their evaluation.

Each entry is a pydantic model selected by its ``check:`` key (a discriminated
union, :data:`Expectation`), always with a ``name``. Times are seconds of run
time (the ``t_s`` column); values are in the unit of the named signal column
(see :mod:`hil.record.signals`). Windows are closed: a row at time ``t`` is inside
when ``from_s <= t <= until_s`` (``until_s`` omitted: the end of the run),
give or take :data:`WINDOW_EPS_S` for float rounding of ``t_s``. Result names
are ``expect:<name>``.

Kinds:

- ``bounds``: ``min <= signal <= max`` on every row in the window.
- ``state_at``: the controller state at ``t_s`` (the last row at or before
  ``t_s``) is ``state``.
- ``reaches``: ``|signal - value| <= tolerance`` at some row in
  ``[from_s, from_s + within_s]`` (observed on a bus, process mode and its capture: the
  deadline plus the observation's delivery tolerance, as the always-on checks' reaction
  bounds; the detail says so).
- ``never``: ``signal <op> value`` holds on no row in the window.
- ``always``: ``signal <op> value`` holds on every row in the window.

Signal names are validated against the column names by the scenario loader;
:func:`evaluate` still answers a missing signal with a clear ``fail`` result
(never an exception).
"""

from __future__ import annotations

import operator
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable, Mapping, Sequence

import numpy as np

from firmware_bridge.states import ControllerState
from hil.checks.base import ArgMin
from hil.record.results import CheckResult, Verdict
from hil.record.signals import Signals
from hil.scenario.expect import (
    AlwaysExpect,
    BoundsExpect,
    Expectation,
    NeverExpect,
    ReachesExpect,
    StateAtExpect,
    expectation_signals,
)

#: comparison operators of ``never`` / ``always``, on numpy arrays
OPS: dict[str, Callable[[np.ndarray, float], np.ndarray]] = {
    "<": operator.lt,
    "<=": operator.le,
    ">": operator.gt,
    ">=": operator.ge,
    "==": operator.eq,
    "!=": operator.ne,
}

#: rows this close (s) outside a window's ends count as inside (float rounding of t_s)
WINDOW_EPS_S = 1e-9

def _fmt(x: float) -> str:
    return f"{x:.6g}"


def _window_mask(t: np.ndarray, from_s: float, until_s: float | None) -> np.ndarray:
    m = t >= from_s - WINDOW_EPS_S
    if until_s is not None:
        m &= t <= until_s + WINDOW_EPS_S
    return m


def _window_text(from_s: float, until_s: float | None) -> str:
    end = "end" if until_s is None else f"{_fmt(until_s)} s"
    return f"[{_fmt(from_s)} s, {end}]"


class _Eval(ABC):
    """One expectation as a streaming pass: :meth:`feed` the rows of the window's
    signal in chunks (times s, values), then :meth:`result`; O(1) state."""

    def __init__(self, e: Expectation) -> None:
        self.e = e
        self.n = 0  # rows in the window

    @abstractmethod
    def feed(self, t: np.ndarray, x: np.ndarray) -> None:
        raise NotImplementedError

    @abstractmethod
    def result(self) -> CheckResult:
        raise NotImplementedError


class _Bounds(_Eval):
    e: BoundsExpect

    def __init__(self, e: BoundsExpect, slack: float = 0.0) -> None:
        super().__init__(e)
        self.slack = slack
        self.lo = -np.inf if e.min is None else e.min
        self.hi = np.inf if e.max is None else e.max
        self.worst = ArgMin()  # payload: (t, x)
        self.bad = 0
        self.first_bad: float | None = None

    def feed(self, t: np.ndarray, x: np.ndarray) -> None:
        m = _window_mask(t, self.e.from_s, self.e.until_s)
        tw, xw = t[m], x[m]
        self.n += tw.size
        margin = np.minimum(xw - self.lo, self.hi - xw)  # NaN stays NaN: a violation
        if self.slack:
            margin = margin + self.slack
        bad = np.flatnonzero(~(margin >= 0))
        if bad.size:
            self.bad += bad.size
            if self.first_bad is None:
                self.first_bad = float(tw[bad[0]])
        self.worst.offer(margin, lambda i: (float(tw[i]), float(xw[i])))

    def result(self) -> CheckResult:
        e, lo, hi = self.e, self.lo, self.hi
        win = _window_text(e.from_s, e.until_s)
        if self.n == 0:
            return CheckResult(e.name, "fail", f"no rows in window {win}")
        ti, xi = self.worst.payload
        bound = lo if (xi - lo) <= (hi - xi) else hi
        if e.min is None:
            rng = f"<= {_fmt(hi)}"
        elif e.max is None:
            rng = f">= {_fmt(lo)}"
        else:
            rng = f"in [{_fmt(lo)}, {_fmt(hi)}]"
        if self.first_bad is not None:
            return CheckResult(
                e.name, "fail",
                f"{e.signal} = {_fmt(xi)} not {rng} at t = {_fmt(ti)} s (worst; first at "
                f"t = {_fmt(self.first_bad)} s, {self.bad} rows in {win})",
                ti, xi, float(bound))
        worst = self.worst.value
        assert worst is not None
        return CheckResult(e.name, "pass", f"{e.signal} {rng} in {win}; worst margin {_fmt(worst)}",
                           ti, xi, float(bound))


class _StateAt(_Eval):
    e: StateAtExpect

    def __init__(self, e: StateAtExpect) -> None:
        super().__init__(e)
        self.row: tuple[float, float] | None = None  # the last row at or before t_s

    def feed(self, t: np.ndarray, x: np.ndarray) -> None:
        i = int(np.searchsorted(t, self.e.t_s + WINDOW_EPS_S, side="right")) - 1
        if i >= 0:
            self.row = (float(t[i]), float(x[i]))

    def result(self) -> CheckResult:
        e = self.e
        want = ControllerState[e.state]
        if self.row is None:
            return CheckResult(e.name, "fail", f"no row at or before t = {_fmt(e.t_s)} s")
        ti, si = self.row
        got = ControllerState(int(si))
        verdict: Verdict = "pass" if got == want else "fail"
        return CheckResult(e.name, verdict,
                           f"state at t = {_fmt(ti)} s is {got.name}, expected {want.name}",
                           ti, float(got), float(want))


class _Reaches(_Eval):
    e: ReachesExpect

    def __init__(self, e: ReachesExpect, slack: float = 0.0, late_s: float = 0.0) -> None:
        super().__init__(e)
        self.tolerance = e.tolerance + slack if slack else e.tolerance
        #: how much later than the deadline a row may still count, s (observed on a bus)
        self.late_s = late_s
        self.until = e.from_s + e.within_s + late_s
        self.hit: tuple[float, float] | None = None
        self.closest = ArgMin()  # |error| (NaN as inf); payload (t, x)

    def feed(self, t: np.ndarray, x: np.ndarray) -> None:
        if self.hit is not None:
            return
        m = _window_mask(t, self.e.from_s, self.until)
        tw, xw = t[m], x[m]
        self.n += tw.size
        err = np.abs(xw - self.e.value)
        hit = np.flatnonzero(err <= self.tolerance)
        if hit.size:
            self.hit = (float(tw[hit[0]]), float(xw[hit[0]]))
            return
        err = np.where(np.isnan(err), np.inf, err)
        self.closest.offer(err, lambda i: (float(tw[i]), float(xw[i])))

    def result(self) -> CheckResult:
        e = self.e
        win = _window_text(e.from_s, self.until)
        target = f"{_fmt(e.value)} ± {_fmt(e.tolerance)}"
        bound = (f"{_fmt(e.within_s)} s" if not self.late_s else
                 f"{_fmt(e.within_s)} s + {_fmt(self.late_s)} s delivery tolerance")
        if self.hit is not None:
            ti, xi = self.hit
            return CheckResult(
                e.name, "pass",
                f"{e.signal} reached {target} at t = {_fmt(ti)} s"
                f" ({_fmt(ti - e.from_s)} s after {_fmt(e.from_s)} s, bound {bound})",
                ti, xi, e.value)
        if self.n == 0:
            return CheckResult(e.name, "fail", f"no rows in window {win}")
        ti, xi = self.closest.payload
        late = f" (bound {bound})" if self.late_s else ""
        return CheckResult(
            e.name, "fail",
            f"{e.signal} never reached {target} in {win}{late}; closest {_fmt(xi)} at "
            f"t = {_fmt(ti)} s", ti, xi, e.value)


class _Op(_Eval):
    e: NeverExpect | AlwaysExpect

    def __init__(self, e: NeverExpect | AlwaysExpect) -> None:
        super().__init__(e)
        self.bad = 0
        self.first: tuple[float, float] | None = None
        self.closest = ArgMin()  # |x - value|; payload (t, x)

    def feed(self, t: np.ndarray, x: np.ndarray) -> None:
        e = self.e
        m = _window_mask(t, e.from_s, e.until_s)
        tw, xw = t[m], x[m]
        self.n += tw.size
        holds = OPS[e.op](xw, e.value)
        bad = np.flatnonzero(holds if isinstance(e, NeverExpect) else ~holds)
        if bad.size:
            self.bad += bad.size
            if self.first is None:
                self.first = (float(tw[bad[0]]), float(xw[bad[0]]))
        if self.first is None:
            self.closest.offer(np.abs(xw - e.value), lambda i: (float(tw[i]), float(xw[i])))

    def result(self) -> CheckResult:
        e = self.e
        win = _window_text(e.from_s, e.until_s)
        if self.n == 0:
            return CheckResult(e.name, "fail", f"no rows in window {win}")
        cond = f"{e.signal} {e.op} {_fmt(e.value)}"
        if self.first is not None:
            ti, xi = self.first
            what = "holds" if isinstance(e, NeverExpect) else "does not hold"
            return CheckResult(
                e.name, "fail",
                f"{cond} {what} at t = {_fmt(ti)} s (first of {self.bad} rows in {win})",
                ti, xi, e.value)
        ti, xi = self.closest.payload
        word = "never" if isinstance(e, NeverExpect) else "always"
        return CheckResult(e.name, "pass",
                           f"{word} {cond} in {win}; closest {_fmt(xi)} at t = {_fmt(ti)} s",
                           ti, xi, e.value)


def _evaluator(e: Expectation, slack: float = 0.0, late_s: float = 0.0) -> _Eval:
    if isinstance(e, BoundsExpect):
        return _Bounds(e, slack)
    if isinstance(e, StateAtExpect):
        return _StateAt(e)
    if isinstance(e, ReachesExpect):
        return _Reaches(e, slack, late_s)
    return _Op(e)


class ExpectStream:
    """A scenario's ``expect`` entries as one streaming pass over the table:
    :meth:`feed` each chunk in order (a recorder sink), then :meth:`results`.
    ``columns``: the names the table has (an entry on another signal fails,
    naming it). ``slack``: per signal, how far an observed value may be from the
    controller's own (process mode's commands rounded on the bus): ``bounds`` and
    ``reaches`` accept that much more; none by default. ``late_s``: how much later than
    its deadline a ``reaches`` row may come (s; a table observed on a bus: the
    observation's delivery tolerance, which the always-on checks' reaction bounds
    also get); 0 by default."""

    def __init__(self, expectations: Sequence[Expectation], columns: Iterable[str],
                 slack: Mapping[str, float] | None = None, late_s: float = 0.0) -> None:
        have = set(columns)
        slack = slack or {}
        #: (entry, its signal, its evaluator, or the missing column that stops it)
        self._items: list[tuple[Expectation, str, _Eval | str]] = []
        for e in expectations:
            col = expectation_signals(e)[0]
            missing = "t_s" if "t_s" not in have else col if col not in have else None
            self._items.append((e, col, missing if missing
                                else _evaluator(e, slack.get(col, 0.0), late_s)))

    def feed(self, chunk: Mapping[str, np.ndarray]) -> None:
        """The next rows of the table (``{column: array}``)."""
        for _, col, ev in self._items:
            if not isinstance(ev, str):
                ev.feed(chunk["t_s"], chunk[col])

    def results(self) -> list[CheckResult]:
        """One result per entry, in order, named ``expect:<name>``."""
        out: list[CheckResult] = []
        for e, _, ev in self._items:
            name = f"expect:{e.name}"
            if isinstance(ev, str):
                out.append(CheckResult(name, "fail", f"signal {ev!r} is not in the recorded table"))
                continue
            r = ev.result()
            out.append(CheckResult(name, r.verdict, r.detail, r.t_s, r.value, r.bound))
        return out


def evaluate(expectations: Sequence[Expectation], signals: Signals,
             slack: Mapping[str, float] | None = None, late_s: float = 0.0,
             ) -> list[CheckResult]:
    """Evaluate a scenario's ``expect`` entries on a table in memory (the streaming
    pass fed with it as one chunk); one result per entry, in order; ``slack`` and
    ``late_s`` as in :class:`ExpectStream`.

    A signal absent from the table gives a ``fail`` naming it (no exception).
    """
    stream = ExpectStream(expectations, signals.columns, slack, late_s)
    stream.feed(signals.columns)
    return stream.results()
