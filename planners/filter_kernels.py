"""Deprecated: use :mod:`planners.filters.kernels` (kept for one release)."""
from planners.filters.kernels import *  # noqa: F401,F403
