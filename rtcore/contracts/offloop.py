"""Off-loop workers of blocks (a checker process, a thread): at which cycle their results land.

A block may hand work to a worker (the SAS block's OSQP cross-check) and report the result as an
event later. In a paced run the loop never waits: a result is taken whenever it is there. In a
lockstep run (an unpaced simulation, no wall clock) the cycle it would land at depends on the
machine's load, so two runs of one config would record different events; there the block takes
each result at a fixed sample offset after the job, waiting for the worker if need be, and a
lockstep record is the same bytes run after run.

:func:`lockstep` tells a block which, while it is built: :class:`rtcore.runtime.Runtime` builds its
pipeline inside :func:`building` (``lockstep`` = its clock is virtual); anywhere else (``rtcore
check``, a test building a block alone) it is False, the paced behaviour.
"""
from __future__ import annotations

import contextvars
from contextlib import contextmanager

_LOCKSTEP: contextvars.ContextVar[bool] = contextvars.ContextVar("rtcore_lockstep", default=False)


def lockstep() -> bool:
    """True while a lockstep run's pipeline is being built: take off-loop results deterministically."""
    return _LOCKSTEP.get()


@contextmanager
def building(lockstep: bool):
    token = _LOCKSTEP.set(bool(lockstep))
    try:
        yield
    finally:
        _LOCKSTEP.reset(token)
