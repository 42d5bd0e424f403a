"""Deprecated: use :mod:`planners.filters.sync` (kept for one release)."""
from planners.filters.sync import *  # noqa: F401,F403
