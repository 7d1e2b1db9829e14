"""Swarms across machines on Zenoh's own routers: split agents, access control, TLS (on loopback)."""
from __future__ import annotations

import json
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from gcs.bus import keys
from gcs.bus.session import SessionSpec, open_session
from gcs.scenario import load_scenario

from .conftest import ROOT, free_port_block, processes_mentioning, scenario_copy, wait_for

pytestmark = pytest.mark.integration


def _tcp_port() -> int:
    return free_port_block(1, socket.SOCK_STREAM)


def _router(cfg: Path, *args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "gcs", "router", "--config", str(cfg), *args], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _wait_listening(port: int, timeout: float = 10.0) -> None:
    def up() -> bool:
        with socket.socket() as s:
            return s.connect_ex(("127.0.0.1", port)) == 0
    assert wait_for(up, timeout), f"router not listening on {port}"


@pytest.fixture
def routers():
    procs: list[subprocess.Popen] = []
    yield procs
    for p in procs:
        p.terminate()
        try:
            p.wait(5)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def test_agents_split_across_two_meshed_routers_still_fly(tmp_path, launch, routers):
    r1, r2 = _tcp_port(), _tcp_port()
    e1, e2 = f"tcp/127.0.0.1:{r1}", f"tcp/127.0.0.1:{r2}"

    def split(raw):
        raw["zenoh"] = {"mode": "client", "connect": [e1]}  # launcher and leader
        for a in raw["agents"]:
            a["zenoh_connect"] = [e1] if a["id"] <= 2 else [e2]
    cfg = scenario_copy(tmp_path, mutate=split)
    routers.append(_router(cfg, "--listen", e1))
    _wait_listening(r1)
    routers.append(_router(cfg, "--listen", e2, "--connect", e1))
    _wait_listening(r2)
    run_dir = tmp_path / "run"
    p = launch("up", str(cfg), "--duration", "8", "--run-dir", str(run_dir), marker=str(cfg))
    out, err = p.communicate(timeout=120)
    summary = json.loads((run_dir / "summary.json").read_text())
    assert p.returncode == 0, (out[-2000:], err[-2000:], summary["failures"])
    assert all(a["steady_max_m"] < 0.1 for a in summary["agents"])
    assert processes_mentioning(f"--id 3 --run-dir {run_dir}") == []


def _client(port: int, user: str, password: str, scheme: str = "tcp", extra=()) -> SessionSpec:
    return SessionSpec(mode="client", listen=(), connect=(f"{scheme}/127.0.0.1:{port}",),
                       extra=(("transport/auth/usrpwd/user", user), ("transport/auth/usrpwd/password", password)) + tuple(extra))


def test_acl_drops_an_agent_publishing_another_agents_key(tmp_path, routers):
    cfg = scenario_copy(tmp_path)
    sid = load_scenario(cfg).swarm_id
    users = tmp_path / "users.txt"
    users.write_text("launcher:pw-l\nagent1:pw-1\nagent2:pw-2\nleader:pw-0\n")
    port = _tcp_port()
    routers.append(_router(cfg, "--listen", f"tcp/127.0.0.1:{port}", "--acl", "--users-file", str(users)))
    _wait_listening(port)
    got: list[str] = []
    with open_session(_client(port, "launcher", "pw-l")) as watcher, open_session(_client(port, "agent1", "pw-1")) as a1:
        sub = watcher.declare_subscriber(f"{keys.root(sid)}/**", lambda s: got.append(str(s.key_expr)))
        time.sleep(0.5)
        for _ in range(5):
            a1.put(keys.estimate(sid, 1), b"{}")  # its own key
            a1.put(keys.estimate(sid, 2), b"{}")  # spoofing agent 2
            a1.put(keys.leader(sid), b"{}")  # spoofing the leader
            time.sleep(0.05)
        assert wait_for(lambda: got.count(keys.estimate(sid, 1)) == 5, 3)
        time.sleep(0.3)
        sub.undeclare()
    assert keys.estimate(sid, 2) not in got and keys.leader(sid) not in got
    with pytest.raises(Exception):  # a wrong password does not get in
        with open_session(_client(port, "agent2", "wrong")):
            pass


def _make_certs(d: Path) -> tuple[Path, Path, Path]:
    ca_key, ca, key, csr, cert = d / "ca.key", d / "ca.pem", d / "router.key", d / "router.csr", d / "router.pem"
    run = lambda *a: subprocess.run(a, check=True, capture_output=True)  # noqa: E731
    run("openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", str(ca_key), "-out", str(ca),
        "-days", "1", "-subj", "/CN=swarmlink-test-ca")
    run("openssl", "req", "-newkey", "rsa:2048", "-nodes", "-keyout", str(key), "-out", str(csr), "-subj", "/CN=localhost")
    ext = d / "san.ext"
    ext.write_text("subjectAltName=DNS:localhost,IP:127.0.0.1\n")
    run("openssl", "x509", "-req", "-in", str(csr), "-CA", str(ca), "-CAkey", str(ca_key), "-CAcreateserial",
        "-out", str(cert), "-days", "1", "-extfile", str(ext))
    return ca, cert, key


def test_tls_router_carries_data_only_for_clients_that_trust_its_ca(tmp_path, routers):
    ca, cert, key = _make_certs(tmp_path)
    raw = yaml.safe_load((ROOT / "configs/square4.yaml").read_text())
    raw["zenoh"] = {"tls_root_ca": str(ca), "mode": "client", "connect": ["tls/127.0.0.1:1"]}
    cfg = tmp_path / "tls.yaml"
    cfg.write_text(yaml.safe_dump(raw))
    port = _tcp_port()
    routers.append(_router(cfg, "--listen", f"tls/127.0.0.1:{port}", "--tls-cert", str(cert), "--tls-key", str(key)))
    _wait_listening(port)
    trust = (("transport/link/tls/root_ca_certificate", str(ca)),)
    spec = SessionSpec(mode="client", listen=(), connect=(f"tls/127.0.0.1:{port}",), extra=trust)
    got: list[bytes] = []
    with open_session(spec) as a, open_session(spec) as b:
        sub = b.declare_subscriber("tls/test", lambda s: got.append(s.payload.to_bytes()))
        time.sleep(0.3)
        for k in range(5):
            a.put("tls/test", str(k).encode())
        assert wait_for(lambda: len(got) == 5, 3)
        sub.undeclare()
    with pytest.raises(Exception):  # without the CA the router's certificate is not trusted
        with open_session(SessionSpec(mode="client", listen=(), connect=(f"tls/127.0.0.1:{port}",))):
            pass
