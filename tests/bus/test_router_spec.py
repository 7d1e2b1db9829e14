"""`gcs router` settings: its own login, the ACL's router subjects, and the combinations it refuses."""
from __future__ import annotations

from pathlib import Path

import pytest

from gcs.bus.router import RouterSpec, router_session_spec
from gcs.bus.security import SecurityError
from gcs.scenario import load_scenario

CONFIG = Path(__file__).resolve().parents[2] / "configs" / "square4.yaml"


@pytest.fixture
def users(tmp_path) -> Path:
    p = tmp_path / "users.txt"
    p.write_text("router-a:pa\nrouter-b:pb\nagent1:p1\ncli:pc\n")
    return p


def _settings(spec: RouterSpec, *overrides: str) -> dict:
    return dict(router_session_spec(load_scenario(CONFIG, list(overrides)), spec).extra)


def test_a_router_logs_in_as_its_name_and_trusts_the_router_users(users) -> None:
    s = _settings(RouterSpec(listen=("tcp/127.0.0.1:7447",), connect=("tls/localhost:7448",), acl=True,
                             users_file=str(users), name="router-b"))
    assert s["transport/auth/usrpwd/user"] == "router-b" and s["transport/auth/usrpwd/password"] == "pb"
    assert s["transport/auth/usrpwd/dictionary_file"] == str(users)
    routers = {x["id"]: x for x in s["access_control"]["subjects"]}["routers"]
    assert routers["usernames"] == ["router-a", "router-b"]


@pytest.mark.parametrize("spec, message", [
    (dict(connect=("tcp/127.0.0.1:7448",), acl=True, name="router-a"), "connect over tls/"),
    (dict(connect=("tls/localhost:7448",), name="router-c"), "no entry for this router \\('router-c'\\)"),
    (dict(name="gateway"), "expected 'router' or router-<name>"),
    (dict(mtls=True), "needs zenoh.tls_root_ca"),
    (dict(acl=True, users_file=None), "--acl needs --users-file"),
])
def test_refused_combinations_say_why(users, spec: dict, message: str) -> None:
    spec.setdefault("users_file", str(users))
    with pytest.raises(SecurityError, match=message):
        _settings(RouterSpec(listen=("tcp/127.0.0.1:7447",), **spec))


def test_mtls_requires_client_certificates_and_presents_its_own(users, tmp_path) -> None:
    for name in ("ca.pem", "r.pem", "r.key"):
        (tmp_path / name).write_text("-")
    s = _settings(RouterSpec(listen=("tls/localhost:7447",), users_file=str(users), name="router-a", mtls=True,
                             tls_cert=str(tmp_path / "r.pem"), tls_key=str(tmp_path / "r.key")),
                  f"zenoh.tls_root_ca={tmp_path / 'ca.pem'}")
    assert s["transport/link/tls/enable_mtls"] is True
    assert s["transport/link/tls/connect_certificate"] == s["transport/link/tls/listen_certificate"]
