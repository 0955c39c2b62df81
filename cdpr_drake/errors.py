"""Errors meant for people."""


class ConfigError(ValueError):
    """Bad input: the message is one line that names the field and what was
    expected. The command line prints it and exits with status 2."""
