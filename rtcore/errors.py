"""Deprecated: use :mod:`rtcore.contracts.errors` (kept for one release)."""
from rtcore.contracts.errors import ConfigError, DriverError, ParamError, RtcoreError  # noqa: F401
