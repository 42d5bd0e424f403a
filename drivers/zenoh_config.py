"""Deprecated: use :mod:`drivers.zenoh.config_file` (kept for one release)."""
from drivers.zenoh.config_file import *  # noqa: F401,F403
