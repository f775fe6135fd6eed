"""Exceptions that carry a message meant for the user (no traceback needed)."""


class TravmapError(Exception):
    """A user-facing error: bad input, a missing file, an incompatible version.

    The CLI prints its message on one line (or a few, one per problem) and exits
    with code 2.
    """


class ConfigError(TravmapError, ValueError):
    """A config file or section is invalid; the message names file and key path."""
