"""Test tiers: everything under tests/integration/, and every test marked `integration`, starts real processes
or opens real sockets; everything else is the fast tier (`pytest -m "not integration"`): no subprocess (a fast
test that starts one fails, see `_no_process_in_the_fast_tier`), no socket beyond loopback UDP in-process, no
fixed sleep."""
from __future__ import annotations

import logging
import subprocess
from pathlib import Path

import pytest

from gcs.runtime import WARNINGS

INTEGRATION_DIR = Path(__file__).parent / "integration"


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        if INTEGRATION_DIR in Path(str(item.fspath)).parents:
            item.add_marker(pytest.mark.integration)


class ProcessInFastTier(AssertionError):
    pass


@pytest.fixture(autouse=True)
def _no_process_in_the_fast_tier(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> None:
    """A fast test that starts a process fails: mark it `integration` or make it in-process."""
    if request.node.get_closest_marker("integration") is not None:
        return

    def refuse(*args: object, **kwargs: object) -> None:
        raise ProcessInFastTier(f"{request.node.nodeid} starts a process but is not marked integration: {args[:1]}")

    monkeypatch.setattr(subprocess.Popen, "__init__", refuse)


@pytest.fixture(autouse=True)
def _warnings_counted_per_test():
    """Every test starts with the process's warning rate limit at zero and off the root logger's handlers (a test
    that runs a command in-process installs it, `setup_logging`): no test sees the warnings of the tests before it
    counted, whatever the order the tests run in."""
    yield
    WARNINGS.clear()
    for handler in logging.getLogger().handlers:
        handler.removeFilter(WARNINGS)

