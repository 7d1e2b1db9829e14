"""`gcs web`: the web view of a running swarm (over Zenoh, logged in as `cli`) or of a finished run."""
from __future__ import annotations

import asyncio
import functools
from pathlib import Path

from gcs.bus.session import open_session, session_spec_for
from gcs.runtime import StopFlag
from gcs.scenario.model import Scenario

from .access import Listen
from .live import LiveSource
from .replay import ReplaySource
from .server import lower_priority, serve

announce = functools.partial(print, flush=True)


def run_web_live(scenario: Scenario, listen: Listen, stop: StopFlag, zenoh_mode: str | None = None,
                 zenoh_connect: tuple[str, ...] = ()) -> int:
    lower_priority()
    spec = session_spec_for(scenario.zenoh, role="cli", mode=zenoh_mode, connect=zenoh_connect)
    with open_session(spec) as session:
        source = LiveSource(session, scenario)
        try:
            asyncio.run(serve(source, listen, stop, announce))
        finally:
            source.close()
    return 0


def run_web_replay(run_dir: Path, listen: Listen, stop: StopFlag) -> int:
    source = ReplaySource(run_dir)
    asyncio.run(serve(source, listen, stop, announce))
    return 0

