"""The synthetic rider: a contact model that turns postures into ADC channel values.

The rider's trunk touches the bar in a pressure *blob*, a Gaussian of width
σ (m) centred at ``x_c`` on the bar. For requested COP δ* (normalised, the
units of intent's δ) and pressure fraction π (of P_max), sample t, every
channel j of column i (position x_i, normalised s_i) reads::

    blob_i  = π · P_max · exp(−(x_i − x_c)² / 2σ²) / max_k exp(−(x_k − x_c)² / 2σ²)
    raw_j   = z + baseline · w_j + w_j · blob_i + noise
    thumb   = z + f · thumb_full_press + noise          (f ∈ [0, 1] per pad)

then quantised to ``adc.lsb`` and clipped to ``[adc.min_value, adc.max_value]``;
z is a constant zero offset (default 0), noise is N(0, noise_std_adc²) per
channel and sample, w_j the sensor's sensitivity multiplier.

Calibration of the blob (so a nominal rider, w = 1, no noise, no baseline,
read with the nominal profile α = 1, z = 0, gives back what was asked):

* amplitude: dividing by the largest column weight makes the most loaded
  column read exactly π·P_max, so P = max_i p̃_i = π·P_max;
* centre: the COP of a sampled Gaussian is *not* x_c/half_span (the bar is
  finite, the sensors discrete), but it is strictly increasing in x_c (a
  Gaussian location family is an exponential family in x_c/σ², whose mean of
  s increases). So a table δ(x_c) over x_c ∈ [x_1 − 4σ, x_n + 4σ] is
  inverted by interpolation: δ equals δ* to ~1e-5 wherever δ* lies inside
  ``cop_range``. Beyond it (only the very bar ends: about ±0.995 for the
  nominal σ = 40 mm on the 5-FSR bar, about ±0.97 for the widest named rider),
  δ* is clamped there: a small bias towards the centre at the extremes.

Per-rider parameters from body measures (``riders.yaml``, section
``mapping``; BMI = weight/height², xs = xiphisternum-to-bar distance):

* contact width ``σ = sigma_ref_m · (BMI/bmi_ref)^sigma_bmi_exponent ·
  (xs/xiphisternum_ref_m)^sigma_xiphisternum_exponent`` (softer, wider contact
  for a higher BMI and for a bar lower on the abdomen);
* gain ``g = (weight/weight_ref_kg)^gain_weight_exponent`` (a heavier rider
  presses harder for the same intention);
* curvature ``c = curvature_per_bmi · (BMI − bmi_ref)/bmi_ref`` (a rounder
  abdomen loads the centre, a flat one with the iliac crests the ends);
* sensitivity ``w_j = g · max(min_sensitivity, 1 − c·s_j²) · (1 + asymmetry·s_j)
  · m_j`` with m_j an optional per-channel multiplier;
* baseline lean pressure ``baseline = baseline_adc_per_kg · weight`` (ADC
  units on every sensor at neutral, before w_j);
* noise ``noise_std_adc`` as given.

Any derived value may be given explicitly instead. Uncalibrated riders thus
show a COP bias and a pressure gain that Algorithm 1 (α, z, β) corrects.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import pydantic
from pydantic import BaseModel, ConfigDict, Field, model_validator

from firmware_bridge.config import VehicleConfig
from firmware_bridge.errors import ConfigError
from firmware_bridge.yamlio import load_model, validation_error

RIDERS_FILE = Path(__file__).parent / "riders.yaml"
_TABLE_POINTS = 4097
_TABLE_SIGMAS = 4.0  # the centre table spans the bar ± this many σ

Pos = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNeg = Annotated[float, Field(ge=0, allow_inf_nan=False)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class RiderMapping(_Strict):
    """Constants of the body-measures → model-parameters mapping (module docstring)."""

    bmi_ref: Pos
    weight_ref_kg: Pos
    xiphisternum_ref_m: Pos
    sigma_ref_m: Pos
    sigma_bmi_exponent: float
    sigma_xiphisternum_exponent: float
    curvature_per_bmi: float
    gain_weight_exponent: float
    baseline_adc_per_kg: NonNeg
    min_sensitivity: Annotated[float, Field(gt=0, le=1)]


class RiderEntry(_Strict):
    """One rider as written: body measures plus optional explicit parameters."""

    description: str = ""
    weight_kg: Annotated[float, Field(gt=20, lt=250)]
    height_m: Annotated[float, Field(gt=1.0, lt=2.5)]
    bmi: Pos | None = None
    xiphisternum_m: Annotated[float, Field(gt=0, lt=0.6)]
    asymmetry: Annotated[float, Field(ge=-0.5, le=0.5)] = 0.0
    noise_std_adc: NonNeg = 0.0
    contact_sigma_m: Pos | None = None
    gain: Pos | None = None
    curvature: Annotated[float, Field(ge=-2, le=2)] | None = None
    baseline_adc: NonNeg | None = None
    sensitivity: dict[str, Pos] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _bmi(self) -> RiderEntry:
        computed = self.weight_kg / self.height_m**2
        if self.bmi is not None and abs(self.bmi - computed) > 0.5:
            raise ValueError(f"bmi {self.bmi} disagrees with weight/height^2 = {computed:.2f}")
        return self


class RidersFile(_Strict):
    mapping: RiderMapping
    riders: dict[str, RiderEntry] = Field(min_length=1)
    #: the closed-loop riders' control parameters (validated by hil.riders.closed_loop)
    control: dict[str, Any] = Field(default_factory=dict)


class RiderSpec(_Strict):
    """A rider's resolved contact-model parameters (what :class:`RiderModel` uses).

    Attributes:
        name: rider name; ``weight_kg``, ``height_m``, ``bmi`` (kg/m²),
        ``xiphisternum_m`` the body measures; ``contact_sigma_m`` blob width σ
        (m); ``gain``, ``curvature``, ``asymmetry`` the sensitivity profile;
        ``sensitivity`` extra per-channel multipliers; ``baseline_adc`` the
        relaxed lean pressure (ADC units); ``noise_std_adc`` (ADC units).
    """

    name: str
    weight_kg: float
    height_m: float
    bmi: float
    xiphisternum_m: float
    contact_sigma_m: Pos
    gain: Pos
    curvature: float
    asymmetry: float
    min_sensitivity: Pos
    baseline_adc: NonNeg
    noise_std_adc: NonNeg
    sensitivity: dict[str, Pos] = Field(default_factory=dict)


def resolve(name: str, entry: RiderEntry, m: RiderMapping) -> RiderSpec:
    """Apply the mapping (module docstring) to one rider entry."""
    bmi = entry.weight_kg / entry.height_m**2
    sigma = entry.contact_sigma_m or (
        m.sigma_ref_m * (bmi / m.bmi_ref) ** m.sigma_bmi_exponent
        * (entry.xiphisternum_m / m.xiphisternum_ref_m) ** m.sigma_xiphisternum_exponent)
    gain = entry.gain or (entry.weight_kg / m.weight_ref_kg) ** m.gain_weight_exponent
    curv = entry.curvature if entry.curvature is not None else (
        m.curvature_per_bmi * (bmi - m.bmi_ref) / m.bmi_ref)
    base = entry.baseline_adc if entry.baseline_adc is not None else (
        m.baseline_adc_per_kg * entry.weight_kg)
    return RiderSpec(
        name=name, weight_kg=entry.weight_kg, height_m=entry.height_m, bmi=bmi,
        xiphisternum_m=entry.xiphisternum_m, contact_sigma_m=sigma, gain=gain,
        curvature=curv, asymmetry=entry.asymmetry, min_sensitivity=m.min_sensitivity,
        baseline_adc=base, noise_std_adc=entry.noise_std_adc,
        sensitivity=dict(entry.sensitivity))


def _load_file(path: str | Path | None) -> tuple[RidersFile, str]:
    p = RIDERS_FILE if path is None else Path(path)
    return load_model(p, RidersFile), str(p)


def load_riders(path: str | Path | None = None) -> dict[str, RiderSpec]:
    """Every rider of a riders file (default: the shipped ``hil/riders/riders.yaml``).

    Raises:
        ConfigError: the file is malformed (file, line, key, expected).
    """
    f, _ = _load_file(path)
    return {name: resolve(name, e, f.mapping) for name, e in f.riders.items()}


def rider_names(path: str | Path | None = None) -> list[str]:
    """Names of the riders in a riders file (shipped one by default), file order."""
    return list(_load_file(path)[0].riders)


def load_rider(name_or_mapping: str | Mapping[str, Any], *, path: str | Path | None = None,
               source: str = "rider") -> RiderSpec:
    """A named rider, or one described by a mapping (e.g. a scenario's ``rider:``).

    A mapping holds :class:`RiderEntry` keys plus optional ``name`` and ``like``
    (a named rider whose entry is the starting point, overridden key by key).

    Raises:
        ConfigError: unknown rider name, or an invalid mapping (``source`` names
            where it came from in the message).
    """
    f, _ = _load_file(path)
    if isinstance(name_or_mapping, str):
        if name_or_mapping not in f.riders:
            raise ConfigError(source, "rider", f"unknown rider {name_or_mapping!r} "
                              f"(known: {', '.join(f.riders)})")
        return resolve(name_or_mapping, f.riders[name_or_mapping], f.mapping)
    data = dict(name_or_mapping)
    name = str(data.pop("name", "custom"))
    like = data.pop("like", None)
    if like is not None:
        if like not in f.riders:
            raise ConfigError(source, "like", f"unknown rider {like!r} (known: "
                              f"{', '.join(f.riders)})")
        base = f.riders[like].model_dump(exclude_unset=True)
        data = {**base, **data}
    try:
        entry = RiderEntry.model_validate(data, strict=True)
    except pydantic.ValidationError as err:
        raise validation_error(source, err) from err
    return resolve(name, entry, f.mapping)


def posture_cop(posture: str, beta: Sequence[float]) -> float:
    """The COP δ of a named posture, centred in its band of the piecewise map.

    forward (β2+β3)/2, turn_left (β3+β4)/2 (ω > 0, CCW), turn_right (β1+β2)/2,
    spin_left (β4+1)/2, spin_right (−1+β1)/2, neutral 0.0 (its pressure is 0).

    Raises:
        KeyError: unknown posture name.
    """
    b1, b2, b3, b4 = (float(b) for b in beta)
    table = {
        "neutral": 0.0, "forward": (b2 + b3) / 2, "turn_left": (b3 + b4) / 2,
        "turn_right": (b1 + b2) / 2, "spin_left": (b4 + 1.0) / 2, "spin_right": (b1 - 1.0) / 2,
    }
    return table[posture]


class RiderModel:
    """The contact model of one rider on one vehicle (module docstring).

    Args:
        vehicle: sensor layout, ADC range and thumb full-press level.
        rider: the rider's parameters.
        rng: the only source of noise (deterministic for a given seed).
        p_max: P_max of the requested pressure fraction, calibrated units
            (default ``vehicle.calibration.p_max``; pass ``profile.p_max``).
        zero_offset_adc: constant offset of every channel at zero load, ADC units.

    Raises:
        ConfigError: ``rider.sensitivity`` names a channel not in a column.
    """

    def __init__(self, vehicle: VehicleConfig, rider: RiderSpec, rng: np.random.Generator,
                 *, p_max: float | None = None, zero_offset_adc: float = 0.0) -> None:
        self.vehicle = vehicle
        self.rider = rider
        self.rng = rng
        self.p_max = float(vehicle.calibration.p_max if p_max is None else p_max)
        self.zero_offset_adc = float(zero_offset_adc)
        cols = vehicle.sensors.columns
        self.n_channels = len(vehicle.channels)
        self._x = np.array([c.x_m for c in cols])
        half = abs(self._x[-1] - self._x[0]) / 2.0
        self._s = self._x / half
        col_of = {ch: i for i, c in enumerate(cols) for ch in c.channels}
        for ch in rider.sensitivity:
            if ch not in col_of:
                raise ConfigError(f"rider {rider.name!r}", f"sensitivity.{ch}",
                                  "not a sensor channel of vehicle " + repr(vehicle.name))
        self._sensor_idx = np.array([vehicle.channel_index(ch) for ch in col_of], dtype=np.intp)
        self._sensor_col = np.array(list(col_of.values()), dtype=np.intp)
        s_j = self._s[self._sensor_col]
        shape = np.maximum(rider.min_sensitivity, 1.0 - rider.curvature * s_j**2)
        extra = np.array([rider.sensitivity.get(ch, 1.0) for ch in col_of])
        self.sensitivity = rider.gain * shape * (1.0 + rider.asymmetry * s_j) * extra
        self._thumb_l = vehicle.channel_index(vehicle.sensors.thumbs.left)
        self._thumb_r = vehicle.channel_index(vehicle.sensors.thumbs.right)
        sig = rider.contact_sigma_m
        self._x_tab = np.linspace(self._x[0] - _TABLE_SIGMAS * sig,
                                  self._x[-1] + _TABLE_SIGMAS * sig, _TABLE_POINTS)
        self._cop_tab = self._nominal_cop(self._x_tab)
        self.cop_range = (float(self._cop_tab[0]), float(self._cop_tab[-1]))

    def _weights(self, x_c: np.ndarray) -> np.ndarray:
        """(T, n_columns) blob weights, the largest of each row exactly 1."""
        d = self._x[None, :] - x_c[:, None]
        logg = -(d * d) / (2.0 * self.rider.contact_sigma_m ** 2)
        return np.exp(logg - logg.max(axis=1, keepdims=True))

    def _nominal_cop(self, x_c: np.ndarray) -> np.ndarray:
        g = self._weights(x_c)
        return (g @ self._s) / g.sum(axis=1)

    def centre_m(self, cop: np.ndarray) -> np.ndarray:
        """Blob centre x_c (m) that gives nominal COP ``cop`` (clamped to cop_range)."""
        return np.interp(np.asarray(cop, dtype=float), self._cop_tab, self._x_tab)

    def channels(self, cop: Any, pressure: Any, thumb_left: Any = 0.0,
                 thumb_right: Any = 0.0) -> np.ndarray:
        """Raw ADC values for T samples.

        Args:
            cop: requested COP δ* ∈ [−1, 1], shape (T,) (or scalar).
            pressure: requested drive pressure as a fraction of ``p_max`` (≥ 0).
            thumb_left, thumb_right: thumb presses as fractions of
                ``safety.thumb_full_press`` (0..1).

        Returns:
            (T, n_channels) float array, ``vehicle.channels`` order, ADC units.
        """
        cop_a, pr, tl, tr = np.broadcast_arrays(
            np.atleast_1d(np.asarray(cop, dtype=float)), np.asarray(pressure, dtype=float),
            np.asarray(thumb_left, dtype=float), np.asarray(thumb_right, dtype=float))
        t = cop_a.shape[0]
        g = self._weights(self.centre_m(cop_a))
        blob = g * (np.maximum(pr, 0.0) * self.p_max)[:, None]
        out = np.full((t, self.n_channels), self.zero_offset_adc)
        sens = self.sensitivity
        out[:, self._sensor_idx] += sens * self.rider.baseline_adc + blob[:, self._sensor_col] * sens
        full = self.vehicle.safety.thumb_full_press
        out[:, self._thumb_l] += np.clip(tl, 0.0, 1.0) * full
        out[:, self._thumb_r] += np.clip(tr, 0.0, 1.0) * full
        if self.rider.noise_std_adc > 0.0:
            out += self.rng.normal(0.0, self.rider.noise_std_adc, size=out.shape)
        return self.quantise(out)

    def quantise(self, values: np.ndarray) -> np.ndarray:
        """Round to the ADC step and clip to its range (ADC units, in place)."""
        adc = self.vehicle.adc
        lsb = adc.lsb
        np.subtract(values, adc.min_value, out=values)
        np.round(values / lsb, out=values)
        values *= lsb
        values += adc.min_value
        return np.clip(values, adc.min_value, adc.max_value, out=values)


__all__ = ["RIDERS_FILE", "RiderEntry", "RiderMapping", "RiderModel", "RiderSpec",
           "load_rider", "load_riders", "posture_cop", "resolve", "rider_names"]
