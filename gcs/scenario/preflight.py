"""The one pre-flight check of every process that flies a scenario (`gcs up`, `gcs agent`, `gcs leader`,
`simvehicle`): the file loads, the swarm fits the MAVLink ids and ports, the agent exists, and the keys
and credentials it names can be read. Each failure is an InputError that names what to fix."""
from __future__ import annotations

from typing import Iterable

from gcs.mavlink.signing import load_key

from .credentials import CredentialsError, password_of
from .loader import check_flyable, load_scenario
from .model import Scenario, ScenarioError


def preflight(config: str, overrides: Iterable[str] = (), *, agent_id: int | None = None, flies: bool = True,
              zenoh_roles: Iterable[str] = (), every_role: bool = False) -> Scenario:
    """The scenario, checked; `zenoh_roles` (or, with every_role, the whole swarm's) must have credentials."""
    scenario = load_scenario(config, overrides)
    if every_role:
        zenoh_roles = ("launcher", "leader", "cli", *(f"agent{i}" for i in scenario.ids),
                       *(("relay",) if scenario.links.mavlink_active else ()))
    if flies:
        check_flyable(scenario)
    if agent_id is not None:
        scenario.agent(agent_id)
    if flies and scenario.mavlink.signing.enabled:
        try:
            load_key(scenario.mavlink.signing)
        except ScenarioError:
            raise
        except ValueError as exc:
            raise ScenarioError(f"{config}: mavlink.signing: {exc}") from exc
    for role in zenoh_roles:
        try:
            password_of(scenario.zenoh.credentials_file, role)
        except CredentialsError as exc:
            raise ScenarioError(f"{config}: zenoh.credentials_file: {exc}") from exc
    return scenario
