"""Never silent while numba compiles: a progress line on stderr.

A compiled kernel is loaded from the cache in milliseconds; a cold one takes seconds. The listener
counts numba's ``numba:compile`` events (one per compiled signature, loads from the cache do not
fire it) and prints at most one line a second while compiling goes on::

    rtcore: compiling planner kernels: 12 so far (planners.tss.engine.scaling_step), 9.4 s

and a last line when the run starts. Nothing is printed when every kernel came from the cache.
"""
from __future__ import annotations

import sys
import threading
import time
from contextlib import contextmanager

from numba.core import event


class CompileProgress(event.Listener):
    """Counts compilations and reports them at most every ``every`` seconds."""

    def __init__(self, stream=None, every: float = 1.0, what: str = "planner kernels"):
        self.stream = stream  # None: sys.stderr at the time of each line
        self.every = every
        self.what = what
        self.count = 0
        self.t0 = time.monotonic()
        self._last = 0.0
        self._lock = threading.Lock()
        self._depth = 0

    def on_start(self, ev) -> None:
        with self._lock:
            self._depth += 1
            if self._depth == 1 and self.count == 0:
                self.t0 = time.monotonic()

    def on_end(self, ev) -> None:
        with self._lock:
            self._depth -= 1
            self.count += 1
            now = time.monotonic()
            if now - self._last >= self.every:
                self._last = now
                name = getattr(ev.data.get("dispatcher"), "py_func", None) if isinstance(ev.data, dict) else None
                where = f" ({name.__module__}.{name.__qualname__})" if name is not None else ""
                self._say(f"rtcore: compiling {self.what}: {self.count} so far{where}, {now - self.t0:.1f} s")

    def _say(self, line: str) -> None:
        try:
            print(line, file=self.stream or sys.stderr, flush=True)
        except (OSError, ValueError):  # a closed stream must never break a compilation
            pass

    def done(self) -> None:
        """The last line, if anything was compiled."""
        if self.count:
            self._say(f"rtcore: compiled {self.count} {self.what} in {time.monotonic() - self.t0:.1f} s "
                      "(cached for the next runs)")


def install(stream=None, what: str = "planner kernels") -> CompileProgress:
    listener = CompileProgress(stream, what=what)
    event.register("numba:compile", listener)
    return listener


def uninstall(listener: CompileProgress | None) -> None:
    """Remove the listener (no-op for None or one already removed)."""
    if listener is None:
        return
    try:
        event.unregister("numba:compile", listener)
    except ValueError:
        pass


@contextmanager
def reporting(stream=None, what: str = "planner kernels"):
    """Progress lines while the block runs (the last one at its end)."""
    listener = install(stream, what)
    try:
        yield listener
    finally:
        listener.done()
        uninstall(listener)
