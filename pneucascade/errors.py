"""User-facing errors.

Every mistake a user can make (a bad config, a bad command line, an infeasible design) raises a
subclass of :class:`UserError`. The CLI prints its one-line message on stderr and exits with
code 2; it never shows a traceback for these.
"""

from __future__ import annotations


class UserError(Exception):
    """A mistake in the user's input. ``str(err)`` is the single line shown to the user."""

    exit_code = 2


class ConfigError(UserError):
    """A config value is unknown, missing, of the wrong type or not physical.

    Parameters
    ----------
    source:
        The config file (or ``--set``) the value came from.
    key:
        The dotted key, e.g. ``cylinder.bore_m``.
    message:
        What is allowed, e.g. ``must be > 0 m (got -0.032)``.
    """

    def __init__(self, source: str, key: str, message: str) -> None:
        self.source = source
        self.key = key
        self.message = message
        super().__init__(f"{source}: {key}: {message}")


class InfeasibleError(UserError):
    """A synthesis problem has no solution; the message says what to relax."""


class ToolMissingError(UserError):
    """An external tool (compiler, emulator) the command needs is not installed."""
