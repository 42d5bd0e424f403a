"""Simulation backends: MuJoCo plants, emulated CAN drives."""

from planners import _numba_cache  # noqa: F401,E402  (before any cached kernel compiles)
