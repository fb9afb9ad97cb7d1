"""Strict input (issue 15, step 1): duplicate keys, anchors/aliases, strict types,
upper bounds and the file-size limit, for every file read through
``firmware_bridge.yamlio`` (vehicles, profiles, scenarios, bench configs).

Each case failed before the strict loader: a duplicate key won silently, a
YAML boolean became 1, ``duration_s: 1e12`` passed validation, an alias bomb
expanded inside pydantic, and a union type error named ``rider.constrained-str``.
"""

from __future__ import annotations

import re
import time
from pathlib import Path

import pytest

from firmware_bridge.bounds import MAX_RUN_S, MAX_YAML_BYTES
from firmware_bridge.config import VEHICLE_DIR, load_profile, load_vehicle
from firmware_bridge.errors import ConfigError
from firmware_bridge.yamlio import read_yaml
from hil.checks.bench import load_bench_params
from hil.scenario.load import load_scenario

QOLO = (VEHICLE_DIR / "qolo.yaml").read_text(encoding="utf-8")
NOMINAL = (VEHICLE_DIR / "qolo_nominal.yaml").read_text(encoding="utf-8")
SCENARIO = """\
description: strict input test
vehicle: qolo
duration_s: 2
input:
  - {t_s: 0, posture: neutral}
"""


def _sub(text: str, pattern: str, repl: str) -> str:
    out, n = re.subn(pattern, repl, text, count=1, flags=re.MULTILINE)
    assert n == 1, f"edit {pattern!r} does not apply"
    return out


def _write(tmp_path: Path, name: str, text: str) -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def _refused(fn, path: Path) -> ConfigError:
    with pytest.raises(ConfigError) as info:
        fn(path)
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith(str(path)), msg
    return info.value


def test_duplicate_key_in_vehicle_refused_with_both_lines(tmp_path: Path) -> None:
    text = _sub(QOLO, r"^(  v_max_mps: .*)$", r"\1\n  v_max_mps: 15.0")
    err = _refused(load_vehicle, _write(tmp_path, "v.yaml", text))
    assert err.key == "limits.v_max_mps" and "key given twice" in err.expected
    line = text.splitlines().index("  v_max_mps: 15.0") + 1
    assert err.line == line


def test_duplicate_key_in_a_flow_mapping_of_a_list(tmp_path: Path) -> None:
    text = SCENARIO.replace("{t_s: 0, posture: neutral}", "{t_s: 0, posture: neutral, t_s: 1}")
    err = _refused(load_scenario, _write(tmp_path, "s.yaml", text))
    assert err.key == "input[0].t_s" and err.line == 5


def test_alias_bomb_refused_fast(tmp_path: Path) -> None:
    lines = ['a0: &a0 ["x", "x", "x", "x", "x", "x", "x", "x", "x", "x"]']
    for i in range(1, 12):
        prev = f"*a{i - 1}"
        lines.append(f"a{i}: &a{i} [{', '.join([prev] * 10)}]")
    text = SCENARIO + "rider:\n  " + "\n  ".join(lines) + "\n"
    path = _write(tmp_path, "bomb.yaml", text)
    t0 = time.process_time()   # CPU time, however loaded the machine is
    err = _refused(load_scenario, path)
    assert time.process_time() - t0 < 5.0  # generous sanity bound: 10^12 leaves if expanded
    assert "alias" in err.expected or "anchor" in err.expected


def test_unused_anchor_and_merge_key_refused(tmp_path: Path) -> None:
    text = SCENARIO.replace("duration_s: 2", "duration_s: &d 2")
    err = _refused(load_scenario, _write(tmp_path, "a.yaml", text))
    assert "anchors (&d)" in err.expected and err.line == 3
    text = SCENARIO + "calibrate:\n  <<: {neutral_s: 3}\n"
    err = _refused(load_scenario, _write(tmp_path, "m.yaml", text))
    assert "merge keys" in err.expected and err.key == "calibrate"


def test_an_ampersand_inside_a_string_is_no_anchor(tmp_path: Path) -> None:
    text = SCENARIO.replace("strict input test", "'forward & back, *not* an alias'")
    assert load_scenario(_write(tmp_path, "ok.yaml", text)).description.startswith("forward &")


@pytest.mark.parametrize("value", ["yes", "true", "'2'", '"2.0"', "on"])
def test_no_bool_or_string_becomes_a_duration(tmp_path: Path, value: str) -> None:
    text = SCENARIO.replace("duration_s: 2", f"duration_s: {value}")
    err = _refused(load_scenario, _write(tmp_path, "s.yaml", text))
    assert err.key == "duration_s" and "valid number" in err.expected and err.line == 3


@pytest.mark.parametrize("value", ["true", "'500000'", "500000.0"])
def test_bitrate_must_be_an_integer(tmp_path: Path, value: str) -> None:
    text = _sub(QOLO, r"^  bitrate: .*$", f"  bitrate: {value}")
    err = _refused(load_vehicle, _write(tmp_path, "v.yaml", text))
    assert err.key == "can.bitrate" and "valid integer" in err.expected


def test_an_integer_stays_valid_for_a_float(tmp_path: Path) -> None:
    text = _sub(QOLO, r"^  v_max_mps: .*$", "  v_max_mps: 1")
    veh = load_vehicle(_write(tmp_path, "v.yaml", text))
    assert veh.limits.v_max_mps == 1.0 and isinstance(veh.limits.v_max_mps, float)


@pytest.mark.parametrize("value", ["1e12", str(MAX_RUN_S * 1.001), ".inf"])
def test_duration_has_an_upper_bound(tmp_path: Path, value: str) -> None:
    text = SCENARIO.replace("duration_s: 2", f"duration_s: {value}")
    err = _refused(load_scenario, _write(tmp_path, "s.yaml", text))
    assert err.key == "duration_s"


@pytest.mark.parametrize(("pattern", "repl", "key"), [
    (r"^  bitrate: .*$", "  bitrate: 1000000000", "can.bitrate"),
    (r"^(intent:\n  rate_hz:) .*$", r"\1 1000000000", "intent.rate_hz"),
    (r"^  heartbeat_timeout_s: .*$", "  heartbeat_timeout_s: 1e9", "drive.heartbeat_timeout_s"),
    (r"^  neutral_hold_s: .*$", "  neutral_hold_s: 1e7", "safety.neutral_hold_s"),
    (r"^  v_max_mps: .*$", "  v_max_mps: 1e6", "limits.v_max_mps"),
    (r"^  resolution_bits: .*$", "  resolution_bits: 4000", "adc.resolution_bits"),
])
def test_vehicle_values_have_upper_bounds(tmp_path: Path, pattern: str, repl: str,
                                          key: str) -> None:
    text = _sub(QOLO, pattern, repl)
    err = _refused(load_vehicle, _write(tmp_path, "v.yaml", text))
    assert err.key == key, err


def test_union_type_error_names_the_key_not_the_member(tmp_path: Path) -> None:
    text = SCENARIO + "rider: 5\n"
    err = _refused(load_scenario, _write(tmp_path, "s.yaml", text))
    assert err.key == "rider"
    assert "constrained" not in str(err) and "valid string or a valid dictionary" in str(err)


def test_union_error_inside_the_can_channel(tmp_path: Path) -> None:
    text = _sub(QOLO, r"^  channel: .*$", "  channel: [1, 2]")
    err = _refused(load_vehicle, _write(tmp_path, "v.yaml", text))
    assert err.key == "can.channel"


def test_file_size_limit(tmp_path: Path) -> None:
    path = _write(tmp_path, "big.yaml", SCENARIO + "#" * (MAX_YAML_BYTES + 1) + "\n")
    err = _refused(read_yaml, path)
    assert "too large" in err.expected


def test_a_folder_is_no_yaml_file(tmp_path: Path) -> None:
    err = _refused(read_yaml, tmp_path)
    assert "folder" in err.expected


def test_profile_and_bench_config_are_strict(tmp_path: Path) -> None:
    veh = load_vehicle("qolo")
    text = _sub(NOMINAL, r"^p_max: .*$", "p_max: '3000'")
    err = _refused(lambda p: load_profile(p, veh), _write(tmp_path, "p.yaml", text))
    assert err.key == "p_max"
    path = _write(tmp_path, "b.yaml", "latency_max_s: 0.1\nlatency_max_s: 9\n")
    err = _refused(load_bench_params, path)
    assert err.key == "latency_max_s" and "twice" in err.expected
    path = _write(tmp_path, "b2.yaml", "latency_max_s: yes\n")
    assert _refused(load_bench_params, path).key == "latency_max_s"
    path = _write(tmp_path, "b3.yaml", "stop_timeout_s: 1e9\n")
    assert _refused(load_bench_params, path).key == "stop_timeout_s"


def test_scenario_list_lengths_are_bounded(tmp_path: Path) -> None:
    faults = "".join("  - {t_s: 0.5, kind: sensor_stale}\n" for _ in range(1001))
    err = _refused(load_scenario, _write(tmp_path, "s.yaml", SCENARIO + "faults:\n" + faults))
    assert err.key == "faults"


def test_columns_off_the_bar_centre_are_refused(tmp_path: Path) -> None:
    """Before: qolo with every x_m shifted by +0.098 m loaded, and a centre press gave
    δ = 1 (a spin). The vehicle file is refused, naming the shift to undo."""
    shifted = QOLO
    for x in ("0.0980", "0.0490", "0.0000", "-0.0490", "-0.0980"):  # right to left
        shifted = _sub(shifted, rf"x_m: {x}\b", f"x_m: {float(x) + 0.098:.4f}")
    err = _refused(load_vehicle, _write(tmp_path, "v.yaml", shifted))
    assert err.key == "sensors.columns" and "centred" in err.expected
    assert "subtract 0.098 m" in err.expected
