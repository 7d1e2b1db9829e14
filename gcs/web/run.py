"""`gcs web`: the web view of a running swarm (over Zenoh, logged in as `cli`) or of a finished run."""
from __future__ import annotations

import asyncio
import functools
import sys
from pathlib import Path

from gcs.bus.session import open_session, session_spec_for
from gcs.runtime import StopFlag
from gcs.scenario.model import Scenario
from gcs.supervisor import ChildSpec

from .access import WEB_TOKEN_ENV, Listen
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


def web_command(config: str, overrides: tuple[str, ...], listen: Listen) -> ChildSpec:
    """The web view of a swarm (pure); its token, if any, goes through the environment."""
    sets = tuple(x for o in overrides for x in ("--set", o))
    argv = (sys.executable, "-m", "gcs", "web", "--config", config, "--listen", listen.address) + sets
    return ChildSpec("web", "web", argv, env=((WEB_TOKEN_ENV, listen.token),) if listen.token else (), essential=False)


def foxglove_command(config: str, overrides: tuple[str, ...], listen: Listen) -> ChildSpec:
    """The live Foxglove server of a swarm (pure); the swarm flies on if it stops."""
    sets = tuple(x for o in overrides for x in ("--set", o))
    argv = (sys.executable, "-m", "gcs", "foxglove", "--config", config, "--listen", listen.address) + sets
    return ChildSpec("foxglove", "foxglove", argv, essential=False)
