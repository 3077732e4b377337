"""The configuration error type (a module of its own: the command line imports it without the
YAML loader)."""


class ConfigError(ValueError):
    """A configuration value is missing, unknown, of the wrong type or out of range."""
