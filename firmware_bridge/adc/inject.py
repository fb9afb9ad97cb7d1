"""``inject``: the HIL injection port, an :class:`AdcSource` fed over UDP.

The bench (or any tool) sends timestamped ADC samples as datagrams to a UDP
socket the controller binds (loopback by default; ``adc_driver.inject.address``
in the vehicle file or ``qolo-controller --adc-address``). The wire format is
versioned and documented in ``docs/inject.md``::

    offset size  field
    0      2     magic  b"QI"
    2      1     version (1)
    3      1     channel count n (must equal the vehicle's channel count)
    4      4     sequence number, uint32, +1 per sample (wraps)
    8      8     sample time, int64 ns, CLOCK_MONOTONIC of the sending host
    16     4·n   values, float32, in vehicle.channels order (ADC units, mV)

all little-endian. With a key (``adc_driver.inject.key_file`` or ``--adc-key-file``,
required to bind an address that is not loopback) every datagram is followed by
its 32-byte HMAC-SHA256 tag under that key (:func:`sign_datagram`); one without a
valid tag is counted (``unauthenticated``) and dropped, and an authenticated one
whose sequence number is not newer than the last accepted is a replay
(``replayed``), dropped. A datagram of the wrong size, magic, version or channel
count, or with a non-finite value, is counted and dropped; so is one whose
sequence number is not newer than the last accepted (a reordered, late one).
Nothing here raises for received bytes. Lost samples (a sequence gap) are
counted; the controller sees loss and lateness as it must, through sensor
health: :meth:`InjectAdc.read` returns the newest accepted sample with its own
sample time, which goes stale when the stream stops.

Sample times are CLOCK_MONOTONIC (``time.monotonic_ns``; sender and controller
are on the same host); ``mono_origin_ns`` maps them onto the controller's run
clock (``t_run = t_mono − mono_origin_ns``). A sample stamped after the time a
read asks for (sent while that tick ran) is held back until a read at or after
its time (the :class:`AdcSource` contract), at most :data:`MAX_PER_READ` of them
(:meth:`InjectAdc.next_sample_ns` says when the first of them is due).

The socket is the source's :attr:`~InjectAdc.arrival_fd`: the program's loop wakes
when a datagram arrives and runs the intent step on it
(:mod:`firmware_bridge.intent_trigger`).

Figures (:meth:`InjectAdc.figures`): the datagram counters of
:class:`InjectCounters` (counts) and ``sample_rate_hz``, the accepted samples'
mean rate by their sample times.
"""

from __future__ import annotations

import errno
import hashlib
import hmac
import ipaddress
import logging
import math
import os
import socket
import stat
import struct
import time
from collections import deque
from dataclasses import dataclass, fields
from typing import Self

from firmware_bridge.adc import AdcOptions, AdcSample, ProgramAdcSource, SampleRate
from firmware_bridge.clock import Clock
from firmware_bridge.config import split_host_port
from firmware_bridge.errors import AdcAddressError

log = logging.getLogger(__name__)

MAGIC = b"QI"
VERSION = 1
HEADER = struct.Struct("<2sBBIq")
MAX_DATAGRAM = 65_535
#: datagrams drained per read() at most (a flood cannot stall the intent tick)
MAX_PER_READ = 256
#: the HMAC-SHA256 tag after an authenticated datagram, bytes
TAG_SIZE = 32
#: the longest key file read, bytes
MAX_KEY_BYTES = 4096


@dataclass(slots=True)
class InjectCounters:
    """Datagram counters (monotonic). Every datagram received is counted once in
    ``received`` and once in exactly one of the other classes."""

    received: int = 0
    accepted: int = 0
    bad_size: int = 0
    bad_magic: int = 0
    bad_version: int = 0
    bad_channel_count: int = 0
    non_finite: int = 0
    out_of_order: int = 0
    unauthenticated: int = 0  # with a key: no valid HMAC tag
    replayed: int = 0        # with a key: authenticated, but its sequence number not newer
    lost: int = 0            # samples missing in sequence gaps (not a datagram class)

    def classified(self) -> int:
        return (self.accepted + self.bad_size + self.bad_magic + self.bad_version
                + self.bad_channel_count + self.non_finite + self.out_of_order
                + self.unauthenticated + self.replayed)

    def as_dict(self) -> dict[str, int]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


def encode_datagram(seq: int, t_mono_ns: int, values: tuple[float, ...] | list[float]) -> bytes:
    """One sample as a datagram (the sender's side; used by the bench).

    Raises:
        ValueError: more than 255 channels, or a time outside int64.
    """
    n = len(values)
    if n > 255:
        raise ValueError(f"at most 255 channels, got {n}")
    return HEADER.pack(MAGIC, VERSION, n, seq & 0xFFFFFFFF, t_mono_ns) + struct.pack(
        f"<{n}f", *values)


def sign_datagram(datagram: bytes, key: bytes) -> bytes:
    """``datagram`` followed by its HMAC-SHA256 tag under ``key`` (the sender's side)."""
    return datagram + hmac.new(key, datagram, hashlib.sha256).digest()


def load_key(path: str) -> bytes:
    """The injection port's HMAC key: the bytes of a file of mode 0600 (no access for
    group or others).

    Raises:
        AdcAddressError: the file is missing or unreadable, its mode lets others read
            or write it, or it is empty or longer than :data:`MAX_KEY_BYTES`.
    """
    try:
        st = os.stat(path)
    except OSError as err:
        raise AdcAddressError(f"inject: key file {path}: {err.strerror or err}") from None
    mode = stat.S_IMODE(st.st_mode)
    if mode & 0o077:
        raise AdcAddressError(f"inject: key file {path}: mode {mode:04o}, expected 0600 "
                              "(chmod 600; the key must not be readable by others)")
    try:
        with open(path, "rb") as fh:
            key = fh.read(MAX_KEY_BYTES + 1)
    except OSError as err:
        raise AdcAddressError(f"inject: key file {path}: {err.strerror or err}") from None
    if not 0 < len(key) <= MAX_KEY_BYTES:
        raise AdcAddressError(f"inject: key file {path}: expected 1 to {MAX_KEY_BYTES} "
                              f"bytes, got {len(key)}")
    return key


def _is_loopback(host: str) -> bool:
    try:
        return ipaddress.ip_address(host.split("%")[0]).is_loopback
    except ValueError:
        return False


def monotonic_origin_ns(clock: Clock) -> int:
    """CLOCK_MONOTONIC ns at the clock's run time 0 (reads the clock: a
    :class:`~firmware_bridge.clock.WallClock` starts now)."""
    run = clock.now_ns()
    return time.monotonic_ns() - run


class InjectAdc(ProgramAdcSource):
    """The controller's end of the injection port; ``qolo-controller --adc inject``
    opens it with :meth:`from_options`.

    Args:
        channels: the vehicle's channel names (their count is the datagrams' n).
        address: ``HOST:PORT`` to bind (UDP; port 0: any free port, see
            :attr:`bound_address`).
        mono_origin_ns: CLOCK_MONOTONIC ns of the controller's run time 0.
        allow_remote: an address that is not loopback may be bound (else refused).
        key: the HMAC key every datagram must be signed with (required for an address
            that is not loopback); None: datagrams are not authenticated.

    Raises:
        AdcAddressError: the address cannot be bound (in use, not local, malformed),
            is not loopback and not allowed, or is remote without a key.
    """

    def __init__(self, channels: tuple[str, ...] | list[str], address: str,
                 mono_origin_ns: int, *, allow_remote: bool = False,
                 key: bytes | None = None) -> None:
        self.channels = tuple(channels)
        self._n = len(self.channels)
        self._size = HEADER.size + 4 * self._n
        self._values = struct.Struct(f"<{self._n}f")
        self.mono_origin_ns = mono_origin_ns
        self.counters = InjectCounters()
        self._rate = SampleRate()
        self.origin = f"UDP {address}"
        self._last_seq: int | None = None
        self._latest: AdcSample | None = None
        #: accepted samples stamped after the reading tick's time (sent while it ran)
        self._ahead: deque[AdcSample] = deque(maxlen=MAX_PER_READ)
        self.address = address
        self._key = key
        try:
            host, port = split_host_port(address, ephemeral=True)
            infos = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM)
            family, _, _, _, sockaddr = infos[0]
            sock = socket.socket(family, socket.SOCK_DGRAM)
        except (ValueError, OSError) as err:
            raise AdcAddressError(f"inject: cannot use address {address!r}: {err}") from err
        if not _is_loopback(str(sockaddr[0])):
            why = None
            if not allow_remote:
                why = ("not loopback: the injection port stays on the bench unless "
                       "adc_driver.inject.allow_remote or --adc-allow-remote allows it")
            elif key is None:
                why = ("not loopback: a remote injection port takes only authenticated "
                       "datagrams (adc_driver.inject.key_file or --adc-key-file)")
            if why is not None:
                sock.close()
                raise AdcAddressError(f"inject: refusing to bind UDP {address}: {why}")
        if key is not None:
            self.origin += " (HMAC-SHA256)"
        try:
            sock.bind(sockaddr)
        except OSError as err:
            sock.close()
            why = "already in use" if err.errno == errno.EADDRINUSE else str(err)
            raise AdcAddressError(f"inject: cannot bind UDP {address}: {why}") from err
        sock.setblocking(False)
        self._sock = sock
        name = sock.getsockname()
        self.bound_address: tuple[str, int] = (name[0], name[1])

    def read(self, now_ns: int) -> AdcSample | None:
        """Drain the socket (at most :data:`MAX_PER_READ` datagrams) and return the
        newest accepted sample taken at or before ``now_ns`` (None if none yet)."""
        recv = self._sock.recv
        for _ in range(MAX_PER_READ):
            try:
                data = recv(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                break
            self._accept(data)
        ahead = self._ahead
        while ahead and ahead[0].t_ns <= now_ns:  # taken by now: the newest one counts
            self._latest = ahead.popleft()
        return self._latest

    def next_sample_ns(self, after_ns: int) -> int | None:
        """The time of the first held-back sample after ``after_ns`` (ns), or None: what
        has not arrived yet is signalled by :attr:`arrival_fd`."""
        for sample in self._ahead:
            if sample.t_ns > after_ns:
                return sample.t_ns
        return None

    @property
    def arrival_fd(self) -> int:
        """The UDP socket's descriptor (readable when a datagram arrived)."""
        return self._sock.fileno()

    def _accept(self, data: bytes) -> None:
        c = self.counters
        c.received += 1
        key = self._key
        if key is not None:  # first the tag: nothing of an unauthenticated datagram is read
            data, tag = data[:-TAG_SIZE], data[-TAG_SIZE:]
            if len(tag) < TAG_SIZE or not hmac.compare_digest(
                    hmac.new(key, data, hashlib.sha256).digest(), tag):
                c.unauthenticated += 1
                return
        if len(data) < HEADER.size:
            c.bad_size += 1
            return
        magic, version, n, seq, t_mono = HEADER.unpack_from(data)
        if magic != MAGIC:
            c.bad_magic += 1
            return
        if version != VERSION:
            c.bad_version += 1
            return
        if n != self._n:
            c.bad_channel_count += 1
            return
        if len(data) != self._size:
            c.bad_size += 1
            return
        values = self._values.unpack_from(data, HEADER.size)
        if not all(math.isfinite(v) for v in values):
            c.non_finite += 1
            return
        last = self._last_seq
        if last is not None:
            ahead = (seq - last) & 0xFFFFFFFF
            if ahead == 0 or ahead >= 0x80000000:
                if key is not None:
                    c.replayed += 1
                else:
                    c.out_of_order += 1
                return
            c.lost += ahead - 1
        self._last_seq = seq
        c.accepted += 1
        t_ns = t_mono - self.mono_origin_ns
        self._rate.note(t_ns)
        self._ahead.append(AdcSample(t_ns, values))

    def _release(self) -> None:
        """Close the socket."""
        self._sock.close()

    def figures(self) -> dict[str, float]:
        """The datagram counters (counts) and ``sample_rate_hz`` (module docstring)."""
        return {**self.counters.as_dict(), "sample_rate_hz": self._rate.hz}

    @classmethod
    def from_options(cls, options: AdcOptions) -> Self:
        """The port at ``--adc-address``, else at the vehicle file's
        ``adc_driver.inject.address``; sample times mapped onto ``options.clock``
        (:func:`monotonic_origin_ns`, which starts a wall clock).

        Raises:
            AdcAddressError: the address cannot be bound.
        """
        v = options.vehicle
        cfg = v.adc_driver.inject
        address = options.address or cfg.address
        path = options.key_file or cfg.key_file
        key = None if path is None else load_key(path)
        return cls(v.channels, address, monotonic_origin_ns(options.clock),
                   allow_remote=options.allow_remote or cfg.allow_remote, key=key)


__all__ = ["HEADER", "MAGIC", "TAG_SIZE", "VERSION", "InjectAdc", "InjectCounters",
           "encode_datagram", "load_key", "monotonic_origin_ns", "sign_datagram"]
