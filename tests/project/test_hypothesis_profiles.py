"""The Hypothesis profiles, as each session loads them (``tests/support/hypothesis_profiles.py``):
every property runs the profile's count; the costly ones (an example costs tens of
milliseconds: closed-loop runs, CiA 402 links) run 100 in ``ci`` and the profile's count in
every other profile. Each profile is loaded in a new interpreter, as ``HYPOTHESIS_PROFILE``
selects it for a session; an unknown one ends the session in one line, exit 2."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
#: module: the costly properties in it (a class: its stateful TestCase)
COSTLY = {
    "tests.firmware_bridge.test_joystick": [
        "test_no_motion_at_power_up_with_the_stick_deflected",
        "test_reverse_only_from_standstill"],
    "tests.firmware_bridge.test_controller_properties": [
        "test_every_invariant_holds_for_random_riding_faults_and_resets"],
    "tests.firmware_bridge.test_controller_stateful": ["TestControllerStateful"],
    "tests.firmware_bridge.test_calibration": ["test_recovers_beta_and_alpha"],
    "tests.firmware_bridge.can.test_foreign_frames": [
        "test_any_frame_on_our_command_ids_not_sent_by_us_is_foreign",
        "test_echoes_of_our_own_frames_are_never_foreign"],
    "tests.firmware_bridge.test_intent_trigger_properties": [
        "test_no_stale_sample_is_used_and_a_flood_never_runs_intent_more_often_than_the_adc"],
    "tests.hil.checks.test_checks": ["test_any_legal_drive_passes"],
}
#: a property of the same modules at the profile's own count
PLAIN = ("tests.firmware_bridge.test_joystick", "test_mapping_is_monotone_in_deflection")

PROBE = """
import importlib, json, sys
from hypothesis import settings
from tests.support.hypothesis_profiles import register_and_load
register_and_load()
costly = json.loads(sys.argv[1]); plain = json.loads(sys.argv[2])

def count(mod, name):
    obj = getattr(importlib.import_module(mod), name)
    s = obj.settings if isinstance(obj, type) else obj._hypothesis_internal_use_settings
    return s.max_examples

print(json.dumps({"default": settings.default.max_examples,
                  "costly": {f"{m}::{n}": count(m, n) for m, ns in costly.items() for n in ns},
                  "plain": count(*plain)}))
"""


def counts(profile: str) -> dict:
    env = {**os.environ, "HYPOTHESIS_PROFILE": profile}
    out = subprocess.run([sys.executable, "-c", PROBE, json.dumps(COSTLY), json.dumps(PLAIN)],
                         check=False, cwd=ROOT, env=env, capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


@pytest.mark.parametrize(("profile", "default", "costly"),
                         [("ci", 500, 100), ("nightly", 10_000, 10_000), ("dev", 100, 100),
                          ("mutation", 25, 25)])
def test_costly_properties_run_100_in_ci_and_the_profiles_count_elsewhere(
        profile: str, default: int, costly: int) -> None:
    got = counts(profile)
    assert got["default"] == default and got["plain"] == default
    assert set(got["costly"].values()) == {costly}, got["costly"]


def test_an_unknown_profile_is_refused_in_one_line_with_exit_2() -> None:
    env = {**os.environ, "HYPOTHESIS_PROFILE": "nightlyy"}
    out = subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q",
                          "-p", "no:cacheprovider", "tests/project/test_hypothesis_profiles.py"],
                         check=False, cwd=ROOT, env=env, capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 2, out.stdout + out.stderr
    said = [ln for ln in (out.stdout + out.stderr).splitlines() if ln.strip()]
    want = "Exit: HYPOTHESIS_PROFILE='nightlyy': expected one of dev, ci, nightly, mutation"
    assert said == [want], said
