"""The repository's root conftest: loaded for every pytest run here, whatever paths
it is given (``tests/``, ``scenarios/`` or one file), so ``--wallclock`` always
exists. The hypothesis profiles and the VM lane's hooks are in ``tests/conftest.py``."""

from __future__ import annotations

import pytest


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption(
        "--wallclock", choices=("all", "only", "none", "realtime", "rest"), default="all",
        help="which tests to run by their @pytest.mark.wallclock mark: all (default), "
             "only the marked ones, or none of them; 'realtime' and 'rest' split the "
             "marked ones: those marked wallclock(realtime=False) (they start no "
             "SCHED_FIFO process) are 'rest', the others 'realtime'. scripts/test runs "
             "'none' in parallel (pytest-xdist), then 'realtime' and 'rest' one test at "
             "a time, so that nothing judged against the wall clock shares the cores "
             "with other tests")


def _side(item: pytest.Item) -> str:
    """'none' (not marked wallclock), 'rest' (marked realtime=False) or 'realtime'."""
    mark = item.get_closest_marker("wallclock")
    if mark is None:
        return "none"
    return "realtime" if mark.kwargs.get("realtime", True) else "rest"


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """``--wallclock only|none|realtime|rest``: deselect the tests on the other side."""
    mode = config.getoption("--wallclock")
    if mode == "all":
        return
    keep, drop = [], []
    for item in items:
        side = _side(item)
        selected = side != "none" if mode == "only" else side == mode
        (keep if selected else drop).append(item)
    if drop:
        config.hook.pytest_deselected(items=drop)
        items[:] = keep
