"""Test tiers: everything under tests/integration/ starts real processes or opens real sockets and is
marked `integration`; everything else is fast (no subprocess, no socket, no fixed sleep)."""
from __future__ import annotations

from pathlib import Path

import pytest

INTEGRATION_DIR = Path(__file__).parent / "integration"


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        if INTEGRATION_DIR in Path(str(item.fspath)).parents:
            item.add_marker(pytest.mark.integration)
