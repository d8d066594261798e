"""The one error type a user sees: a one-line message, exit status 2, no traceback.

:class:`UserError` is raised for bad command-line options, unreadable or invalid
files and configurations that cannot run; :class:`ConfigError` is the subclass for a
configuration field (its message starts with the field's path, ``mpc.period: ...``).
Anything else that escapes a command is a bug and keeps its traceback.
"""


class UserError(Exception):
    """A user's mistake, described in one line."""


class ConfigError(UserError, ValueError):
    """A bad configuration field: the message names the field."""
