"""Deprecated: use :mod:`drivers.zenoh.ros2` (kept for one release)."""
from drivers.zenoh.ros2 import *  # noqa: F401,F403
