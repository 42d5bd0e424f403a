"""Planners of the seed thesis: jerk-limited filters (ch. 1), trajectory scaling (ch. 2-3), singularity avoidance (ch. 4)."""

from planners import _numba_cache  # noqa: F401,E402  (before any cached kernel compiles)
