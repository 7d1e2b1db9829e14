"""Proposal authentication: only a correctly signed, fresh, unreplayed token of an allowed user passes."""
from __future__ import annotations

import json

import pytest

from gcs.bus.messages import Proposal
from gcs.topology.auth import (MAX_SKEW_S, Authority, ProposalRefused, ProposalToken, ProposalVerifier, proposal_key,
                               sign)

SWARM = "sq"
CREDS = {"cli": "pw-cli", "agent1": "pw-a1", "launcher": "pw-l"}
NOW = 1.7e9
PAYLOAD = Proposal({"leader": [3]}, False).encode()


def _verifier(**kw) -> ProposalVerifier:
    return ProposalVerifier(SWARM, dict(CREDS), **kw)


def _token(payload: bytes = PAYLOAD, user: str = "cli", password: str | None = None, t: float = NOW, **kw) -> bytes:
    return sign(payload, swarm_id=kw.pop("swarm_id", SWARM), user=user, password=password or CREDS[user],
                now_wall_s=t, **kw).encode()


def test_a_signed_operator_proposal_is_accepted_and_names_its_signer() -> None:
    assert _verifier().verify(PAYLOAD, _token(), NOW + 1.0) == "cli"


def test_without_credentials_nothing_is_checked() -> None:
    v = ProposalVerifier(SWARM, None)
    assert not v.required
    assert v.verify(PAYLOAD, None, NOW) is None
    v.check_force(None)  # no logins set up: every local process is trusted


@pytest.mark.parametrize("case, token, reason", [
    ("missing", None, "unsigned proposal"),
    ("garbage", b"\xff\x00not json", "not JSON"),
    ("oversized", b"{" + b" " * 600 + b"}", "bytes"),
    ("wrong shape", json.dumps({"v": 1, "user": "cli"}).encode(), "expected"),
    ("unknown user", _token(user="cli").replace(b'"cli"', b'"mallory"'), "unknown user 'mallory'"),
    ("agent's own key", _token(user="agent1"), "agent1 may not change the topology"),
    ("agent signs as cli", _token(user="cli", password="pw-a1"), "signature does not match"),
    ("other swarm", _token(swarm_id="other"), "signature does not match"),
    ("tampered payload", _token(Proposal({"leader": [1]}, False).encode()), "signature does not match"),
    ("stale", _token(t=NOW - MAX_SKEW_S - 5), "from the launcher's clock"),
    ("future", _token(t=NOW + MAX_SKEW_S + 5), "from the launcher's clock"),
])
def test_refusals_name_their_reason(case: str, token: bytes | None, reason: str) -> None:
    with pytest.raises(ProposalRefused, match=reason):
        _verifier().verify(PAYLOAD, token, NOW)


def test_force_flipped_after_signing_is_refused() -> None:
    tok = _token()
    forced = Proposal({"leader": [3]}, True).encode()
    with pytest.raises(ProposalRefused, match="signature does not match"):
        _verifier().verify(forced, tok, NOW)


def test_a_replayed_token_is_refused_but_a_fresh_one_passes() -> None:
    v = _verifier()
    tok = _token()
    assert v.verify(PAYLOAD, tok, NOW) == "cli"
    with pytest.raises(ProposalRefused, match="replayed"):
        v.verify(PAYLOAD, tok, NOW + 2.0)
    assert v.verify(PAYLOAD, _token(t=NOW + 2.0), NOW + 2.0) == "cli"


def test_a_forged_token_never_enters_the_replay_memory() -> None:
    v = _verifier()
    good = ProposalToken.decode(_token(nonce="ab" * 16))
    forged = ProposalToken(good.user, good.t_ms, good.nonce, "0" * 64).encode()
    with pytest.raises(ProposalRefused, match="signature"):
        v.verify(PAYLOAD, forged, NOW)
    assert v.verify(PAYLOAD, good.encode(), NOW) == "cli"  # the genuine holder of that nonce still gets through


def test_nonces_are_forgotten_once_out_of_the_window() -> None:
    v = _verifier()
    for k in range(5):
        v.verify(PAYLOAD, _token(t=NOW + k), NOW + k)
    v.verify(PAYLOAD, _token(t=NOW + 100), NOW + 100)
    assert len(v._seen) == 1


def test_force_needs_its_own_authority() -> None:
    v = _verifier(authority=Authority(proposers=frozenset({"cli", "launcher"}), forcers=frozenset({"cli"})))
    assert v.verify(PAYLOAD, _token(user="launcher"), NOW) == "launcher"
    with pytest.raises(ProposalRefused, match="launcher may not force"):
        v.check_force("launcher")
    v.check_force("cli")


def test_the_key_is_derived_not_the_password() -> None:
    assert proposal_key("pw-cli") != b"pw-cli" and len(proposal_key("pw-cli")) == 32
    assert proposal_key("pw-cli") != proposal_key("pw-a1")
