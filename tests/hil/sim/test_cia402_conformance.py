"""The CiA 402 drive simulator's conformance to CiA 301 / CiA 402, judged by canopen's
own CiA 402 client (``BaseNode402``) in real time (the contract is
:mod:`tests.support.cia402_conformance`): in this process on ``virtual`` (the pair ticked
in real time by a thread) and against ``hil drive-sim --protocol cia402`` as its own
process on ``udp_multicast``."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import can
import numpy as np
import pytest

from firmware_bridge.clock import WallClock
from firmware_bridge.config import load_vehicle
from hil.cli.drive_sim import parse_fault, run_realtime
from hil.sim.cia402 import Cia402SimPair
from tests.support.can_env import udp_multicast_unusable, unique_udp_group
from tests.support.cia402_conformance import Cia402Conformance

#: canopen's client waits on the wall clock: scripts/test runs this module in its serial
#: pass, never beside other tests (conftest.py, --wallclock)
pytestmark = pytest.mark.wallclock


class TestConformanceInProcess(Cia402Conformance):
    """The pair in this process, ticked at 500 Hz of wall time by a thread."""

    def bus_kwargs(self) -> dict[str, Any]:
        return {"interface": "virtual",
                "channel": f"cia402-conformance-{os.getpid()}-{time.monotonic_ns()}"}

    @contextmanager
    def start_drives(self, bus_kwargs: dict[str, Any]) -> Iterator[None]:
        bus = can.Bus(**bus_kwargs)
        pair = Cia402SimPair(bus, load_vehicle("qolo_cia402"), rng=np.random.default_rng(0),
                             tick_rate_hz=500)
        for text in self.FAULTS:
            side, kind, params = parse_fault(text, pair.fault_kinds())
            pair.set_fault(kind, side, **params)
        stop = threading.Event()
        thread = threading.Thread(target=run_realtime, args=(pair.tick, 500, WallClock(0)),
                                  kwargs={"should_stop": stop.is_set}, daemon=True)
        thread.start()
        try:
            yield
        finally:
            stop.set()
            thread.join(5)
            bus.shutdown()


class TestConformanceDriveSimProcess(Cia402Conformance):
    """``hil drive-sim --protocol cia402`` in its own process."""

    def bus_kwargs(self) -> dict[str, Any]:
        group = unique_udp_group(0x5402)
        port = 43000 + (os.getpid() * 11 + time.monotonic_ns()) % 20000
        why = udp_multicast_unusable(group, port)
        if why is not None:
            pytest.skip(f"udp_multicast unusable on this machine: {why}")
        return {"interface": "udp_multicast", "channel": group, "port": port}

    @contextmanager
    def start_drives(self, bus_kwargs: dict[str, Any]) -> Iterator[None]:
        args = [sys.executable, "-m", "hil.cli.drive_sim", "drive-sim", "--interface",
                "udp_multicast", "--channel", bus_kwargs["channel"], "--can-option",
                f"port={bus_kwargs['port']}", "--vehicle", "qolo_cia402", "--protocol", "cia402",
                "--duration", "900", "--status-period", "60"]
        for text in self.FAULTS:
            args += ["--fault", text]
        proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            assert proc.stdout is not None
            line = proc.stdout.readline()      # "drive-sim: ... (Ctrl-C to stop)" once running
            assert line.startswith("drive-sim:"), line + (proc.stderr.read() if proc.stderr
                                                          else "")
            yield
        finally:
            proc.terminate()
            try:
                proc.communicate(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.communicate()
