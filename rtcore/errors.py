"""The configuration error every part of rtcore raises (a leaf module: drivers, planners and
plants import it without importing the runtime)."""
from __future__ import annotations


class ConfigError(ValueError):
    """A configuration is invalid; ``str(err)`` is ``"<file>: <key path>: <reason>"``."""

    def __init__(self, source: str, key: str, reason: str):
        self.source = source
        self.key = key
        self.reason = reason
        super().__init__(f"{source}: {key or '<root>'}: {reason}")
