"""The Zenoh credentials file a scenario names (`zenoh.credentials_file`): `user:password` lines, the
format of Zenoh's own `dictionary_file`. Each process logs in as its role (`agent<i>`, `leader`,
`launcher`, `cli`, `router`)."""
from __future__ import annotations

from pathlib import Path

from gcs.errors import InputError


class CredentialsError(InputError):
    pass


def read_credentials(path: str) -> dict[str, str]:
    try:
        lines = Path(path).expanduser().read_text().splitlines()
    except OSError as exc:
        raise CredentialsError(f"zenoh credentials file {path}: {exc.strerror}") from exc
    out = {}
    for n, line in enumerate(lines, 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        user, sep, password = line.partition(":")
        if not sep or not user or not password:
            raise CredentialsError(f"zenoh credentials file {path}, line {n}: expected user:password")
        out[user] = password
    return out


def password_of(path: str | None, user: str) -> str | None:
    """The password of `user` (None without a credentials file); CredentialsError if it has no entry."""
    if path is None:
        return None
    creds = read_credentials(path)
    if user not in creds:
        raise CredentialsError(f"zenoh credentials file {path} has no entry for user {user!r}")
    return creds[user]
