"""Deprecated: use :mod:`planners.lp.osqp_check` (kept for one release)."""
from planners.lp.osqp_check import *  # noqa: F401,F403
