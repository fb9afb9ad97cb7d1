"""The injection port stays on the bench: a non-loopback address is refused unless
allowed, and then only HMAC-SHA256-authenticated datagrams count; a key file must
be mode 0600; unauthenticated and replayed datagrams are counted and dropped;
``--adc ads1256`` never opens the port."""

from __future__ import annotations

import hashlib
import hmac
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from firmware_bridge.adc import AdcOptions, inject
from firmware_bridge.clock import SimClock
from firmware_bridge.config import load_vehicle
from firmware_bridge.errors import AdcAddressError

VEHICLE = load_vehicle("qolo")
N = len(VEHICLE.channels)
KEY = b"qolo bench key 0123456789abcdef"
TAG = 32  # HMAC-SHA256, restated


def key_file(tmp: Path, mode: int = 0o600, key: bytes = KEY) -> str:
    p = tmp / "inject.key"
    p.write_bytes(key)
    p.chmod(mode)
    return str(p)


def signed(seq: int, t_ns: int = 1_000, key: bytes = KEY) -> bytes:
    d = inject.encode_datagram(seq, t_ns, [float(i) for i in range(N)])
    return d + hmac.new(key, d, hashlib.sha256).digest()


def test_a_non_loopback_address_is_refused_unless_allowed_and_keyed(tmp_path: Path) -> None:
    with pytest.raises(AdcAddressError, match="refusing to bind UDP 0.0.0.0:0: not loopback"):
        inject.InjectAdc(VEHICLE.channels, "0.0.0.0:0", 0)
    with pytest.raises(AdcAddressError, match="only authenticated datagrams"):
        inject.InjectAdc(VEHICLE.channels, "0.0.0.0:0", 0, allow_remote=True)
    with inject.InjectAdc(VEHICLE.channels, "0.0.0.0:0", 0, allow_remote=True,
                          key=inject.load_key(key_file(tmp_path))) as a:
        assert a.origin.endswith("(HMAC-SHA256)")
    # loopback stays as it was: no key needed
    with inject.InjectAdc(VEHICLE.channels, "127.0.0.1:0", 0) as b:
        assert b.origin == "UDP 127.0.0.1:0"


def test_the_vehicle_file_or_the_options_allow_a_remote_port(tmp_path: Path) -> None:
    clock = SimClock(0)
    cfg = VEHICLE.adc_driver.inject.model_copy(update={
        "address": "0.0.0.0:0", "allow_remote": True, "key_file": key_file(tmp_path)})
    vehicle = VEHICLE.model_copy(update={"adc_driver": VEHICLE.adc_driver.model_copy(
        update={"inject": cfg})})
    with inject.InjectAdc.from_options(AdcOptions(vehicle, "v", clock)) as a:
        assert a.bound_address[0] == "0.0.0.0"
    with pytest.raises(AdcAddressError, match="not loopback"):
        inject.InjectAdc.from_options(AdcOptions(VEHICLE, "qolo", clock, "0.0.0.0:0"))
    with inject.InjectAdc.from_options(AdcOptions(VEHICLE, "qolo", clock, "0.0.0.0:0", True,
                                                  key_file(tmp_path))) as b:
        assert b.origin.endswith("(HMAC-SHA256)")


@pytest.mark.parametrize(("mode", "key", "match"), [
    (0o644, KEY, "mode 0644, expected 0600"),
    (0o640, KEY, "mode 0640, expected 0600"),
    (0o600, b"", "expected 1 to 4096 bytes, got 0"),
])
def test_a_bad_key_file_is_refused_in_one_line(tmp_path: Path, mode: int, key: bytes,
                                               match: str) -> None:
    with pytest.raises(AdcAddressError, match=match) as err:
        inject.load_key(key_file(tmp_path, mode, key))
    assert "\n" not in str(err.value)


def test_a_missing_key_file_is_refused(tmp_path: Path) -> None:
    with pytest.raises(AdcAddressError, match="No such file"):
        inject.load_key(str(tmp_path / "none.key"))


def flipped(seq: int, i: int) -> bytes:
    """A signed datagram with bit 0 of byte ``i`` flipped (header, values or tag)."""
    d = signed(seq)
    return d[:i] + bytes([d[i] ^ 1]) + d[i + 1:]


def _port(key: bytes | None = KEY) -> inject.InjectAdc:
    return inject.InjectAdc(VEHICLE.channels, "127.0.0.1:0", 0, key=key)


@given(st.lists(st.one_of(
    st.binary(max_size=120),                                  # garbage
    st.builds(lambda s: signed(s, key=b"another key"), st.integers(0, 2**32 - 1)),
    st.builds(flipped, st.integers(0, 2**32 - 1), st.integers(0, 16 + 4 * N + TAG - 1)),
    st.builds(lambda s: inject.encode_datagram(s, 1_000, [0.0] * N),  # unsigned
              st.integers(0, 2**32 - 1)),
), max_size=30))
def test_no_datagram_without_the_keys_tag_is_ever_accepted(datagrams: list[bytes]) -> None:
    with _port() as a:
        for d in datagrams:
            a._accept(d)
        c = a.counters
        assert c.accepted == 0 and a.read(10**18) is None
        assert c.received == len(datagrams) == c.classified()


def test_a_replayed_authenticated_datagram_is_counted_and_dropped() -> None:
    with _port() as a:
        a._accept(signed(7, 1_000))
        a._accept(signed(7, 1_000))      # the same datagram again
        a._accept(signed(6, 2_000))      # an older one
        a._accept(signed(8, 3_000))
        c = a.counters
        assert (c.accepted, c.replayed, c.unauthenticated) == (2, 2, 0)
        s = a.read(10**18)
        assert s is not None and s.t_ns == 3_000


def test_authenticated_datagrams_over_the_socket_are_samples() -> None:
    with _port() as a, socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
        tx.sendto(inject.sign_datagram(inject.encode_datagram(1, 500, [1.0] * N), KEY),
                  a.bound_address)
        tx.sendto(inject.encode_datagram(2, 600, [2.0] * N), a.bound_address)  # unsigned
        for _ in range(100):
            if a.counters.received == 2:
                break
            a.read(10**18)
        s = a.read(10**18)
        assert s is not None and s.values == tuple([1.0] * N)
        assert a.counters.unauthenticated == 1


def test_ads1256_never_opens_the_injection_port(tmp_path: Path) -> None:
    code = ("import sys\n"
            "from firmware_bridge.adc import AdcOptions\n"
            "from firmware_bridge.adc.sources import open_adc\n"
            "from firmware_bridge.clock import SimClock\n"
            "from firmware_bridge.config import load_vehicle\n"
            "from firmware_bridge.errors import AdcError\n"
            "v = load_vehicle('qolo')\n"
            "try:\n"
            "    open_adc('ads1256', AdcOptions(v, 'qolo', SimClock(0), '127.0.0.1:0'))\n"
            "except AdcError:\n"
            "    pass\n"
            "print('firmware_bridge.adc.inject' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env={**os.environ, "PYTHONPATH": str(Path.cwd())})
    assert out.stdout.strip().splitlines()[-1] == "False", out


@pytest.mark.parametrize("flag", [["--adc-allow-remote"], ["--adc-key-file", "k"]])
def test_the_injection_options_only_go_with_inject(flag: list[str]) -> None:
    out = subprocess.run([sys.executable, "-m", "firmware_bridge", "--vehicle", "qolo",
                          "--profile", "firmware_bridge/vehicles/qolo_nominal.yaml",
                          "--adc", "ads1256", *flag], capture_output=True, text=True,
                         check=False)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "only with --adc inject" in lines[0], out.stderr
