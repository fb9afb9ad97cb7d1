"""The Ray executor (``qolo-hil[cluster]``; CI installs it in its own step and runs
``-m ray``): a 20-scenario campaign on a local Ray instance gives the same verdicts and
golden hashes as the local executor; Ctrl-C of a Ray campaign leaves a report of what
finished, marked not OK. One local instance (2 CPUs) for the whole session."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from pathlib import Path

import pytest

ray = pytest.importorskip("ray")

from hil.campaign.fuzz import make_spec
from hil.campaign.fuzz_campaign import write_campaign
from hil.run.executor_ray import RayExecutor, scenario_files
from hil.run.executors import InlineExecutor, Task
from hil.run.runner import RunOptions
from tests.support.processes import started

pytestmark = pytest.mark.ray

REPO = Path(__file__).resolve().parents[3]
DOCTORED = REPO / "scenarios" / "negative" / "vehicles" / "qolo_standstill_2mps.yaml"
FAST = RunOptions(trace=False, can_log_suffix=None)
RAY_CPUS = 2


@pytest.fixture(scope="session")
def ray_instance() -> Iterator[str]:
    """One local Ray instance for the session; yields its GCS address (HOST:PORT)."""
    ctx = ray.init(num_cpus=RAY_CPUS, object_store_memory=100 * 1024 * 1024,
                   include_dashboard=False, log_to_driver=False)
    try:
        yield ctx.address_info["gcs_address"]
    finally:
        ray.shutdown()


def _campaign(tmp: Path, n: int, duration: str) -> list[Task]:
    # a doctored vehicle file given as a path (it must travel with the tasks), judged
    # against the shipped one: some scenarios fail, and with every fault kind
    spec, veh = make_spec(str(DOCTORED), n, 17, duration, "all", "all")
    paths = write_campaign(spec, veh, tmp, checks_vehicle="qolo")
    return [Task(i, p, tmp / "runs" / p.stem) for i, p in enumerate(paths)]


def test_scenario_files_travel_with_the_task(tmp_path: Path) -> None:
    [task] = _campaign(tmp_path, 1, "2..3")
    files = scenario_files(task.path)
    assert task.path.resolve() in files and DOCTORED.resolve() in files
    assert (DOCTORED.parent / "qolo_nominal.yaml").resolve() in files  # its nominal profile
    assert not any("firmware_bridge" in f.parts for f in files)  # shipped: not shipped again


def test_ray_campaign_matches_the_local_executor(ray_instance: str, tmp_path: Path) -> None:
    tasks = _campaign(tmp_path / "c", 20, "2..4")
    local = InlineExecutor().run(tasks, FAST)
    moved = [Task(t.index, t.path, tmp_path / "ray" / t.path.stem) for t in tasks]
    with RayExecutor() as ex:  # the session's instance (already initialised)
        remote = ex.run(moved, FAST)
    assert not local.interrupted and not remote.interrupted
    assert [r.name for r in remote.results] == [r.name for r in local.results]
    assert len(remote.results) == 20

    def key(r):  # verdicts, every check's verdict, and the golden stream's digest
        return (r.verdict, [(c.name, c.verdict) for c in r.checks], r.metrics["command_sha256"])

    assert [key(r) for r in remote.results] == [key(r) for r in local.results]
    assert {r.verdict for r in local.results} >= {"pass", "fail"}  # both kinds compared
    for r, t in zip(remote.results, moved, strict=True):
        assert r.file == str(t.path) and Path(r.outputs["signals"]) == t.out_dir / "signals.csv"
        assert (t.out_dir / "signals.csv").stat().st_size > 0
    assert ray.is_initialized()  # not shut down: it is the session's


def test_ctrl_c_of_a_ray_campaign_reports_what_finished(ray_instance: str,
                                                        tmp_path: Path) -> None:
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "hil.cli.main", "fuzz", "--vehicle", "qolo", "--n", "20",
           "--seed", "4", "--duration-s", "6..8", "--faults", "none", "--no-shrink",
           "--executor", "ray", "--address", ray_instance, "--out", str(out)]
    with started(cmd, signal.SIGKILL, cwd=REPO, stderr=subprocess.PIPE, text=True,
                 stdout=subprocess.DEVNULL, env={**os.environ, "PYTHONUNBUFFERED": "1"}
                 ) as proc:
        assert proc.stderr is not None
        seen = 0
        deadline = time.monotonic() + 600  # generous sanity bound
        while seen < 3 and time.monotonic() < deadline:
            line = proc.stderr.readline()
            if not line:
                break
            seen += "/20 fuzz_" in line
        assert seen == 3, "no progress from the campaign"
        proc.send_signal(signal.SIGINT)
        rest = proc.stderr.read()
        assert proc.wait(timeout=300) == 130, rest
    assert "interrupted after" in rest and "Traceback" not in rest
    rep = json.loads((out / "report.json").read_text())
    done = rep["scenarios"]
    assert 3 <= len(done) < 20
    assert rep["summary"]["ok"] is False and rep["summary"]["interrupted"] is True
    assert rep["meta"]["interrupted"] is True and rep["summary"]["planned"] == 20
    for s in done:  # each finished run's outputs came back from the cluster
        assert Path(s["outputs"]["signals"]).is_file()
    junit = ET.parse(out / "junit.xml").getroot()
    names = [c.get("name") for c in junit.iter("testcase")]
    assert "(interrupted)" in names and len(names) == len(done) + 1
    assert int(junit.get("errors", "0")) >= 1
