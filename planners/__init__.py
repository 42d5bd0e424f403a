"""Planners of the seed thesis: jerk-limited filters (ch. 1), trajectory scaling (ch. 2-3), singularity avoidance (ch. 4)."""

from rtcore.contracts import kernels as _kernels  # noqa: F401,E402  (the cache, before any kernel compiles)
