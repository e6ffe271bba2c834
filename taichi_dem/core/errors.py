"""The package's error types: one for bad input, one for a run that went wrong."""


class ConfigError(ValueError):
    """A configuration value, file or argument is invalid. The message names the key,
    the value, the accepted range and, where useful, the fix."""


class SimulationError(RuntimeError):
    """A run stopped because its state became unphysical or a capacity overflowed.
    The message names the likely cause and the setting to change."""
