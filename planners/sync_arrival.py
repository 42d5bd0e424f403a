"""Deprecated: use :mod:`planners.filters.sync_arrival` (kept for one release)."""
from planners.filters.sync_arrival import *  # noqa: F401,F403
