"""The one exception type a stage raises for bad input: the CLI prints it on one line and exits 1."""


class RoboError(Exception):
    """A user-facing error. The message names the file, key or value and what to do."""

    exit_code = 1


class ConfigError(RoboError):
    """The composed configuration is invalid (unknown key, wrong type, unknown choice)."""

    exit_code = 2
