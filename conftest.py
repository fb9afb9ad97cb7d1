"""The repository's root conftest: loaded for every pytest run here, whatever paths
it is given (``tests/``, ``scenarios/`` or one file), so ``--wallclock`` always
exists. The hypothesis profiles and the VM lane's hooks are in ``tests/conftest.py``."""

from __future__ import annotations

import pytest


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption(
        "--wallclock", choices=("all", "only", "none"), default="all",
        help="which tests to run by their @pytest.mark.wallclock mark: all (default), "
             "only the marked ones, or none of them. scripts/test runs 'none' in parallel "
             "(pytest-xdist), then 'only' alone, so that nothing judged against the wall "
             "clock shares the cores with other tests")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """``--wallclock only|none``: deselect the tests on the other side of the mark."""
    mode = config.getoption("--wallclock")
    if mode == "all":
        return
    keep, drop = [], []
    for item in items:
        marked = item.get_closest_marker("wallclock") is not None
        (keep if marked == (mode == "only") else drop).append(item)
    if drop:
        config.hook.pytest_deselected(items=drop)
        items[:] = keep
