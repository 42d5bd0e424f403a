"""rtcore runtime: scheduler, pipeline, config, CLI, recording."""

__version__ = "0.1.0"

from planners import _numba_cache  # noqa: F401,E402  (before any cached kernel compiles)
