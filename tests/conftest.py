"""Test tiers: everything under tests/integration/, and every test marked `integration`, starts real processes
or opens real sockets; everything else is the fast tier (`pytest -m "not integration"`): no subprocess (a fast
test that starts one fails, see `_popen_refused_in_a_fast_test`), no socket beyond loopback UDP in-process, no
fixed sleep."""
from __future__ import annotations

import logging
import subprocess
from pathlib import Path

import pytest

from gcs.runtime import WARNINGS, settle_heap

INTEGRATION_DIR = Path(__file__).parent / "integration"


FAST_TIER = "not integration"  # the fast tier's mark expression


def pytest_ignore_collect(collection_path: Path, config: pytest.Config) -> bool | None:
    """The fast tier does not import tests/integration/ only to deselect it: every test there is marked
    integration (below). Any other mark expression, or none, collects it."""
    if " ".join(config.getoption("markexpr", "").split()) == FAST_TIER and (
            collection_path == INTEGRATION_DIR or INTEGRATION_DIR in collection_path.parents):
        return True
    return None


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        if INTEGRATION_DIR in Path(str(item.fspath)).parents:
            item.add_marker(pytest.mark.integration)


class ProcessInFastTier(AssertionError):
    pass


_RUNNING_FAST_TEST: list[str | None] = [None]  # the node id of the fast test this process runs now, if any
_REAL_POPEN_INIT = subprocess.Popen.__init__


def _popen_refused_in_a_fast_test(self: subprocess.Popen, *args: object, **kwargs: object) -> None:
    """A fast test that starts a process fails: mark it `integration` or make it in-process. (Installed once for
    the session, not per test: a fixture on each of ~2700 tests cost more than the check.)"""
    if _RUNNING_FAST_TEST[0] is not None:
        raise ProcessInFastTier(f"{_RUNNING_FAST_TEST[0]} starts a process but is not marked integration: {args[:1]}")
    _REAL_POPEN_INIT(self, *args, **kwargs)


def pytest_configure(config: pytest.Config) -> None:
    subprocess.Popen.__init__ = _popen_refused_in_a_fast_test  # type: ignore[method-assign]


def pytest_unconfigure(config: pytest.Config) -> None:
    subprocess.Popen.__init__ = _REAL_POPEN_INIT  # type: ignore[method-assign]


def pytest_collection_finish(session: pytest.Session) -> None:
    """What collection built (modules, test items) lives to the end: out of the garbage collector's scans, as a
    flight's startup objects are."""
    settle_heap()


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item: pytest.Item, nextitem: pytest.Item | None):
    """Around each test (setup, call and teardown): the process guard above knows which test runs; afterwards the
    process's warning rate limit is back at zero and off the root logger's handlers (a test that runs a command
    in-process installs it, `setup_logging`): no test sees the warnings of the tests before it counted, whatever
    the order the tests run in."""
    _RUNNING_FAST_TEST[0] = None if item.get_closest_marker("integration") is not None else item.nodeid
    try:
        yield
    finally:
        _RUNNING_FAST_TEST[0] = None
        WARNINGS.clear()
        for handler in logging.getLogger().handlers:
            handler.removeFilter(WARNINGS)
