"""A scenario's own checks (its ``expect:`` entries) and their evaluation.

Each entry is a pydantic model selected by its ``check:`` key (a discriminated
union, :data:`Expectation`), always with a ``name``. Times are seconds of run
time (the ``t_s`` column); values are in the unit of the named signal column
(see :mod:`hil.signals`). Windows are closed: a row at time ``t`` is inside
when ``from_s <= t <= until_s`` (``until_s`` omitted: the end of the run),
give or take :data:`WINDOW_EPS_S` for float rounding of ``t_s``. Result names
are ``expect:<name>``.

Kinds:

- ``bounds``: ``min <= signal <= max`` on every row in the window.
- ``state_at``: the controller state at ``t_s`` (the last row at or before
  ``t_s``) is ``state``.
- ``reaches``: ``|signal - value| <= tolerance`` at some row in
  ``[from_s, from_s + within_s]``.
- ``never``: ``signal <op> value`` holds on no row in the window.
- ``always``: ``signal <op> value`` holds on every row in the window.

Signal names are validated against the column names by the scenario loader;
:func:`evaluate` still answers a missing signal with a clear ``fail`` result
(never an exception).
"""

from __future__ import annotations

import operator
from collections.abc import Callable, Sequence
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from firmware_bridge.bounds import MAX_MAGNITUDE, MAX_RUN_S
from firmware_bridge.states import ControllerState
from hil.checks import CheckResult, Verdict
from hil.signals import Signals

Op = Literal["<", "<=", ">", ">=", "==", "!="]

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

NonNegFloat = Annotated[float, Field(ge=0, le=MAX_RUN_S, allow_inf_nan=False)]
PosFloat = Annotated[float, Field(gt=0, le=MAX_RUN_S, allow_inf_nan=False)]
FiniteFloat = Annotated[float, Field(ge=-MAX_MAGNITUDE, le=MAX_MAGNITUDE, allow_inf_nan=False)]
SignalName = Annotated[str, Field(min_length=1, max_length=200)]


class _Base(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = Field(min_length=1, max_length=200,
                      description="name of the check in the report")


class _Windowed(_Base):
    from_s: NonNegFloat = Field(default=0.0, description="window start, s of run time")
    until_s: NonNegFloat | None = Field(
        default=None, description="window end, s (default: end of run)"
    )

    @model_validator(mode="after")
    def _window(self) -> _Windowed:
        if self.until_s is not None and not self.until_s > self.from_s:
            raise ValueError("until_s must be after from_s")
        return self


class BoundsExpect(_Windowed):
    """``min <= signal <= max`` on every row of the window (either bound may be omitted)."""

    check: Literal["bounds"]
    signal: SignalName
    min: FiniteFloat | None = None
    max: FiniteFloat | None = None

    @model_validator(mode="after")
    def _bounds(self) -> BoundsExpect:
        if self.min is None and self.max is None:
            raise ValueError("bounds needs min or max (or both)")
        if self.min is not None and self.max is not None and self.min > self.max:
            raise ValueError("min must not exceed max")
        return self


class StateAtExpect(_Base):
    """The controller state at ``t_s`` (the last row at or before it) is ``state``."""

    check: Literal["state_at"]
    t_s: NonNegFloat
    state: str = Field(description="a ControllerState name, e.g. DRIVING")

    @field_validator("state")
    @classmethod
    def _state(cls, v: str) -> str:
        up = v.upper()
        if up not in ControllerState.__members__:
            names = ", ".join(ControllerState.__members__)
            raise ValueError(f"unknown state {v!r}, expected one of {names}")
        return up


class ReachesExpect(_Base):
    """``|signal - value| <= tolerance`` at some row in ``[from_s, from_s + within_s]``."""

    check: Literal["reaches"]
    signal: SignalName
    value: FiniteFloat
    tolerance: NonNegFloat = 0.0
    within_s: PosFloat
    from_s: NonNegFloat = 0.0


class NeverExpect(_Windowed):
    """``signal <op> value`` holds on no row of the window."""

    check: Literal["never"]
    signal: SignalName
    op: Op
    value: FiniteFloat


class AlwaysExpect(_Windowed):
    """``signal <op> value`` holds on every row of the window."""

    check: Literal["always"]
    signal: SignalName
    op: Op
    value: FiniteFloat


Expectation = Annotated[
    BoundsExpect | StateAtExpect | ReachesExpect | NeverExpect | AlwaysExpect,
    Field(discriminator="check"),
]


def expectation_signals(e: Expectation) -> tuple[str, ...]:
    """The signal columns an expectation reads (for the loader's name validation)."""
    if isinstance(e, StateAtExpect):
        return ("state",)
    return (e.signal,)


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


def _eval_bounds(e: BoundsExpect, t: np.ndarray, x: np.ndarray) -> CheckResult:
    m = _window_mask(t, e.from_s, e.until_s)
    win = _window_text(e.from_s, e.until_s)
    if not m.any():
        return CheckResult(e.name, "fail", f"no rows in window {win}")
    tw, xw = t[m], x[m]
    lo = -np.inf if e.min is None else e.min
    hi = np.inf if e.max is None else e.max
    margin = np.minimum(xw - lo, hi - xw)  # NaN stays NaN: argmin finds it, a violation
    i = int(np.argmin(margin))
    bound = lo if (xw[i] - lo) <= (hi - xw[i]) else hi
    if e.min is None:
        rng = f"<= {_fmt(hi)}"
    elif e.max is None:
        rng = f">= {_fmt(lo)}"
    else:
        rng = f"in [{_fmt(lo)}, {_fmt(hi)}]"
    if not margin[i] >= 0:
        bad = np.flatnonzero(~(margin >= 0))
        return CheckResult(
            e.name,
            "fail",
            f"{e.signal} = {_fmt(xw[i])} not {rng} at t = {_fmt(tw[i])} s (worst; first at "
            f"t = {_fmt(tw[bad[0]])} s, {bad.size} rows in {win})",
            float(tw[i]),
            float(xw[i]),
            float(bound),
        )
    return CheckResult(
        e.name,
        "pass",
        f"{e.signal} {rng} in {win}; worst margin {_fmt(margin[i])}",
        float(tw[i]),
        float(xw[i]),
        float(bound),
    )


def _eval_state_at(e: StateAtExpect, t: np.ndarray, s: np.ndarray) -> CheckResult:
    want = ControllerState[e.state]
    i = int(np.searchsorted(t, e.t_s + WINDOW_EPS_S, side="right")) - 1
    if i < 0:
        return CheckResult(e.name, "fail", f"no row at or before t = {_fmt(e.t_s)} s")
    got = ControllerState(int(s[i]))
    verdict: Verdict = "pass" if got == want else "fail"
    return CheckResult(
        e.name,
        verdict,
        f"state at t = {_fmt(float(t[i]))} s is {got.name}, expected {want.name}",
        float(t[i]),
        float(got),
        float(want),
    )


def _eval_reaches(e: ReachesExpect, t: np.ndarray, x: np.ndarray) -> CheckResult:
    until = e.from_s + e.within_s
    m = _window_mask(t, e.from_s, until)
    win = _window_text(e.from_s, until)
    if not m.any():
        return CheckResult(e.name, "fail", f"no rows in window {win}")
    tw, xw = t[m], x[m]
    err = np.abs(xw - e.value)
    hit = np.flatnonzero(err <= e.tolerance)
    target = f"{_fmt(e.value)} ± {_fmt(e.tolerance)}"
    if hit.size:
        i = int(hit[0])
        return CheckResult(
            e.name,
            "pass",
            f"{e.signal} reached {target} at t = {_fmt(tw[i])} s"
            f" ({_fmt(tw[i] - e.from_s)} s after {_fmt(e.from_s)} s, bound {_fmt(e.within_s)} s)",
            float(tw[i]),
            float(xw[i]),
            e.value,
        )
    err = np.where(np.isnan(err), np.inf, err)
    i = int(np.argmin(err))
    return CheckResult(
        e.name,
        "fail",
        f"{e.signal} never reached {target} in {win}; closest {_fmt(xw[i])} at t = {_fmt(tw[i])} s",
        float(tw[i]),
        float(xw[i]),
        e.value,
    )


def _eval_op(e: NeverExpect | AlwaysExpect, t: np.ndarray, x: np.ndarray) -> CheckResult:
    m = _window_mask(t, e.from_s, e.until_s)
    win = _window_text(e.from_s, e.until_s)
    if not m.any():
        return CheckResult(e.name, "fail", f"no rows in window {win}")
    tw, xw = t[m], x[m]
    holds = OPS[e.op](xw, e.value)
    bad = holds if isinstance(e, NeverExpect) else ~holds
    cond = f"{e.signal} {e.op} {_fmt(e.value)}"
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        what = "holds" if isinstance(e, NeverExpect) else "does not hold"
        return CheckResult(
            e.name,
            "fail",
            f"{cond} {what} at t = {_fmt(tw[i])} s (first of {int(bad.sum())} rows in {win})",
            float(tw[i]),
            float(xw[i]),
            e.value,
        )
    i = int(np.argmin(np.abs(xw - e.value)))
    word = "never" if isinstance(e, NeverExpect) else "always"
    return CheckResult(
        e.name,
        "pass",
        f"{word} {cond} in {win}; closest {_fmt(xw[i])} at t = {_fmt(tw[i])} s",
        float(tw[i]),
        float(xw[i]),
        e.value,
    )


def evaluate(expectations: Sequence[Expectation], signals: Signals) -> list[CheckResult]:
    """Evaluate a scenario's ``expect`` entries on a run; one result per entry, in order.

    A signal absent from the table gives a ``fail`` naming it (no exception).
    """
    t = signals.columns.get("t_s")
    out: list[CheckResult] = []
    for e in expectations:
        name = f"expect:{e.name}"
        col = expectation_signals(e)[0]
        if t is None or col not in signals.columns:
            missing = "t_s" if t is None else col
            out.append(
                CheckResult(name, "fail", f"signal {missing!r} is not in the recorded table")
            )
            continue
        x = signals.columns[col]
        if isinstance(e, BoundsExpect):
            r = _eval_bounds(e, t, x)
        elif isinstance(e, StateAtExpect):
            r = _eval_state_at(e, t, x)
        elif isinstance(e, ReachesExpect):
            r = _eval_reaches(e, t, x)
        else:
            r = _eval_op(e, t, x)
        out.append(CheckResult(name, r.verdict, r.detail, r.t_s, r.value, r.bound))
    return out
