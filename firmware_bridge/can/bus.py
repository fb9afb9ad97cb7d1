"""A python-can bus built from the vehicle file's ``can:`` section.

``interface`` is any python-can interface name (``virtual`` is the default in the
shipped vehicles; ``udp_multicast`` links to a drive simulator in another
process; ``socketcan`` drives real hardware on ``can0``/``vcan0``), or ``auto``.

Configuration conventions:

* An explicit interface: the vehicle file is authoritative. python-can's own
  configuration sources (``can.rc``, ``CAN_INTERFACE``/``CAN_CHANNEL``/
  ``CAN_BITRATE``/``CAN_CONFIG`` environment variables, ``~/can.conf``,
  ``/etc/can.conf``, ``~/.can``, ``~/.canrc``) are ignored, so a stray file on a
  bench PC cannot change which bus a run uses.
* ``interface: auto``: the interface, channel, bitrate and extra options come from
  python-can's configuration sources (:func:`can.util.load_config`, the
  ``[default]`` section, or the section named by option ``config_context``);
  the vehicle file's ``channel``/``bitrate``/``options`` fill only what those
  sources leave unset.

Options (``can.options`` and keyword overrides) are validated against python-can's
own API for the chosen backend: the named parameters of its ``__init__`` signature,
:class:`can.BusABC`'s ``can_filters``, and, for a backend that takes a ``timing``
parameter, the bit-timing fields of python-can's typed configuration
(:class:`can.typechecking.BitTimingDict` / ``BitTimingFdDict``), which are built
into a :class:`can.BitTiming` / :class:`can.BitTimingFd` (python-can validates the
values). An unknown key is a :class:`ConfigError` naming the key and the accepted
ones, never silently ignored. (An option a backend reads only from ``**kwargs``
and documents in prose alone is refused: pass bit timings as fields or ``timing``.) Backends are imported lazily, only when
chosen (``can.interfaces.BACKENDS``). ``bitrate`` is passed only to backends
that take one (``virtual`` and ``udp_multicast`` have no bit rate).

``udp_multicast`` always delivers a process's own frames back to it (multicast
loopback) and refuses ``receive_own_messages=True``; the flag is therefore not
passed to it, and the drive protocol filters echoed frames by direction.
"""

from __future__ import annotations

import contextlib
import importlib
import inspect
import ipaddress
import json
from functools import cache
from typing import Any

import can
from can.interfaces import BACKENDS
from can.typechecking import BitTimingDict, BitTimingFdDict

from firmware_bridge.config import CanConfig
from firmware_bridge.errors import CanLinkError, ConfigError

AUTO = "auto"
_CONFIG_FILE = "can config"
#: keys that python-can handles itself and never reach a backend as options
_RESERVED = frozenset({"interface", "channel", "bustype", "context", "self", "kwargs", "args"})
#: backends that echo own frames by design and refuse receive_own_messages=True
_ALWAYS_ECHO = frozenset({"udp_multicast"})


def bus_class(interface: str) -> type[can.BusABC]:
    """The python-can bus class of an interface name, imported lazily.

    Raises:
        ConfigError: the name is not a python-can interface (lists the known ones).
        CanLinkError: the backend module cannot be imported (a missing vendor driver).
    """
    try:
        module_name, class_name = BACKENDS[interface]
    except KeyError:
        known = ", ".join(sorted(BACKENDS))
        raise ConfigError(_CONFIG_FILE, "can.interface",
                          f"unknown python-can interface {interface!r} "
                          f"(known: {AUTO}, {known})") from None
    try:
        module = importlib.import_module(module_name)
        cls = getattr(module, class_name)
    except Exception as err:  # any import-time failure of a vendor backend
        raise CanLinkError(f"CAN interface {interface!r} unavailable: "
                           f"{type(err).__name__}: {err}") from err
    if not (isinstance(cls, type) and issubclass(cls, can.BusABC)):
        raise CanLinkError(f"CAN interface {interface!r}: {class_name} is not a can.BusABC")
    return cls


#: python-can's typed bit-timing configuration: fields → the class it builds
_TIMING_FIELDS: tuple[tuple[frozenset[str], type[can.BitTiming | can.BitTimingFd]], ...] = (
    (frozenset(BitTimingDict.__annotations__), can.BitTiming),
    (frozenset(BitTimingFdDict.__annotations__), can.BitTimingFd),
)


@cache
def accepted_options(cls: type[can.BusABC]) -> frozenset[str]:
    """Option names python-can's API gives for a bus class: its ``__init__``
    parameters (signature), ``can_filters`` (handled by :class:`can.BusABC` for
    every backend) and, where it takes ``timing``, the bit-timing fields."""
    names: set[str] = {"can_filters"}
    try:
        sig = inspect.signature(cls.__init__)
    except (TypeError, ValueError):  # pragma: no cover - C extensions
        sig = None
    if sig is not None:
        for p in sig.parameters.values():
            if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY):
                names.add(p.name)
    if "timing" in names:
        for fields, _ in _TIMING_FIELDS:
            names |= fields
    return frozenset(names - _RESERVED)


def _timing(interface: str, options: dict[str, Any]) -> dict[str, Any]:
    """Bit-timing fields given as options → one ``timing`` object (python-can's classes).

    Raises:
        ConfigError: fields of neither class, mixed with ``timing``, or invalid values.
    """
    given = {k for k in options if any(k in f for f, _ in _TIMING_FIELDS)}
    if not given:
        return options
    if "timing" in options:
        raise ConfigError(_CONFIG_FILE, f"can.options.{min(given)}",
                          "give bit timing either as `timing` or as its fields, not both")
    for fields, klass in _TIMING_FIELDS:
        if given <= fields:
            try:
                timing = klass(**{k: options[k] for k in given})
            except (TypeError, ValueError) as err:
                raise ConfigError(_CONFIG_FILE, "can.options", f"bit timing for {interface!r}: "
                                  f"{' '.join(str(err).split())}") from err
            rest = {k: v for k, v in options.items() if k not in given}
            return {**rest, "timing": timing}
    raise ConfigError(_CONFIG_FILE, "can.options", f"bit-timing fields {sorted(given)} are "
                      "neither a can.BitTiming nor a can.BitTimingFd")


def _validate(interface: str, cls: type[can.BusABC], options: dict[str, Any], *,
              source: str = _CONFIG_FILE, key_prefix: str = "can.options.") -> None:
    ok = accepted_options(cls)
    for key in options:
        if key in _RESERVED or key not in ok:
            raise ConfigError(source, f"{key_prefix}{key}",
                              f"not an option of python-can interface {interface!r} "
                              f"(accepted: {', '.join(sorted(ok))})")


def _resolve_auto(can_cfg: CanConfig, options: dict[str, Any]) -> dict[str, Any]:
    """python-can's own configuration (rc, environment, config files) for ``auto``."""
    given = dict(options)
    context = given.pop("config_context", None)
    try:
        cfg: dict[str, Any] = dict(can.util.load_config(config=given, context=context))
    except (NotImplementedError, ValueError, TypeError) as err:
        raise ConfigError(_CONFIG_FILE, "can.interface",
                          f"auto: python-can configuration invalid: {err}") from err
    if not cfg.get("interface"):
        raise ConfigError(_CONFIG_FILE, "can.interface",
                          "auto: no interface in python-can's configuration "
                          "(can.rc, CAN_INTERFACE, ~/can.conf, ~/.canrc)")
    if cfg.get("channel") is None:
        cfg["channel"] = can_cfg.channel
    cfg.setdefault("bitrate", can_cfg.bitrate)
    return cfg


def check_bus(can_cfg: CanConfig, *, command_line: bool = False) -> None:
    """Everything :func:`open_bus` checks before it opens anything: the interface is
    a python-can one whose backend imports, every option is its own, bit-timing fields
    build a timing. Nothing is opened, so a command line is refused before its ADC, its
    bus or its outputs are touched. ``command_line``: the refusal names the options
    (``--interface``, ``--can-option``) rather than the vehicle file's keys.

    Raises:
        ConfigError: unknown interface name, an option the backend does not take, or
            bad bit-timing fields.
        CanLinkError: the backend module cannot be imported (a missing vendor driver).
    """
    options: dict[str, Any] = dict(can_cfg.options)
    if can_cfg.interface == AUTO:
        cfg = _resolve_auto(can_cfg, options)
        interface = str(cfg.pop("interface"))
        cfg.pop("channel", None)
        cfg.pop("bitrate", None)
        options = cfg
    else:
        interface = can_cfg.interface
    if interface == "udp_multicast":
        _check_multicast_group(can_cfg.channel, command_line=command_line)
    try:
        cls = bus_class(interface)
        if command_line:
            _validate(interface, cls, options, source="--can-option", key_prefix="")
        else:
            _validate(interface, cls, options)
        _timing(interface, options)
    except ConfigError as err:
        if not command_line or err.key != "can.interface":
            raise
        raise ConfigError("--interface", "", err.expected) from None


def _check_multicast_group(channel: object, *, command_line: bool) -> None:
    """A ``udp_multicast`` channel is a multicast group address (IPv4 224.0.0.0/4 or
    IPv6 ff00::/8), as python-can joins it.

    Raises:
        ConfigError: anything else (an empty name, a host name, a unicast address).
    """
    try:
        ok = ipaddress.ip_address(str(channel)).is_multicast
    except ValueError:
        ok = False
    if not ok:
        raise ConfigError("--channel" if command_line else _CONFIG_FILE,
                          "" if command_line else "can.channel",
                          f"udp_multicast needs a multicast group address (e.g. "
                          f"239.74.163.2 or ff15:7079:7468:6f6e:6465:6d6f:6d63:6173), "
                          f"got {str(channel)!r}")


def probe_bus(can_cfg: CanConfig) -> None:
    """Check that the bus of ``can_cfg`` can be opened (then close it again): the
    interface is known, its options are its own, the channel exists. Call before
    any output is written, so a bad bus refuses a run that has touched nothing.

    Raises:
        ConfigError: unknown interface name or an option the backend does not take.
        CanLinkError: the bus cannot be opened.
    """
    bus = open_bus(can_cfg)
    with contextlib.suppress(Exception):  # closing a just-opened bus: nothing to report
        bus.shutdown()


def open_bus(can_cfg: CanConfig, *, receive_own_messages: bool = False,
             **overrides: Any) -> can.BusABC:
    """Open the python-can bus described by ``can_cfg``.

    Args:
        can_cfg: the vehicle file's ``can:`` section (interface, channel,
            bitrate in bit/s, options).
        receive_own_messages: deliver this bus's own frames back to it (where
            the backend supports it; ``udp_multicast`` always does).
        **overrides: backend options that replace ``can_cfg.options`` entries.

    Returns:
        An open :class:`can.BusABC`; the caller shuts it down (it is a context
        manager).

    Raises:
        ConfigError: unknown interface name or an option the backend does not take.
        CanLinkError: the bus cannot be opened (no driver, no ``AF_CAN``, no such
            device, permission denied...); chained ``from`` the backend's error.
    """
    options: dict[str, Any] = {**can_cfg.options, **overrides}
    if can_cfg.interface == AUTO:
        cfg = _resolve_auto(can_cfg, options)
        interface = str(cfg.pop("interface"))
        channel = cfg.pop("channel")
        bitrate = cfg.pop("bitrate", None)
        options = cfg
    else:
        interface, channel, bitrate = can_cfg.interface, can_cfg.channel, can_cfg.bitrate
    cls = bus_class(interface)
    _validate(interface, cls, options)
    kwargs = _timing(interface, dict(options))
    accepted = accepted_options(cls)
    if bitrate is not None and "bitrate" in accepted:
        kwargs.setdefault("bitrate", bitrate)
    if interface not in _ALWAYS_ECHO and "receive_own_messages" in accepted:
        kwargs["receive_own_messages"] = receive_own_messages
    try:
        return cls(channel, **kwargs)
    except (can.CanError, OSError, AttributeError, ValueError, TypeError,
            NotImplementedError, ImportError) as err:
        raise CanLinkError(f"cannot open CAN bus {interface}:{channel}: "
                           f"{type(err).__name__}: {' '.join(str(err).split())}") from err


def parse_can_options(items: list[str]) -> dict[str, Any]:
    """``--can-option KEY=VALUE`` items → python-can interface options.

    Values are read as JSON where they parse (``port=51000`` → int,
    ``fd=true`` → bool), else kept as strings. The options are validated
    against the interface by :func:`firmware_bridge.can.bus.open_bus`.

    Raises:
        ConfigError: an item is not ``KEY=VALUE``.
    """
    out: dict[str, Any] = {}
    for item in items:
        key, eq, value = item.partition("=")
        if not eq or not key:
            raise ConfigError("--can-option", item, "expected KEY=VALUE")
        try:
            out[key] = json.loads(value)
        except ValueError:
            out[key] = value
    return out


def bus_state(bus: can.BusABC) -> can.BusState:
    """The backend-reported bus state; :attr:`can.BusState.ACTIVE` where the
    backend cannot tell (python-can's own default)."""
    try:
        return bus.state
    except (NotImplementedError, can.CanError, OSError):
        return can.BusState.ACTIVE


__all__ = ["AUTO", "accepted_options", "bus_class", "bus_state", "check_bus", "open_bus",
           "parse_can_options", "probe_bus"]
