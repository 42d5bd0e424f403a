"""rtcore runtime: scheduler, pipeline, config, CLI, recording."""

__version__ = "0.1.0"

from rtcore.contracts import kernels as _kernels  # noqa: F401,E402  (the cache, before any kernel compiles)
