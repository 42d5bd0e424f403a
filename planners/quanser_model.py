"""Deprecated: the Quanser target's model is :mod:`rtcore.contracts.quanser` (kept for one release)."""
from rtcore.contracts.quanser import *  # noqa: F401,F403
