"""Where the web view listens and who may edit through it."""
import pytest

from gcs.web.access import ListenError, parse_listen


def test_loopback_is_open_and_needs_no_token():
    for text in ("127.0.0.1:8765", "localhost:1", "[::1]:9000"):
        listen = parse_listen(text)
        assert not listen.needs_token and listen.token is None and listen.allows_edit(None)
    assert parse_listen("[::1]:9000").address == "[::1]:9000"
    assert parse_listen("127.0.0.1:8765").url() == "http://127.0.0.1:8765/"


def test_any_other_address_makes_a_token_and_edits_need_it():
    listen = parse_listen("0.0.0.0:8765")
    assert listen.needs_token and len(listen.token) >= 20
    assert not listen.allows_edit(None) and not listen.allows_edit("guess") and listen.allows_edit(listen.token)
    assert listen.url().endswith(f":8765/?token={listen.token}")
    assert parse_listen("127.0.0.2:8765", token="given").token == "given"  # the launcher hands its child one
    assert parse_listen("10.0.0.5:80").token != parse_listen("10.0.0.5:80").token


@pytest.mark.parametrize("text, message", [
    ("8765", "expected HOST:PORT"), ("127.0.0.1:http", "not a number"), ("127.0.0.1:0", "out of range"),
    ("example.com:80", "not an IP address"),
])
def test_bad_listen_addresses_are_refused(text, message):
    with pytest.raises(ListenError, match=message):
        parse_listen(text)
