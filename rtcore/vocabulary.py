"""Deprecated: use :mod:`rtcore.contracts.vocabulary` (kept for one release)."""
from rtcore.contracts.vocabulary import *  # noqa: F401,F403
from rtcore.contracts.vocabulary import BLOCK_FLAG_BASE, FLAG_LATE, FLAG_SAFE_STOP, FLAG_SCALED  # noqa: F401
