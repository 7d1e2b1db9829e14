"""Each process's Zenoh security settings, from the scenario: logins, peer dictionaries, per-role
client certificates; and sender ids read from keys only."""
from __future__ import annotations

from pathlib import Path

import pytest

from gcs.bus import keys
from gcs.bus.session import session_spec_for
from gcs.scenario import ScenarioError, load_scenario

CONFIG = Path(__file__).resolve().parents[2] / "configs" / "square4.yaml"


def _zenoh(*overrides: str):
    return load_scenario(CONFIG, list(overrides)).zenoh


def test_without_credentials_nothing_is_set() -> None:
    assert session_spec_for(_zenoh(), role="agent1").extra == ()


def test_peers_log_in_and_accept_only_the_file_s_logins(tmp_path) -> None:
    creds = tmp_path / "creds.txt"
    creds.write_text("agent1:p1\nlauncher:pl\n")
    peer = dict(session_spec_for(_zenoh(f"zenoh.credentials_file={creds}"), role="agent1").extra)
    assert peer["transport/auth/usrpwd/user"] == "agent1" and peer["transport/auth/usrpwd/password"] == "p1"
    assert peer["transport/auth/usrpwd/dictionary_file"] == str(creds)  # else Zenoh refuses every link in
    client = dict(session_spec_for(_zenoh(f"zenoh.credentials_file={creds}", "zenoh.mode=client",
                                          "zenoh.connect=[tcp/127.0.0.1:7447]"), role="launcher").extra)
    assert "transport/auth/usrpwd/dictionary_file" not in client  # a client accepts no links


def test_each_role_presents_its_own_certificate(tmp_path) -> None:
    for name in ("ca.pem", "agent2.pem", "agent2.key"):
        (tmp_path / name).write_text("-")
    z = _zenoh(f"zenoh.tls_root_ca={tmp_path / 'ca.pem'}", f"zenoh.tls_cert={tmp_path / '{role}.pem'}",
               f"zenoh.tls_key={tmp_path / '{role}.key'}")
    s = dict(session_spec_for(z, role="agent2").extra)
    assert s["transport/link/tls/connect_certificate"] == str(tmp_path / "agent2.pem")
    assert s["transport/link/tls/enable_mtls"] is True  # Zenoh sends no client certificate without it
    with pytest.raises(ValueError, match="TLS client certificate .*agent3.pem does not exist"):
        session_spec_for(z, role="agent3")


@pytest.mark.parametrize("overrides, message", [
    (["zenoh.tls_cert=c.pem"], "needs both tls_cert and tls_key"),
    (["zenoh.tls_cert=c.pem", "zenoh.tls_key=c.key"], "needs tls_root_ca"),
])
def test_client_certificate_keys_are_checked(overrides, message) -> None:
    with pytest.raises(ScenarioError, match=message):
        _zenoh(*overrides)


@pytest.mark.parametrize("key, sender", [
    ("swarm/sq/agent/2/topology_ack", 2),
    ("swarm/agent/agent/3/topology_ack", 3),  # a swarm named "agent" cannot shift the id
    ("swarm/sq/agent/*/topology_ack", None),  # a wildcard names nobody
    ("swarm/sq/agent/²/topology_ack", None),  # a Unicode digit is not an id
    ("swarm/sq/leader/state", None),
])
def test_the_sender_comes_from_the_key(key, sender) -> None:
    assert keys.agent_of(key) == sender


def test_liveliness_ids_come_from_the_key() -> None:
    assert keys.parse_alive("swarm/sq/alive/vehicle/4") == ("vehicle", 4)
    assert keys.parse_alive("swarm/sq/alive/agent/*") is None and keys.parse_alive("swarm/sq/alive/agent/²") is None
