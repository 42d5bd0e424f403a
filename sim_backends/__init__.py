"""Simulation backends: MuJoCo plants, emulated CAN drives."""

from rtcore.contracts import kernels as _kernels  # noqa: F401,E402  (the cache, before any kernel compiles)
