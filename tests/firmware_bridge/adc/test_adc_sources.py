"""The program's ADC sources by name: the registry (built-ins imported only when
chosen, an unknown name in one line, an entry-point source added by an installed
package, a broken one failing only when chosen) and ``qolo-controller --adc``'s
exit codes and lifecycle with it (2 bad input, 1 a source that cannot be opened;
the source closed when the program ends)."""

from __future__ import annotations

import logging
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from firmware_bridge import cli, program_cli
from firmware_bridge.adc import ProgramAdcSource
from firmware_bridge.adc.inject import InjectAdc
from firmware_bridge.adc.sources import ADC_SOURCES, ENTRY_POINT_GROUP, open_adc
from firmware_bridge.errors import AdcError, CanLinkError, ConfigError
from firmware_bridge.registry import Registry

PLUGIN = "qolo_test_adc_plugin"
PLUGIN_SOURCE = '''
from firmware_bridge.adc import AdcSample, ProgramAdcSource
from firmware_bridge.errors import AdcAddressError, AdcError


class ConstantAdc(ProgramAdcSource):
    """Every channel at 5 mV, sampled at time 0."""

    opened = []

    def __init__(self, channels):
        self.channels = tuple(channels)
        self.origin = "a constant 5 mV"

    @classmethod
    def from_options(cls, options):
        src = cls(options.vehicle.channels)
        cls.opened.append(src)
        return src

    def read(self, now_ns):
        return AdcSample(0, (5.0,) * len(self.channels)) if now_ns >= 0 else None


class BusyAdc(ConstantAdc):
    @classmethod
    def from_options(cls, options):
        raise AdcAddressError("busy: port 1 already in use")


class DeadAdc(ConstantAdc):
    @classmethod
    def from_options(cls, options):
        raise AdcError("dead: no such device /dev/dead0")


class NotASource:
    pass
'''
ENTRY_POINTS = f"""
[{ENTRY_POINT_GROUP}]
constant = {PLUGIN}:ConstantAdc
busy = {PLUGIN}:BusyAdc
dead = {PLUGIN}:DeadAdc
broken = qolo_test_no_such_module:Anything
not_a_source = {PLUGIN}:NotASource
inject = {PLUGIN}:ConstantAdc
"""
ARGS = ["--vehicle", "qolo", "--profile", "firmware_bridge/vehicles/qolo_nominal.yaml"]


@pytest.fixture
def plugin(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    """An installed package (a dist-info on sys.path) adding sources by entry point."""
    (tmp_path / f"{PLUGIN}.py").write_text(PLUGIN_SOURCE)
    dist = tmp_path / f"{PLUGIN}-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {PLUGIN}\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(ENTRY_POINTS)
    monkeypatch.syspath_prepend(str(tmp_path))
    yield
    sys.modules.pop(PLUGIN, None)


@pytest.fixture
def program_logging() -> Iterator[None]:
    """``cli.main`` sets the root logger up; put pytest's back afterwards."""
    root = logging.getLogger()
    handlers, level = root.handlers[:], root.level
    yield
    root.handlers[:] = handlers
    root.setLevel(level)


def test_the_built_in_sources() -> None:
    assert ADC_SOURCES.builtin == {"ads1256": "firmware_bridge.adc.ads1256:Ads1256Adc",
                                   "inject": "firmware_bridge.adc.inject:InjectAdc"}
    assert {"ads1256", "inject"} <= set(ADC_SOURCES.names())
    assert ADC_SOURCES.load("inject") is InjectAdc


def test_a_source_is_imported_only_when_chosen() -> None:
    probe = ("import sys; from firmware_bridge.adc.sources import ADC_SOURCES; "
             "ADC_SOURCES.names(); a = 'firmware_bridge.adc.ads1256' in sys.modules; "
             "ADC_SOURCES.load('ads1256'); "
             "print(a, 'firmware_bridge.adc.ads1256' in sys.modules, 'spidev' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         timeout=60, check=True).stdout.split()
    assert out == ["False", "True", "False"]  # spidev only when the device is opened


def test_an_unknown_name_is_one_line_listing_the_known_ones() -> None:
    with pytest.raises(ConfigError) as err:
        ADC_SOURCES.load("nope")
    assert str(err.value) == "--adc: nope: expected one of: ads1256, inject"


def test_an_entry_point_source_is_listed_and_opened(plugin: None) -> None:
    from firmware_bridge.adc import AdcOptions
    from firmware_bridge.clock import SimClock
    from firmware_bridge.config import load_vehicle

    assert {"constant", "busy", "broken"} <= set(ADC_SOURCES.names())
    vehicle = load_vehicle("qolo")
    with open_adc("constant", AdcOptions(vehicle, "qolo", SimClock())) as src:
        assert isinstance(src, ProgramAdcSource) and src.channels == tuple(vehicle.channels)
        assert src.read(0) is not None and src.read(-1) is None and src.figures() == {}
    assert src.closed


def test_an_entry_point_cannot_replace_a_built_in(plugin: None) -> None:
    assert ADC_SOURCES.load("inject") is InjectAdc


@pytest.mark.parametrize(("name", "needle"), [
    ("broken", ("ADC source 'broken' (qolo_test_no_such_module:Anything) cannot be loaded: "
                "ModuleNotFoundError")),
    ("not_a_source", (f"ADC source 'not_a_source' ({PLUGIN}:NotASource) is not a "
                      "ProgramAdcSource")),
])
def test_a_source_that_cannot_be_loaded_fails_only_when_chosen(
        plugin: None, name: str, needle: str) -> None:
    assert ADC_SOURCES.load("constant").__name__ == "ConstantAdc"  # the others still load
    with pytest.raises(AdcError) as err:
        ADC_SOURCES.load(name)
    assert str(err.value).startswith(needle) and "\n" not in str(err.value)


def test_the_registry_reads_its_own_group_only(plugin: None) -> None:
    other = Registry("drive", "--drive", object, {"x": "builtins:int"}, "qolo_hil.none",
                     AdcError)
    assert other.names() == ("x",) and other.load("x") is int


# -- qolo-controller --adc -----------------------------------------------------------------
@pytest.mark.parametrize(("name", "code", "needle"), [
    ("busy", 2, "busy: port 1 already in use"),
    ("dead", 1, "dead: no such device /dev/dead0"),
    ("broken", 1, "cannot be loaded: ModuleNotFoundError"),
    ("not_a_source", 1, "is not a ProgramAdcSource"),
])
def test_a_source_that_cannot_be_opened_exits_with_one_line(
        plugin: None, program_logging: None, capsys: pytest.CaptureFixture[str],
        name: str, code: int, needle: str) -> None:
    assert cli.main([*ARGS, "--adc", name]) == code
    err = capsys.readouterr().err.strip().splitlines()
    assert "Traceback" not in "\n".join(err) and needle in err[-1]
    assert [x for x in err if " ERROR " in x] == [err[-1]]


def test_an_unknown_source_is_refused_by_the_parser(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as ex:
        cli.main([*ARGS, "--adc", "nope"])
    err = capsys.readouterr().err.strip()
    assert ex.value.code == 2 and len(err.splitlines()) == 1 and "invalid choice" in err


def test_the_program_closes_its_source_whatever_ends_the_run(
        plugin: None, program_logging: None, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    class NoBus:
        def __init__(self, opts: object, adc: ProgramAdcSource, clock: object,
                     hooks: object = None) -> None:
            assert not adc.closed

        def run(self) -> int:
            raise CanLinkError("CAN interface 'socketcan' unavailable: no can0")

    monkeypatch.setattr(program_cli, "Program", NoBus)
    assert cli.main([*ARGS, "--adc", "constant"]) == 1
    err = capsys.readouterr().err
    assert "start-up: ADC constant on a constant 5 mV" in err and "no can0" in err
    opened = sys.modules[PLUGIN].ConstantAdc.opened
    assert len(opened) == 1 and opened[0].closed


def test_the_help_lists_the_sources(plugin: None) -> None:
    text = cli.build_parser().format_help()
    assert "{ads1256,broken,busy,constant,dead,inject,not_a_source}" in text
