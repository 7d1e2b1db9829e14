"""The command lines of the live views as children of `gcs up` (pure, and light: no web server is imported to
build them)."""
from __future__ import annotations

import sys

from gcs.supervisor import ChildSpec

from .access import WEB_TOKEN_ENV, Listen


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
