"""rtcore runtime: scheduler, pipeline, config, CLI, recording."""

from planners import _numba_cache  # noqa: F401,E402  (before any cached kernel compiles)
