"""Deprecated: use :mod:`rtcore.contracts.limits` (kept for one release)."""
from rtcore.contracts.limits import *  # noqa: F401,F403
from rtcore.contracts.limits import limit_pair, limit_pairs, number, typename  # noqa: F401
