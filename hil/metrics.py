"""The paper's evaluation metrics (DESIGN.md section 10), over recorded arrays.

All inputs are arrays of one run, one element per recorded tick (the motion
ticks of :mod:`hil.signals`), times in seconds.

* **Task window** [t_0, t_f]: given explicitly, else from the first to the
  last tick where the command moves (|v| > ``moving_v_mps`` or
  |ω| > ``moving_omega_radps``); completion time T = t_f − t_0 (s).
* **Jerk** ``J = (1/(T·N)) Σ_{i=2..N} ‖ξ̇_i‖`` over the velocity command
  ξ = [v, ω] in the window, ξ̇_i = (ξ_i − ξ_{i−1}) / (t_i − t_{i−1}) by finite
  differences, ‖·‖ Euclidean (mixing m/s² and rad/s², as the paper does), N
  the number of ticks in the window. Units: (m/s² ⊕ rad/s²) / s.
* **Fluency** ``F = (1/N) Σ_{i=2..N} (1 − |Λ_i − Λ_{i−1}|)`` over the
  normalised user input Λ. For the torso interface Λ_i is the pair
  (δ_i + 1)/2 ∈ [0, 1] (COP) and min(P_i / P_max, 1) ∈ [0, 1] (drive
  pressure), and |Λ_i − Λ_{i−1}| is the larger of the two components'
  changes, so every term lies in [0, 1] and F ∈ [0, 1) (× 100 for the
  paper's percent). F depends on the sampling rate: repeated samples (intent
  at 150 Hz recorded at 500 Hz) count as steady input.
* max |v| (m/s), max |ω| (rad/s) over the whole run; distance = path length
  Σ‖Δ(x, y)‖ (m); the final pose.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class Metrics:
    """One run's metrics (units in the names); ``completion_time_s`` is 0 when idle."""

    t0_s: float
    tf_s: float
    completion_time_s: float
    jerk: float
    fluency: float
    max_abs_v_mps: float
    max_abs_omega_radps: float
    distance_m: float
    final_x_m: float
    final_y_m: float
    final_heading_rad: float

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def _arr(a: object) -> np.ndarray:
    return np.asarray(a, dtype=float)


def task_window(t_s: np.ndarray, v_mps: np.ndarray, omega_radps: np.ndarray, *,
                moving_v_mps: float = 0.0, moving_omega_radps: float = 0.0
                ) -> tuple[int, int] | None:
    """(first, last) tick index where the command moves, or None if it never does."""
    moving = (np.abs(v_mps) > moving_v_mps) | (np.abs(omega_radps) > moving_omega_radps)
    idx = np.flatnonzero(moving)
    if idx.size == 0:
        return None
    return int(idx[0]), int(idx[-1])


def jerk(t_s: np.ndarray, v_mps: np.ndarray, omega_radps: np.ndarray) -> float:
    """J = (1/(T·N)) Σ ‖ξ̇_i‖ over the given ticks (see module docstring); 0 if T = 0."""
    t, v, w = _arr(t_s), _arr(v_mps), _arr(omega_radps)
    n = t.size
    if n < 2 or t[-1] <= t[0]:
        return 0.0
    dt = np.diff(t)
    if (dt <= 0).any():
        raise ValueError("t_s must be strictly increasing")
    rate = np.hypot(np.diff(v) / dt, np.diff(w) / dt)
    return float(rate.sum() / ((t[-1] - t[0]) * n))


def normalised_input(cop: np.ndarray, pressure: np.ndarray, p_max: float) -> np.ndarray:
    """Λ as (N, 2): ((δ + 1)/2, min(P/P_max, 1)), both clipped to [0, 1]."""
    lam_cop = np.clip((_arr(cop) + 1.0) / 2.0, 0.0, 1.0)
    lam_p = np.clip(_arr(pressure) / p_max, 0.0, 1.0)
    return np.stack([lam_cop, lam_p], axis=1)


def fluency(lam: np.ndarray) -> float:
    """F = (1/N) Σ_{i≥2} (1 − |Λ_i − Λ_{i−1}|); Λ (N,) or (N, k) in [0, 1] (max-norm)."""
    a = _arr(lam)
    n = a.shape[0]
    if n < 2:
        return 0.0
    d = np.abs(np.diff(a, axis=0))
    step = d if d.ndim == 1 else d.max(axis=1)
    return float((1.0 - step).sum() / n)


def compute_metrics(t_s: np.ndarray, v_mps: np.ndarray, omega_radps: np.ndarray,
                    cop: np.ndarray, pressure: np.ndarray, x_m: np.ndarray, y_m: np.ndarray,
                    heading_rad: np.ndarray, *, p_max: float,
                    window_s: tuple[float, float] | None = None,
                    moving_v_mps: float = 0.0, moving_omega_radps: float = 0.0) -> Metrics:
    """All metrics of one run (module docstring).

    Args:
        t_s: tick times (s), strictly increasing; the rest are per tick.
        v_mps, omega_radps: the velocity command ξ.
        cop, pressure: the user input δ and P (calibrated units).
        x_m, y_m, heading_rad: the plant's pose.
        p_max: P_max for normalising P.
        window_s: explicit task window (t_0, t_f) in s; default: the moving span.
        moving_v_mps, moving_omega_radps: what counts as moving for the window.

    Raises:
        ValueError: arrays of different lengths, or t_s not increasing.
    """
    t = _arr(t_s)
    cols = [_arr(a) for a in (v_mps, omega_radps, cop, pressure, x_m, y_m, heading_rad)]
    if any(c.shape != t.shape for c in cols):
        raise ValueError("all metric inputs must have the shape of t_s")
    v, w, dlt, p, x, y, th = cols
    if t.size == 0:
        return Metrics(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    if window_s is not None:
        sel = np.flatnonzero((t >= window_s[0]) & (t <= window_s[1]))
        span = (int(sel[0]), int(sel[-1])) if sel.size else None
    else:
        span = task_window(t, v, w, moving_v_mps=moving_v_mps,
                           moving_omega_radps=moving_omega_radps)
    if span is None:
        t0 = tf = float(t[0])
        j = f = 0.0
    else:
        a, b = span[0], span[1] + 1
        t0, tf = float(t[a]), float(t[b - 1])
        j = jerk(t[a:b], v[a:b], w[a:b])
        f = fluency(normalised_input(dlt[a:b], p[a:b], p_max))
    return Metrics(
        t0_s=t0, tf_s=tf, completion_time_s=tf - t0, jerk=j, fluency=f,
        max_abs_v_mps=float(np.abs(v).max()), max_abs_omega_radps=float(np.abs(w).max()),
        distance_m=float(np.hypot(np.diff(x), np.diff(y)).sum()),
        final_x_m=float(x[-1]), final_y_m=float(y[-1]), final_heading_rad=float(th[-1]),
    )


def metrics_from_columns(columns: Mapping[str, np.ndarray], *, p_max: float,
                         window_s: tuple[float, float] | None = None) -> Metrics:
    """:func:`compute_metrics` over a signal table (``hil.signals.Signals.columns``):
    ξ = (``v_cmd_mps``, ``omega_cmd_radps``), input (``cop``, ``pressure``), pose.

    Raises:
        KeyError: a needed column is missing.
    """
    c = columns
    return compute_metrics(c["t_s"], c["v_cmd_mps"], c["omega_cmd_radps"], c["cop"],
                           c["pressure"], c["x_m"], c["y_m"], c["heading_rad"],
                           p_max=p_max, window_s=window_s)


__all__ = ["Metrics", "compute_metrics", "fluency", "jerk", "metrics_from_columns",
           "normalised_input", "task_window"]
