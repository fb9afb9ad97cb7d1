"""One controller per bus, as a process: ``qolo-controller`` started on a bus where
another controller's status frames are heard refuses to start, exit 3, with its log
line (docs/deploy.md), before any frame to the drives."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import threading
import time

import can
import pytest

from firmware_bridge.can.status import STATUS_FRAME_ID
from firmware_bridge.program import EXIT_BUS_TAKEN
from tests.support.can_env import udp_multicast_unusable, unique_udp_group

#: a real socket and a process of its own: not beside other tests (conftest.py)
pytestmark = pytest.mark.wallclock

VEHICLE = "scenarios/process/vehicles/qolo_process.yaml"
PROFILE = "scenarios/process/vehicles/qolo_nominal.yaml"


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_a_second_controller_refuses_to_start_with_exit_3() -> None:
    assert EXIT_BUS_TAKEN == 3  # documented in docs/deploy.md
    group = unique_udp_group(31)
    port = 43000 + (os.getpid() + time.monotonic_ns()) % 20000
    why = udp_multicast_unusable(group, port)
    if why is not None:
        pytest.skip(f"udp_multicast unusable: {why}")
    other = can.Bus(interface="udp_multicast", channel=group, port=port)
    stop = threading.Event()
    heard: list[can.Message] = []

    def first_controller() -> None:  # its status frame every 20 ms; what else is on the bus
        while not stop.is_set():
            other.send(can.Message(arbitration_id=STATUS_FRAME_ID, is_extended_id=False,
                                   data=bytes([3, 0, 0, 0, 0, 0, 0, 0])))
            m = other.recv(0.02)
            while m is not None:
                if m.arbitration_id != STATUS_FRAME_ID:
                    heard.append(m)
                m = other.recv(0.0)

    t = threading.Thread(target=first_controller, daemon=True)
    t.start()
    try:
        out = subprocess.run(
            [sys.executable, "-m", "firmware_bridge", "--vehicle", VEHICLE, "--profile",
             PROFILE, "--adc", "inject", "--adc-address", f"127.0.0.1:{free_udp_port()}", "--interface",
             "udp_multicast", "--channel", group, "--can-option", f"port={port}",
             "--no-record"], capture_output=True, text=True, timeout=60, check=False)
    finally:
        stop.set()
        t.join(2)
        other.shutdown()
    assert out.returncode == EXIT_BUS_TAKEN, out.stderr[-2000:]
    line = [x for x in out.stderr.splitlines() if "another controller on the bus" in x]
    assert line and "id 0x7E0" in line[0] and "refusing to start" in line[0], out.stderr
    assert not heard, heard  # not a frame to the drives
