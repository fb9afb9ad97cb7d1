"""Calibration (Algorithm 1, docs/design.md, calibration) on synthetic recordings, and its CLI.

The synthetic rider lives here (not in ``hil``): each posture is a pattern of
column pressures with a known COP whose strongest column is at the rider's
maximum press F_max; sensor j reads z_j + g_j · F_max · w_col(j) + noise. So
the true gains are α_i = P_max / (g_i · F_max) and the true classification
points are the midpoints of the known posture COPs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from firmware_bridge.calibration import calibrate, write_profile
from firmware_bridge.config import VehicleConfig, load_profile, load_vehicle
from firmware_bridge.errors import CalibrationError, ConfigError
from firmware_bridge.recording import Recording, read_recording_csv, write_recording_csv
from hil.cli.main import main
from tests.support.hypothesis_profiles import costly

P_MAX = 3000.0  # qolo.yaml calibration.p_max, restated
SWEEP_ORDER = (0, 1, 2, 3, 4, 4, 3, 2, 1, 0)  # posture index of each of the 10 segments
QOLO_POSTURES = (-0.85, -0.4, 0.05, 0.45, 0.9)  # near s = -1, -0.5, 0, 0.5, 1


# The synthetic rider ---------------------------------------------------------------


def positions(vehicle: VehicleConfig) -> list[float]:
    xs = [c.x_m for c in vehicle.sensors.columns]
    half = abs(xs[-1] - xs[0]) / 2.0
    return [x / half for x in xs]


def posture_weights(target: float, s: list[float]) -> list[float]:
    """Column weights (max 1) whose COP sum(w s)/sum(w) is exactly ``target``."""
    i = min(range(len(s)), key=lambda k: abs(s[k] - target))
    w = [0.0] * len(s)
    w[i] = 1.0
    j = i + 1 if target > s[i] else i - 1
    if target != s[i] and 0 <= j < len(s):
        w[j] = (target - s[i]) / (s[j] - target)  # (s_i + a s_j) / (1 + a) = target
    return w


@dataclass
class SynthRider:
    vehicle: VehicleConfig
    postures: tuple[float, ...] = QOLO_POSTURES
    gains: list[float] | None = None      # per channel, ADC per physical unit
    offsets: list[float] | None = None    # per channel, ADC
    f_max: float = 2000.0                 # physical units
    noise_adc: float = 8.0
    rate_hz: float = 150.0
    segment_s: float = 5.0
    transition_s: float = 0.8
    released: tuple[int, ...] = ()        # 0-based segments where the rider lets go
    seed: int = 0
    rng: np.random.Generator = field(init=False)

    def __post_init__(self) -> None:
        n = len(self.vehicle.channels)
        self.gains = self.gains or [1.0] * n
        self.offsets = self.offsets or [100.0] * n
        self.rng = np.random.default_rng(self.seed)

    def _noisy(self, clean: np.ndarray) -> np.ndarray:
        noisy = clean + self.rng.normal(0.0, self.noise_adc, clean.shape)
        return np.clip(noisy, self.vehicle.adc.min_value, self.vehicle.adc.max_value)

    def neutral(self, duration_s: float = 3.0) -> Recording:
        t = np.arange(int(duration_s * self.rate_hz) + 1) / self.rate_hz
        clean = np.tile(np.asarray(self.offsets), (t.size, 1))
        return Recording(t, tuple(self.vehicle.channels), self._noisy(clean))

    def sweep(self) -> Recording:
        s = positions(self.vehicle)
        t = np.arange(int(len(SWEEP_ORDER) * self.segment_s * self.rate_hz) + 1) / self.rate_hz
        keys_t: list[float] = []
        keys_w: list[list[float]] = []
        for k, posture in enumerate(SWEEP_ORDER):
            w = posture_weights(self.postures[posture], s)
            if k in self.released:
                w = [0.0] * len(s)
            start, end = k * self.segment_s, (k + 1) * self.segment_s
            keys_t += [start + (self.transition_s / 2 if k else 0.0),
                       end - (self.transition_s / 2 if k < len(SWEEP_ORDER) - 1 else 0.0)]
            keys_w += [w, w]
        kw = np.asarray(keys_w)
        col_w = np.stack([np.interp(t, keys_t, kw[:, i]) for i in range(len(s))], axis=1)
        clean = np.tile(np.asarray(self.offsets), (t.size, 1))
        for i, col in enumerate(self.vehicle.sensors.columns):
            for ch in col.channels:
                j = self.vehicle.channel_index(ch)
                clean[:, j] += self.gains[j] * self.f_max * col_w[:, i]
        return Recording(t, tuple(self.vehicle.channels), self._noisy(clean))

    def true_alpha(self) -> list[float]:
        out = []
        for col in self.vehicle.sensors.columns:
            g = np.mean([self.gains[self.vehicle.channel_index(ch)] for ch in col.channels])
            out.append(P_MAX / (g * self.f_max))
        return out

    def true_beta(self) -> list[float]:
        d = self.postures
        return [(d[k] + d[k + 1]) / 2.0 for k in range(4)]


QOLO = load_vehicle("qolo")


def run_calibration(rider: SynthRider):
    return calibrate(rider.vehicle, rider.neutral(), rider.sweep(), rider="synth",
                     created="2026-01-01T00:00:00Z", sources={"test": "synthetic"})


# Recovery -------------------------------------------------------------------------


def test_generator_postures_have_the_known_cop() -> None:
    s = positions(QOLO)
    for target in QOLO_POSTURES:
        w = posture_weights(target, s)
        assert max(w) == 1.0
        assert sum(wi * si for wi, si in zip(w, s, strict=True)) / sum(w) == pytest.approx(target)


def test_recovers_nominal_rider() -> None:
    rider = SynthRider(QOLO, gains=[1.0, 1.3, 0.8, 1.1, 0.7, 1.0, 1.0], seed=1)
    prof = run_calibration(rider)
    assert prof.method == "algorithm1" and prof.vehicle == "qolo"
    np.testing.assert_allclose(prof.alpha, rider.true_alpha(), rtol=0.05)
    np.testing.assert_allclose(prof.beta, rider.true_beta(), atol=0.03)
    np.testing.assert_allclose(prof.posture_cop, QOLO_POSTURES, atol=0.03)
    for ch, z in prof.zero_offset.items():
        assert z == pytest.approx(100.0, abs=2.0), ch


@st.composite
def riders(draw: st.DrawFn) -> SynthRider:
    n = len(QOLO.channels)
    bases = (-1.0, -0.5, 0.0, 0.5, 1.0)
    shifts = [draw(st.floats(0.0, 0.2)) if b == -1.0 else -draw(st.floats(0.0, 0.2))
              if b == 1.0 else draw(st.floats(-0.2, 0.2)) for b in bases]
    return SynthRider(
        QOLO,
        postures=tuple(b + d for b, d in zip(bases, shifts, strict=True)),
        gains=draw(st.lists(st.floats(0.6, 1.6), min_size=n, max_size=n)),
        offsets=draw(st.lists(st.floats(0.0, 400.0), min_size=n, max_size=n)),
        f_max=draw(st.floats(1500.0, 2800.0)),
        # a live sensor has noise: a channel that never changes for safety.stuck_s is
        # what the safety chain calls stuck, and calibration refuses it (test below)
        noise_adc=draw(st.floats(0.5, 20.0)),
        seed=draw(st.integers(0, 2**32 - 1)),
    )


def beta_tolerance(rider: SynthRider) -> float:
    """How far beta may be from the truth: 0.03, or more for a noisy, weak rider.

    Algorithm 1 takes each posture's COP from its strongest samples (top_fraction by
    pressure); that choice favours samples whose noise is positive on every pad, so the
    idle pads pull the COP toward the centre by about noise / signal. This property
    found it: noise 20 ADC on pads of gain 0.625 at 1500 units (noise / signal 0.021)
    gave a beta 0.031 off. Bound: 0.01 + 1.5 noise / signal, never below 0.03.
    """
    sensor = [rider.vehicle.channel_index(ch) for col in rider.vehicle.sensors.columns
              for ch in col.channels]
    assert rider.gains is not None
    noise_to_signal = rider.noise_adc / (min(rider.gains[j] for j in sensor) * rider.f_max)
    return max(0.03, 0.01 + 1.5 * noise_to_signal)


@given(riders())
@costly()
def test_recovers_beta_and_alpha(rider: SynthRider) -> None:
    prof = run_calibration(rider)
    np.testing.assert_allclose(prof.alpha, rider.true_alpha(), rtol=0.05)
    np.testing.assert_allclose(prof.beta, rider.true_beta(), atol=beta_tolerance(rider))


def test_the_beta_bias_grows_with_noise_over_signal() -> None:
    """The bias beta_tolerance() allows for is real, toward the centre and in proportion
    to the noise: the same weak rider at 20 and at 2 ADC of noise, four seeds each."""
    kw = {"gains": [0.625, 0.625, 1.0, 1.0, 1.0, 1.0, 1.0], "offsets": [80.0] * 7,
          "f_max": 1500.0}

    def inward(noise: float) -> float:  # mean shift of the outer betas toward 0
        out = []
        for seed in range(4):
            rider = SynthRider(QOLO, noise_adc=noise, seed=seed, **kw)
            err = np.asarray(run_calibration(rider).beta) - rider.true_beta()
            out.append((err[0] - err[-1]) / 2.0)
        return float(np.mean(out))

    noisy, quiet = inward(20.0), inward(2.0)
    assert noisy > 0.012 and 0.0 < quiet < 0.003
    assert 5.0 < noisy / quiet < 20.0  # about 10: linear in the noise


@pytest.mark.parametrize("layout", ["qolo_row8", "qolo_matrix"])
def test_other_layouts_calibrate(layout: str, tmp_path: Path) -> None:
    vehicle = load_vehicle(layout)
    s = positions(vehicle)
    postures = (s[0] + 0.1, -0.45, 0.0, 0.45, s[-1] - 0.1)
    prof = run_calibration(SynthRider(vehicle, postures=postures, seed=3))
    assert len(prof.alpha) == len(vehicle.sensors.columns)
    assert all(b > a for a, b in zip(prof.beta, prof.beta[1:], strict=False))
    write_profile(prof, tmp_path / "p.yaml")
    assert load_profile(tmp_path / "p.yaml", vehicle) == prof


def test_write_profile_round_trip(tmp_path: Path) -> None:
    prof = run_calibration(SynthRider(QOLO, seed=5))
    out = tmp_path / "rider.yaml"
    write_profile(prof, out)
    assert load_profile(out, QOLO) == prof
    assert [p.name for p in tmp_path.iterdir()] == ["rider.yaml"]  # no temp file left


# Refusals (pure) ----------------------------------------------------------------------


REFUSALS = {
    "neutral_short": ({}, 1.0, "neutral recording too short"),
    "sweep_short": ({"segment_s": 2.0}, 3.0, "sweep recording too short"),
    "flat": ({"f_max": 50.0}, 3.0, "flat"),
    "dead_column": ({"gains": [1.0, 1.0, 1.0, 1.0, 0.0, 1.0, 1.0]}, 3.0, "flat at column 5"),
    "posture_missing": ({"released": (2,)}, 3.0, "posture forward missing in sweep segment 3"),
    "not_distinct": ({"postures": (-0.85, -0.85, 0.05, 0.45, 0.9)}, 3.0, "not distinct"),
    "out_of_order": ({"postures": QOLO_POSTURES[::-1]}, 3.0, "out of order"),
    "swapped": ({"postures": (-0.85, 0.05, -0.4, 0.45, 0.9)}, 3.0, "out of order"),
}


@pytest.mark.parametrize("case", sorted(REFUSALS))
def test_refusals(case: str) -> None:
    kwargs, neutral_s, message = REFUSALS[case]
    rider = SynthRider(QOLO, seed=7, **kwargs)
    with pytest.raises(CalibrationError, match=message):
        calibrate(QOLO, rider.neutral(neutral_s), rider.sweep(), rider="r", created="now",
                  sources={})


def test_wrong_channels_refused() -> None:
    rider = SynthRider(QOLO)
    rec = rider.neutral()
    other = Recording(rec.t_s, tuple(reversed(rec.channels)), rec.values)
    with pytest.raises(CalibrationError, match="channels"):
        calibrate(QOLO, other, rider.sweep(), rider="r", created="now", sources={})


# The CLI ----------------------------------------------------------------------------


def write_pair(tmp_path: Path, rider: SynthRider, neutral_s: float = 3.0) -> tuple[Path, Path]:
    n, s = tmp_path / "neutral.csv", tmp_path / "sweep.csv"
    write_recording_csv(rider.neutral(neutral_s), n)
    write_recording_csv(rider.sweep(), s)
    return n, s


def cli(tmp_path: Path, n: Path, s: Path, *extra: str) -> int:
    return main(["calibrate", "--vehicle", "qolo", "--neutral", str(n), "--sweep", str(s),
                 "--out", str(tmp_path / "out.yaml"), *extra])


def test_cli_success(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    n, s = write_pair(tmp_path, SynthRider(QOLO, seed=11))
    assert cli(tmp_path, n, s, "--rider", "alice") == 0
    out = capsys.readouterr().out
    assert "alpha" in out and "beta" in out and "forward" in out
    prof = load_profile(tmp_path / "out.yaml", QOLO)
    assert prof.rider == "alice" and prof.source["sweep"] == str(s)
    assert len(prof.source["sweep_sha256"]) == 64


@pytest.mark.parametrize("case", sorted(REFUSALS))
def test_cli_refusal_writes_nothing(case: str, tmp_path: Path,
                                    capsys: pytest.CaptureFixture[str]) -> None:
    kwargs, neutral_s, message = REFUSALS[case]
    n, s = write_pair(tmp_path, SynthRider(QOLO, seed=7, **kwargs), neutral_s)
    assert cli(tmp_path, n, s) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and "Traceback" not in err
    assert not (tmp_path / "out.yaml").exists()


def test_cli_refusal_keeps_previous_profile(tmp_path: Path) -> None:
    n, s = write_pair(tmp_path, SynthRider(QOLO, released=(4,)))
    previous = b"previous profile, untouched\n"
    (tmp_path / "out.yaml").write_bytes(previous)
    assert cli(tmp_path, n, s) == 2
    assert (tmp_path / "out.yaml").read_bytes() == previous
    assert sorted(p.name for p in tmp_path.iterdir()) == ["neutral.csv", "out.yaml", "sweep.csv"]


# Recording CSV ----------------------------------------------------------------------


def test_recording_round_trip(tmp_path: Path) -> None:
    rec = SynthRider(QOLO).neutral()
    write_recording_csv(rec, tmp_path / "r.csv")
    back = read_recording_csv(tmp_path / "r.csv", QOLO)
    assert back.channels == tuple(QOLO.channels)
    assert np.array_equal(back.t_s, rec.t_s) and np.array_equal(back.values, rec.values)


def test_recording_any_column_order(tmp_path: Path) -> None:
    path = tmp_path / "r.csv"
    names = list(reversed(QOLO.channels))
    path.write_text("t_s," + ",".join(names) + "\n0.0,1,2,3,4,5,6,7\n0.5,1,2,3,4,5,6,7\n")
    rec = read_recording_csv(path, QOLO)
    # file order thumb_right..fsr1 = 1..7, so vehicle order fsr1..thumb_right = 7..1
    assert rec.values[0].tolist() == [7.0, 6.0, 5.0, 4.0, 3.0, 2.0, 1.0]


GOOD_HEADER = "t_s,fsr1,fsr2,fsr3,fsr4,fsr5,thumb_left,thumb_right"
BAD_CSV = {
    "unknown column": (GOOD_HEADER + ",fsr9\n0,1,1,1,1,1,1,1,1\n", ":1: fsr9: unknown column"),
    "missing column": ("t_s,fsr1,fsr2,fsr3,fsr4,fsr5,thumb_left\n0,1,1,1,1,1,1\n",
                       ":1: thumb_right: missing column"),
    "not increasing": (GOOD_HEADER + "\n0,1,1,1,1,1,1,1\n0,1,1,1,1,1,1,1\n",
                       ":3: t_s: must be strictly increasing"),
    "not a number": (GOOD_HEADER + "\n0,1,x,1,1,1,1,1\n", ":2: fsr2: expected a number"),
    "nan": (GOOD_HEADER + "\n0,1,1,nan,1,1,1,1\n", ":2: fsr3: expected a finite number"),
    "short row": (GOOD_HEADER + "\n0,1,1\n", ":2: expected 8 fields"),
    "empty": ("", "empty recording"),
    "no samples": (GOOD_HEADER + "\n", "no samples"),
    "duplicate": (GOOD_HEADER + ",fsr1\n", ":1: fsr1: column listed twice"),
}


@pytest.mark.parametrize("case", sorted(BAD_CSV))
def test_bad_recording(case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text, message = BAD_CSV[case]
    bad = tmp_path / "bad.csv"
    bad.write_text(text)
    with pytest.raises(ConfigError, match=message.replace("(", r"\(")):
        read_recording_csv(bad, QOLO)
    _, sweep = write_pair(tmp_path, SynthRider(QOLO))
    assert cli(tmp_path, bad, sweep) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(bad) in err and message in err
    assert not (tmp_path / "out.yaml").exists()
