"""The one exception tree of rtcore (as python-can's ``CanError``): every layer raises these.

``RtcoreError`` is the root. A bad setting is a :class:`ConfigError` naming the file, the key path
and the reason; a block's parser raises :class:`ParamError` with the key relative to its own
``params`` (the pipeline adds the file and the block's key path). A driver that cannot start or
fails for good raises :class:`DriverError`. Anything else that escapes a block or a driver is a
programming error and surfaces as a traceback, never as a config error.
"""
from __future__ import annotations


class RtcoreError(Exception):
    """Root of the errors rtcore raises on purpose."""


class ConfigError(RtcoreError, ValueError):
    """A configuration is invalid; ``str(err)`` is ``"<file>: <key path>: <reason>"``."""

    def __init__(self, source: str, key: str, reason: str):
        self.source = source
        self.key = key
        self.reason = reason
        super().__init__(f"{source}: {key or '<root>'}: {reason}")


def join_key(prefix: str, key: str) -> str:
    """The key path ``key`` under ``prefix``: ``"path" + "segments[1]"``, ``"waypoints" + "[2].q"``."""
    if not prefix:
        return key
    if not key:
        return prefix
    return f"{prefix}{key}" if key.startswith("[") else f"{prefix}.{key}"


class ParamError(RtcoreError, ValueError):
    """A bad parameter of a block, plant or constraint: ``key`` is relative to its ``params``
    (``"waypoints[2].q"``; empty for the params as a whole). ``str(err)`` is ``"<key>: <reason>"``."""

    def __init__(self, key: str, reason: str):
        self.key = key
        self.reason = reason
        super().__init__(f"{key}: {reason}" if key else reason)

    def under(self, prefix: str) -> "ParamError":
        """The same error (same object and class) with its key relative to ``prefix``'s mapping."""
        self.key = join_key(prefix, self.key)
        self.args = (f"{self.key}: {self.reason}" if self.key else self.reason,)
        return self

    def within(self, source: str, prefix: str) -> ConfigError:
        """The same error as a ConfigError of the config file, under the key path ``prefix``."""
        return ConfigError(source, join_key(prefix, self.key), self.reason)


class DriverError(RtcoreError, RuntimeError):
    """A driver could not start (the run is refused) or failed irrecoverably."""


def param_error(key: str, reason: str) -> ParamError:
    """The ``fail`` of the parsers in :mod:`rtcore.contracts.limits` for a block's params."""
    return ParamError(key, reason)
