"""The one base of every error a Swarmlink user can act on, with the exit code a command returns for it.

`InputError` (exit 2): what the user gave cannot be used (a scenario key, a connection string, a key file,
a topology edit); the message names the file, the key and what was expected. `SwarmlinkError` (exit 1):
a run that started and failed (no vehicle answered, the swarm is unreachable).
"""
from __future__ import annotations

EXIT_FAILED = 1
EXIT_BAD_INPUT = 2


class SwarmlinkError(Exception):
    """A failure with a message that says what to check."""

    exit_code = EXIT_FAILED


class InputError(SwarmlinkError, ValueError):
    """Input that cannot be used; nothing was started."""

    exit_code = EXIT_BAD_INPUT
