"""The ADC seam: one timestamped sample of every channel, from a source with a life.

The controller reads its sensors only through :class:`AdcSource`, after
python-can's ``BusABC``: one abstract hook (:meth:`AdcSource.read`), and what
every source shares in the base: :meth:`~AdcSource.close` (safe to call twice; a
source overrides only the :meth:`~AdcSource._release` hook), the context manager
and :meth:`~AdcSource.figures` (what the source measured; empty by default).

When a sample arrives is part of the seam, so the intent step can run on it
(:mod:`firmware_bridge.intent_trigger`): a source that knows its sample times ahead
says when the next one is taken (:meth:`~AdcSource.next_sample_ns`: replays and
simulated riders, in simulated time), a live one gives a file descriptor that is
readable once a sample has arrived (:attr:`~AdcSource.arrival_fd`: the injection
socket, the ADS1256 scan thread's pipe). A source with neither is read at fixed
intent ticks.

The sources the vehicle program opens by name (``qolo-controller --adc``) are
:class:`ProgramAdcSource`\\ s, each built by one class method from the program's
:class:`AdcOptions`; :mod:`firmware_bridge.adc.sources` holds their registry:

* ``ads1256`` (:mod:`firmware_bridge.adc.ads1256`): the TI ADS1256 on the vehicle;
* ``inject`` (:mod:`firmware_bridge.adc.inject`): the HIL injection port (UDP).

The bench's own sources implement the same seam: the replay of a scenario's
input timeline (``hil.scenario.replay_adc``) and a closed-loop rider
(``hil.riders.closed_loop``).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass
from types import TracebackType
from typing import TYPE_CHECKING, Self

from firmware_bridge.clock import NS_PER_S

if TYPE_CHECKING:
    from firmware_bridge.clock import Clock
    from firmware_bridge.config import VehicleConfig


@dataclass(frozen=True, slots=True)
class AdcSample:
    """All ADC channels at one instant.

    Attributes:
        t_ns: when the sample was taken, integer nanoseconds on the run's clock.
        values: one value per channel in ``vehicle.channels`` order, ADC units
            (millivolts on the reference board).
    """

    t_ns: int
    values: tuple[float, ...]


class AdcSource(ABC):
    """Where the controller's samples come from.

    A source is open once built and holds what it opened (a device, a socket, a
    stream of blocks) until :meth:`close`; ``with source:`` closes it on the way
    out. :meth:`read` is the controller's only call on its tick.

    Attributes:
        channels: the channel names, in the order of ``AdcSample.values``.
    """

    channels: tuple[str, ...]
    #: True for a source whose :meth:`next_sample_ns` knows every sample time ahead
    knows_sample_times: bool = False
    #: set by :meth:`close` (a class default: a source's ``__init__`` need not call ours)
    _closed: bool = False

    @abstractmethod
    def read(self, now_ns: int) -> AdcSample | None:
        """The newest sample taken at or before ``now_ns`` (ns), or None if none yet.

        A stale sensor shows up as a sample whose ``t_ns`` lags ``now_ns``; the
        caller (sensor health) decides what is too old. Never raises for a
        missing sample. Not to be called after :meth:`close`.
        """

    def next_sample_ns(self, after_ns: int) -> int | None:
        """When the first sample taken strictly after ``after_ns`` (ns) is taken, where
        the source knows it: every sample of a replay or a simulated rider
        (:attr:`knows_sample_times`), or one a live source already holds but may not
        serve before its time. The intent step is scheduled then. None: not known (a
        live device signals arrivals on :attr:`arrival_fd`) or no sample is left.
        This default: None."""
        return None

    @property
    def arrival_fd(self) -> int | None:
        """A file descriptor that becomes readable when a sample has arrived (a socket,
        a pipe the scan thread writes), for a live source: the program wakes on it. A
        :meth:`read` consumes what made it readable. None (this default): none."""
        return None

    def figures(self) -> Mapping[str, float]:
        """What the source measured so far (for the program's summary line).

        The same keys on every call. A key ending in a unit (``_hz``, ``_s``,
        ``_ns``, ``_mv``) is a float in that unit (``sample_rate_hz``); every
        other key is an int count of what it names (``samples``,
        ``drdy_timeouts``, ``bad_magic`` datagrams). Empty for a source that
        measures nothing (this default).
        """
        return {}

    @property
    def closed(self) -> bool:
        """True once :meth:`close` was called."""
        return self._closed

    def close(self) -> None:
        """Release what the source holds (device, socket, stream). Safe to call twice:
        the second call does nothing. A source overrides :meth:`_release`, not this."""
        if self._closed:
            return
        self._closed = True
        self._release()

    def _release(self) -> None:
        """The hook :meth:`close` calls once: free what the source holds (nothing here)."""

    def __enter__(self) -> Self:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


class SampleRate:
    """The mean rate of a source's samples from their times, for its figures:
    ``(n − 1) / (last − first)`` in Hz (0.0 before two samples)."""

    __slots__ = ("first_ns", "last_ns", "n")

    def __init__(self) -> None:
        self.first_ns = self.last_ns = self.n = 0

    def note(self, t_ns: int) -> None:
        """One more sample, taken at ``t_ns`` (ns)."""
        if self.n == 0:
            self.first_ns = t_ns
        self.last_ns = t_ns
        self.n += 1

    @property
    def hz(self) -> float:
        span_ns = self.last_ns - self.first_ns
        return (self.n - 1) * NS_PER_S / span_ns if self.n > 1 and span_ns > 0 else 0.0


@dataclass(frozen=True)
class AdcOptions:
    """What the vehicle program gives a source it opens by name.

    Attributes:
        vehicle: the validated vehicle file (channels, ``adc_driver`` sections).
        vehicle_file: how the vehicle was named (``--vehicle``), for error messages.
        clock: the program's run clock; sample times are on it (reading it starts it).
        address: ``--adc-address HOST:PORT`` (already checked), or None: the
            vehicle file's address, for a source that has one.
        allow_remote: ``--adc-allow-remote``: the injection port may bind an address
            that is not loopback (or the vehicle file's ``allow_remote``).
        key_file: ``--adc-key-file FILE``, or None: the vehicle file's ``key_file``.
    """

    vehicle: VehicleConfig
    vehicle_file: str
    clock: Clock
    address: str | None = None
    allow_remote: bool = False
    key_file: str | None = None


class ProgramAdcSource(AdcSource):
    """A source the vehicle program opens by name (``qolo-controller --adc NAME``,
    :data:`firmware_bridge.adc.sources.ADC_SOURCES`).

    Attributes:
        origin: where the samples come from, for the start-up log line
            (``UDP 127.0.0.1:47110``, ``spidev0.0, DRDY /dev/gpiochip0 line 17``).
    """

    origin: str

    @classmethod
    @abstractmethod
    def from_options(cls, options: AdcOptions) -> Self:
        """Open the source for the program: the one constructor every program source has.

        Raises:
            ConfigError: the vehicle file lacks what the source needs (exit 2).
            AdcAddressError: the source's address cannot be used (exit 2).
            AdcError: the device cannot be opened or does not answer (exit 1).
        """


__all__ = ["AdcOptions", "AdcSample", "AdcSource", "ProgramAdcSource", "SampleRate"]
