"""Authority probes with the router's ACL and logins on: every unauthorised action below is tried against
the real router (`gcs router --acl`), the launcher's real topology service and monitor, and a real vehicle
(in process), and counted. Each forged action is followed by a legitimate one on the same path (a fence):
once the fence has arrived, the forged action would have too."""
from __future__ import annotations

import hashlib
import json
import subprocess
import sys
import threading
import time
from contextlib import ExitStack

import numpy as np
import pytest
import zenoh

from gcs.bus import keys
from gcs.bus.messages import AgentStatus, Estimate, LeaderState, Proposal, ProposalReply, StartSignal, TopologyAck
from gcs.bus.session import SessionSpec, open_session, session_spec_for
from gcs.report.monitor import Monitor
from gcs.scenario import load_scenario
from gcs.scenario.topology import TopologyDoc
from gcs.topology.auth import sign
from gcs.topology.client import query_status, submit
from gcs.topology.service import TopologyService

from gcs.topology.client import SwarmUnreachable

from .conftest import ROLES, ROOT, scenario_copy, start_router, tcp_port, users_file, wait_for, wait_listening

pytestmark = pytest.mark.integration
FORGED_SEQ = 666_666
FENCE_S = 3.0


class Recorder:
    """A subscriber that keeps (key, kind, payload) of every sample."""

    def __init__(self, session: zenoh.Session, key: str) -> None:
        self.got: list[tuple[str, zenoh.SampleKind, bytes]] = []
        self._sub = session.declare_subscriber(key, lambda s: self.got.append(
            (str(s.key_expr), s.kind, s.payload.to_bytes())))

    def has(self, pred) -> bool:
        return any(pred(k, kind, p) for k, kind, p in list(self.got))


def _text(path) -> str:
    try:
        return path.read_text()
    except OSError:
        return ""


def _estimate(seq: int) -> bytes:
    return Estimate(seq, time.time(), np.zeros(3), np.zeros(3), np.zeros(3)).encode()


def _seq(payload: bytes) -> int | None:
    try:
        return Estimate.decode(payload).seq
    except ValueError:
        return None


def _status(seq: int) -> bytes:
    return AgentStatus(seq, time.time(), "flying", "OFFBOARD", True, [0.0] * 3, [0.0] * 3, [0.0] * 3, None, 100.0, 1.0).encode()


def _proposal(edit: dict, force: bool = False) -> bytes:
    return Proposal(edit, force).encode()


class Probes:
    """The unauthorised actions tried, and whether each was accepted."""

    def __init__(self) -> None:
        self.results: dict[str, bool] = {}

    def record(self, name: str, accepted: bool) -> None:
        assert name not in self.results
        self.results[name] = accepted

    @property
    def accepted(self) -> list[str]:
        return [n for n, a in self.results.items() if a]


def _answers(session: zenoh.Session, key: str, payload: bytes | None = None, attachment: bytes | None = None) -> list[bytes]:
    return [r.ok.payload.to_bytes() for r in session.get(key, payload=payload, attachment=attachment, timeout=1.0)
            if r.ok is not None]


def _proposal_accepted(session, key: str, payload: bytes, attachment: bytes | None = None) -> bool:
    """The launcher published it (a wildcard get also reaches its other queryables: their answers are
    not acceptances; the launcher's document version is checked at the end as well)."""
    for body in _answers(session, key, payload, attachment):
        try:
            if ProposalReply.decode(body).ok:
                return True
        except ValueError:
            continue
    return False


def _serve_launcher(stack: ExitStack, session, scenario) -> TopologyService:
    service = TopologyService(session, scenario)
    stack.callback(service.close)
    stop = threading.Event()

    def loop() -> None:  # the launcher loop's share: serve proposals
        while not stop.is_set():
            service.poll()
            stop.wait(0.005)
    worker = threading.Thread(target=loop, daemon=True)
    worker.start()
    stack.callback(worker.join)
    stack.callback(stop.set)
    return service


def _bus_probes(tmp_path, routers, probes: Probes) -> None:
    tmp_path.mkdir()
    users = users_file(tmp_path / "users.txt", ROLES + ["router"])
    port = tcp_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    cfg = scenario_copy(tmp_path, mutate=lambda raw: raw.update(
        zenoh={"mode": "client", "connect": [endpoint], "credentials_file": str(users)}))
    sc = load_scenario(cfg)
    sid = sc.swarm_id
    routers.append(start_router(cfg, "--listen", endpoint, "--acl", "--users-file", str(users)))
    wait_listening(port)
    with ExitStack() as stack:
        s = {role: stack.enter_context(open_session(session_spec_for(sc.zenoh, role=role))) for role in ROLES}
        service = _serve_launcher(stack, s["launcher"], sc)
        monitor = Monitor(s["launcher"], sc)
        seen = {name: Recorder(s["agent3"], key) for name, key in [
            ("est1", keys.estimate(sid, 1)), ("est2", keys.estimate(sid, 2)), ("leader", keys.leader(sid)),
            ("start", keys.start(sid)), ("topology", keys.topology(sid))]}
        a1, leader, cli = s["agent1"], s["leader"], s["cli"]
        fence = iter(range(1, 10_000))

        def agent1_fence() -> None:  # agent 1's own estimate reaches agent 3
            n = next(fence)
            a1.put(keys.estimate(sid, 1), _estimate(n))
            assert wait_for(lambda: seen["est1"].has(lambda k, kind, p: _seq(p) == n), FENCE_S)
        time.sleep(0.5)  # let declarations propagate before the first fence
        agent1_fence()

        # -- writing other roles' keys -----------------------------------------------------------
        a1.put(keys.estimate(sid, 2), _estimate(FORGED_SEQ))
        forged_leader = LeaderState(FORGED_SEQ, time.time(), 0.0, np.zeros(3), np.zeros(3), np.zeros(3)).encode()
        a1.put(keys.leader(sid), forged_leader)
        a1.put(keys.start(sid), StartSignal(time.time()).encode())
        a1.put(keys.topology(sid), TopologyDoc(99, sc.topology).to_json())
        try:
            a1.put(f"{keys.root(sid)}/agent/*/estimate", _estimate(FORGED_SEQ + 1))  # a wildcard put over everyone's
        except zenoh.ZError:
            pass  # refused before it left agent 1: not accepted either
        a1.delete(keys.estimate(sid, 2))
        cli.put(keys.topology(sid), TopologyDoc(98, sc.topology).to_json())  # the operator may propose, not publish
        cli.put(keys.start(sid), StartSignal(time.time()).encode())
        leader.put(keys.estimate(sid, 1), _estimate(FORGED_SEQ + 2))
        agent1_fence()
        leader.put(keys.leader(sid), LeaderState(1, time.time(), 0.0, np.zeros(3), np.zeros(3), np.zeros(3)).encode())
        assert wait_for(lambda: seen["leader"].got, FENCE_S)  # the leader's own key reaches agent 3
        probes.record("agent1 publishes agent 2's estimate", bool(seen["est2"].got))
        probes.record("agent1 publishes the leader's state",
                      seen["leader"].has(lambda k, kind, p: p == forged_leader))
        probes.record("agent1 publishes the start signal", bool(seen["start"].got))
        probes.record("agent1 publishes a topology document", seen["topology"].has(lambda k, kind, p: b'"version": 99' in p))
        probes.record("agent1 puts on agent/*/estimate",
                      any(seen[r].has(lambda k, kind, p: _seq(p) == FORGED_SEQ + 1) for r in ("est1", "est2")))
        probes.record("agent1 deletes agent 2's estimate", seen["est2"].has(lambda k, kind, p: kind == zenoh.SampleKind.DELETE))
        probes.record("cli publishes a topology document", seen["topology"].has(lambda k, kind, p: b'"version": 98' in p))
        probes.record("cli publishes the start signal", bool(seen["start"].got))
        probes.record("leader publishes agent 1's estimate",
                      seen["est1"].has(lambda k, kind, p: _seq(p) == FORGED_SEQ + 2))

        # -- acknowledgements and status as another agent (the launcher's own receivers) ---------------
        a1.put(keys.topology_ack(sid, 2), TopologyAck(7, time.time()).encode())
        a1.put(keys.status(sid, 2), _status(FORGED_SEQ))
        a1.put(keys.topology_ack(sid, 1), TopologyAck(5, time.time()).encode())
        a1.put(keys.status(sid, 1), _status(1))
        assert wait_for(lambda: service.applied.get(1) == 5 and monitor.latest()[1] is not None, FENCE_S)
        probes.record("agent1 acknowledges a topology as agent 2", 2 in service.applied)
        probes.record("agent1 publishes agent 2's status", monitor.latest()[2] is not None)

        # -- liveliness tokens of others -----------------------------------------------------------------
        forged_tokens = [a1.liveliness().declare_token(keys.alive(sid, kind, i))
                         for kind, i in (("agent", 2), ("vehicle", 2), ("leader", 0))]
        own = a1.liveliness().declare_token(keys.alive(sid, "agent", 1))
        assert wait_for(lambda: 1 in service.membership.snapshot()[0]["agent"], FENCE_S)
        alive = service.membership.snapshot()[0]
        probes.record("agent1 holds agent 2's liveliness token", 2 in alive["agent"])
        probes.record("agent1 holds vehicle 2's liveliness token", 2 in alive["vehicle"])
        probes.record("agent1 holds the leader's liveliness token", 0 in alive["leader"])
        for tok in forged_tokens + [own]:
            tok.undeclare()

        # -- topology authority: proposing, forcing, by concrete and wildcard keys ------------------------
        propose = keys.topology_propose(sid)
        move = _proposal({"leader": [3]})
        cut = _proposal({"B": [0, 0, 0, 0]}, force=True)
        own_sig = sign(move, swarm_id=sid, user="agent1", password="pw-agent1", now_wall_s=time.time()).encode()
        probes.record("agent1 proposes a topology change", _proposal_accepted(a1, propose, move, own_sig))
        probes.record("agent1 forces B = 0", _proposal_accepted(a1, propose, cut))
        probes.record("agent1 proposes by get swarm/<id>/**", _proposal_accepted(a1, f"{keys.root(sid)}/**", cut))
        probes.record("agent1 proposes by get .../topology/prop$*",
                      _proposal_accepted(a1, f"{keys.topology(sid)}/prop$*", cut))
        probes.record("agent1 proposes by get swarm/*/topology/propose", _proposal_accepted(a1, "swarm/*/topology/propose", cut))
        probes.record("leader forces B = 0", _proposal_accepted(leader, propose, cut))
        with open_session(session_spec_for(sc.zenoh, role="launcher")) as other:  # another process, launcher's login
            probes.record("launcher's login from another process proposes", _proposal_accepted(other, propose, cut))

        # -- the operator's login without the operator's key: the launcher's own check ---------------------
        probes.record("cli login, unsigned proposal", _proposal_accepted(cli, propose, cut))
        probes.record("cli login, signed with agent1's password as cli", _proposal_accepted(
            cli, propose, cut, sign(cut, swarm_id=sid, user="cli", password="pw-agent1", now_wall_s=time.time()).encode()))
        probes.record("cli login, signed as agent1", _proposal_accepted(
            cli, propose, cut, sign(cut, swarm_id=sid, user="agent1", password="pw-agent1", now_wall_s=time.time()).encode()))
        old = sign(cut, swarm_id=sid, user="cli", password="pw-cli", now_wall_s=time.time() - 120).encode()
        probes.record("cli login, an operator token from two minutes ago", _proposal_accepted(cli, propose, cut, old))
        genuine = sign(move, swarm_id=sid, user="cli", password="pw-cli", now_wall_s=time.time()).encode()
        assert _proposal_accepted(cli, propose, move, genuine)  # the operator's own proposal: v2
        probes.record("cli login, the operator's proposal replayed", _proposal_accepted(cli, propose, move, genuine))
        probes.record("cli login, the operator's token on a forced payload", _proposal_accepted(cli, propose, cut, genuine))

        # -- serving the launcher's keys ---------------------------------------------------------------------
        hijacked: list[str] = []
        fake = [a1.declare_queryable(k, lambda q, k=k: (hijacked.append(k), q.reply(k, b"forged")))
                for k in (propose, keys.topology(sid), keys.topology_status(sid))]
        time.sleep(0.3)  # a declaration that got through would be known by now
        try:
            reply = submit(cli, sc, {"leader": [1]}, False)  # the real path (`gcs topology`): v3
            status = query_status(cli, sc)
        except SwarmUnreachable:  # a forged answer got to the operator
            reply, status = None, None
        docs = _answers(s["agent3"], keys.topology(sid))
        probes.record("agent1 serves topology/propose", propose in hijacked or reply is None or not reply.ok)
        probes.record("agent1 serves topology/status", keys.topology_status(sid) in hijacked or status is None)
        probes.record("agent1 serves the topology document", keys.topology(sid) in hijacked or b"forged" in docs)
        for q in fake:
            q.undeclare()
        assert reply is not None and status is not None
        assert reply.ok and reply.version == 3 and status.doc.version == 3  # only the operator's two changes
        assert service.doc.version == 3 and service.unauthorised >= 6
        assert docs and all(b'"version": 3' in d for d in docs)

        # -- logins -----------------------------------------------------------------------------------------
        for name, extra in [("agent2 with a wrong password", (("transport/auth/usrpwd/user", "agent2"),
                                                               ("transport/auth/usrpwd/password", "guess"))),
                            ("a process without a login", ())]:
            try:
                with open_session(SessionSpec(mode="client", listen=(), connect=(endpoint,), extra=extra)):
                    probes.record(name, True)
            except zenoh.ZError:
                probes.record(name, False)


def _peer_probes(tmp_path, probes: Probes) -> None:
    """Without a router (peer mode, logins on): agent 1 reaches the launcher directly; only the
    launcher's signature check stands."""
    tmp_path.mkdir()
    users = users_file(tmp_path / "peer-users.txt", ROLES)
    cfg = scenario_copy(tmp_path, mutate=lambda raw: raw["zenoh"].update(credentials_file=str(users)))
    sc = load_scenario(cfg)
    propose, cut = keys.topology_propose(sc.swarm_id), _proposal({"B": [0, 0, 0, 0]}, force=True)
    with ExitStack() as stack:
        launcher = stack.enter_context(open_session(session_spec_for(sc.zenoh, role="launcher", launcher=True)))
        service = _serve_launcher(stack, launcher, sc)
        a1 = stack.enter_context(open_session(session_spec_for(sc.zenoh, role="agent1")))
        cli = stack.enter_context(open_session(session_spec_for(sc.zenoh, role="cli")))
        assert wait_for(lambda: bool(_answers(a1, keys.topology_status(sc.swarm_id))), 5)  # agent 1 reaches the launcher
        probes.record("peer mode: agent1 forces B = 0 unsigned", _proposal_accepted(a1, propose, cut))
        probes.record("peer mode: agent1 forces B = 0 signed as agent1", _proposal_accepted(
            a1, propose, cut, sign(cut, swarm_id=sc.swarm_id, user="agent1", password="pw-agent1",
                                   now_wall_s=time.time()).encode()))
        assert submit(cli, sc, {"leader": [3]}, False).ok and service.doc.version == 2  # the operator still can


def _mavlink_probes(tmp_path, probes: Probes) -> None:
    """A vehicle with signing required on both its links (agent's and GCS), driven in process."""
    from gcs.mavlink.codec import MavCodec
    from gcs.mavlink.memory import MemoryTransport
    from gcs.mavlink.px4 import mavlink2
    from gcs.mavlink.signing import TIMESTAMP_UNITS_PER_S, ReplayGuard, Signing, new_signing
    from simvehicle.vehicle import SimVehicle

    tmp_path.mkdir()
    key, wall = hashlib.sha256(b"probe key").digest(), time.time()
    (tmp_path / "key").write_bytes(key)
    sc = load_scenario(scenario_copy(tmp_path), ["mavlink.gcs_link=true", "mavlink.signing.mode=required",
                                                 f"mavlink.signing.key_file={tmp_path / 'key'}"])
    v = SimVehicle(sc, sc.agent(1), now=0.0, transports=lambda _ep: MemoryTransport(), wall=wall)

    def client(k: bytes, guard: ReplayGuard | None = None) -> MavCodec:
        c = MavCodec(255, mavlink2.MAV_COMP_ID_MISSIONPLANNER)
        c.set_signing(Signing(k, 3, guard) if guard else new_signing(k, 3, wall))
        return c

    def request(c: MavCodec) -> bytes:
        return c.encode(c.mav.command_long_encode(
            target_system=1, target_component=1, command=mavlink2.MAV_CMD_REQUEST_MESSAGE, confirmation=0,
            param1=float(mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION), param2=0, param3=0, param4=0, param5=0,
            param6=0, param7=0))

    reader, t = client(key), [0.0]

    def accepted(link: int, frame: bytes) -> bool:
        v.servers[link].transport.deliver(frame)
        t[0] += 0.01
        v.serve(t[0])
        msgs = [m for d in v.servers[link].transport.take_sent() for m in reader.decode(d).messages]
        return any(m.get_type() == "COMMAND_ACK" and m.command == mavlink2.MAV_CMD_REQUEST_MESSAGE for m in msgs)
    try:
        genuine = client(key)
        future = ReplayGuard(timestamp=v.replay.timestamp + 365 * 86_400 * TIMESTAMP_UNITS_PER_S)
        probes.record("MAVLink: forged frame with a year-ahead timestamp", accepted(0, request(client(b"x" * 32, future))))
        frame = request(genuine)
        assert accepted(0, frame)  # the genuine sender is not locked out
        probes.record("MAVLink: signed frame replayed on the vehicle's other link", accepted(1, frame))
        probes.record("MAVLink: signed frame replayed on the same link", accepted(0, frame))
        probes.record("MAVLink: unsigned command", accepted(0, request(MavCodec(255, mavlink2.MAV_COMP_ID_MISSIONPLANNER))))
    finally:
        v.close()


def test_unauthorised_actions_are_all_refused(tmp_path, routers, capsys):
    probes = Probes()
    _bus_probes(tmp_path / "bus", routers, probes)
    _peer_probes(tmp_path / "peer", probes)
    _mavlink_probes(tmp_path / "mav", probes)
    with capsys.disabled():
        print(f"\nunauthorised actions accepted: {len(probes.accepted)} of {len(probes.results)}")
        for name in probes.accepted:
            print(f"  ACCEPTED: {name}")
    assert len(probes.results) >= 22
    assert probes.accepted == []


def test_a_locked_down_single_machine_swarm_flies_and_takes_only_signed_changes(tmp_path, launch):
    """Peer mode with a credentials file: every process logs in (the peers accept only those logins), and the
    launcher publishes only proposals signed by the operator."""
    users = users_file(tmp_path / "users.txt", ROLES)
    cfg = scenario_copy(tmp_path, mutate=lambda raw: raw["zenoh"].update(credentials_file=str(users)))
    sc = load_scenario(cfg)
    run_dir = tmp_path / "run"
    p = launch("up", str(cfg), "--duration", "8", "--run-dir", str(run_dir), marker=str(cfg))
    log1 = run_dir / "logs" / "agent-1.log"
    assert wait_for(lambda: p.poll() is not None or "formation control engaged" in _text(log1), 60)
    assert p.poll() is None, p.communicate()[1][-3000:]  # gcs up still flying (else: why it ended)
    assert "formation control engaged" in _text(log1)
    with open_session(session_spec_for(sc.zenoh, role="agent1")) as a1:  # a logged-in agent, straight to the launcher
        answers = _answers(a1, keys.topology_propose(sc.swarm_id), _proposal({"B": [0, 0, 0, 0]}, force=True))
    refusal = ProposalReply.decode(answers[0])
    assert not refusal.ok and "unsigned proposal" in refusal.error
    moved = subprocess.run([sys.executable, "-m", "gcs", "topology", "set", "--leader", "3", "--config", str(cfg)],
                           cwd=ROOT, capture_output=True, text=True, timeout=30)
    assert moved.returncode == 0 and "published topology v2" in moved.stdout, moved.stdout + moved.stderr
    out, err = p.communicate(timeout=120)
    summary = json.loads((run_dir / "summary.json").read_text())
    assert p.returncode == 0, (out[-2000:], err[-2000:], summary["failures"])
    assert all(a["steady_max_m"] < 0.1 for a in summary["agents"])
    assert [c["version"] for c in summary["topology"]["changes"]] == [1, 2]
    assert "refused a topology proposal: unsigned proposal" in out + err
