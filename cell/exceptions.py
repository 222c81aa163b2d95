"""Errors of the cell that a user can cause and fix."""


class CellError(ValueError):
    """A bad setting or input of the cell; the message says what to change."""


class ConfigError(CellError):
    """A configuration value out of range or unknown."""
