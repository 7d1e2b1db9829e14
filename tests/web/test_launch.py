"""How `gcs up --web` starts the web view, and what the view may write on a secured router."""
from gcs.bus import keys
from gcs.bus.acl import OPERATOR, acl_config, role_grants
from gcs.web.commands import web_command
from gcs.web.access import WEB_TOKEN_ENV, parse_listen


def test_the_web_child_is_not_essential_and_its_token_stays_off_the_command_line():
    child = web_command("s.yaml", ("control.rate_hz=50",), parse_listen("127.0.0.1:8765"))
    assert child.name == "web" and not child.essential and child.env == ()
    assert child.argv[-7:] == ("web", "--config", "s.yaml", "--listen", "127.0.0.1:8765", "--set", "control.rate_hz=50")
    remote = parse_listen("0.0.0.0:9000")
    child = web_command("s.yaml", (), remote)
    assert child.env == ((WEB_TOKEN_ENV, remote.token),) and remote.token not in " ".join(child.argv)


def test_the_acl_lets_the_cli_login_send_swarm_commands_and_nothing_else():
    grants = role_grants("s1", (1, 2, 3, 4))
    assert grants[OPERATOR].publishes == (keys.command("s1"),)
    assert all(keys.command("s1") in grants[f"agent{i}"].subscribes for i in (1, 2, 3, 4))
    acl = acl_config("s1", (1, 2, 3, 4))
    cli_puts = [r for r in acl["rules"] if r["id"] == f"{OPERATOR}-put"]
    assert cli_puts and cli_puts[0]["key_exprs"] == [keys.command("s1")] and cli_puts[0]["messages"] == ["put"]
