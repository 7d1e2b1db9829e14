"""How `gcs up --web` starts the web view, and what the view may write on a secured router."""
from gcs.bus import keys
from gcs.bus.security import acl_config
from gcs.supervisor import web_command
from gcs.web.access import WEB_TOKEN_ENV, parse_listen


def test_the_web_child_is_not_essential_and_its_token_stays_off_the_command_line():
    child = web_command("s.yaml", ("control.rate_hz=50",), parse_listen("127.0.0.1:8765"))
    assert child.name == "web" and not child.essential and child.env == ()
    assert child.argv[-7:] == ("web", "--config", "s.yaml", "--listen", "127.0.0.1:8765", "--set", "control.rate_hz=50")
    remote = parse_listen("0.0.0.0:9000")
    child = web_command("s.yaml", (), remote)
    assert child.env == ((WEB_TOKEN_ENV, remote.token),) and remote.token not in " ".join(child.argv)


def test_the_acl_lets_the_cli_login_send_swarm_commands_and_nothing_else():
    acl = acl_config("s1", 4)
    rules = {r["id"]: r for r in acl["rules"]}
    cli_rules = [name for p in acl["policies"] if any(s == "cli" for s in p["subjects"]) for name in p["rules"]]
    assert cli_rules == ["write-command"]
    assert rules["write-command"]["key_exprs"] == [keys.command("s1")] and rules["write-command"]["messages"] == ["put"]
