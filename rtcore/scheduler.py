"""Fixed-period scheduling: the simulation and real-time clocks, OS set-up, cycle statistics.

Deadlines are absolute (``t0 + k * period`` on CLOCK_MONOTONIC), so lateness never accumulates:
a late cycle does not shift the following ones. The wait sleeps until ``margin`` before the
deadline (the kernel's wake-up jitter lands inside the margin) and spins the rest.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import gc
import logging
import math
import os
import sys
import time
from dataclasses import dataclass

import numpy as np

from rtcore.contracts.kernels import kernel
from rtcore.config import SchedulerSpec

log = logging.getLogger("rtcore.scheduler")
_logged_refusals: set[str] = set()

MCL_CURRENT = 1
SWITCH_INTERVAL_S = 1e-4  # the GIL hand-over bound while a real-time loop runs
MCL_FUTURE = 2


def _refused(key: str, what: str, reason: str, results: dict) -> None:
    results[key] = f"refused: {reason}"
    msg = f"real-time set-up: {what} refused by the OS ({reason}); the loop runs without it"
    if msg not in _logged_refusals:  # once per process, not once per run
        _logged_refusals.add(msg)
        log.warning(msg)


class RealtimeSetup:
    """Best-effort SCHED_FIFO, CPU affinity, mlockall and a frozen, disabled GC.

    Each step the OS refuses is logged once and reported in ``results``; the loop still runs.
    ``restore()`` undoes what was applied.
    """

    def __init__(self, spec: SchedulerSpec):
        self.spec = spec
        self.results: dict[str, str] = {}
        self._old_sched: tuple[int, int] | None = None
        self._old_affinity: set[int] | None = None
        self._locked = False
        self._gc = False
        self._old_switch: float | None = None

    def apply(self) -> dict[str, str]:
        spec = self.spec
        if spec.priority is not None:
            try:
                old = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(spec.priority))
                self._old_sched = old
                self.results["sched_fifo"] = f"priority {spec.priority}"
            except (OSError, AttributeError) as exc:
                _refused("sched_fifo", f"SCHED_FIFO priority {spec.priority}", getattr(exc, "strerror", None) or str(exc),
                         self.results)
        if spec.cpu is not None:
            try:
                old_aff = os.sched_getaffinity(0)
                os.sched_setaffinity(0, {spec.cpu})
                self._old_affinity = old_aff
                self.results["affinity"] = f"cpu {spec.cpu}"
            except (OSError, AttributeError) as exc:
                _refused("affinity", f"CPU affinity {spec.cpu}", getattr(exc, "strerror", None) or str(exc), self.results)
        if spec.lock_memory:
            try:
                libc = ctypes.CDLL(ctypes.util.find_library("c") or None, use_errno=True)
                if libc.mlockall(MCL_CURRENT | MCL_FUTURE) != 0:
                    err = ctypes.get_errno()
                    _refused("mlockall", "mlockall", os.strerror(err), self.results)
                else:
                    self._locked = True
                    self.results["mlockall"] = "locked"
            except (OSError, AttributeError) as exc:
                _refused("mlockall", "mlockall", str(exc), self.results)
        # a thread waiting for the GIL asks its holder to drop it after the switch interval
        # (5 ms by default: longer than the period); the loop waits at most this long behind
        # the Zenoh and decoder threads' Python code
        self._old_switch = sys.getswitchinterval()
        sys.setswitchinterval(min(self._old_switch, SWITCH_INTERVAL_S))
        self.results["switch_interval"] = f"{sys.getswitchinterval() * 1e6:.0f} us"
        if spec.freeze_gc:
            gc.collect()
            gc.freeze()
            gc.disable()
            self._gc = True
            self.results["gc"] = "frozen and disabled in the loop"
        return self.results

    def restore(self) -> None:
        if self._old_switch is not None:
            sys.setswitchinterval(self._old_switch)
            self._old_switch = None
        if self._gc:
            gc.enable()
            gc.unfreeze()
            self._gc = False
        if self._locked:
            libc = ctypes.CDLL(ctypes.util.find_library("c") or None, use_errno=True)
            libc.munlockall()
            self._locked = False
        if self._old_affinity is not None:
            try:
                os.sched_setaffinity(0, self._old_affinity)
            except OSError:
                pass
            self._old_affinity = None
        if self._old_sched is not None:
            try:
                policy, prio = self._old_sched
                os.sched_setscheduler(0, policy, os.sched_param(prio))
            except OSError:
                pass
            self._old_sched = None


class SimClock:
    """Virtual time: sample k is at ``k * period`` exactly; the loop runs as fast as it can.

    With ``pace=True`` each cycle also waits for the wall-clock deadline (``--realtime``), using
    the same absolute-deadline wait as :class:`RealtimeClock`.
    """

    virtual = True

    def __init__(self, period_ns: int, pace: bool = False, margin_ns: int = 500_000):
        self.period_ns = period_ns
        self.pace = pace
        self.margin_ns = margin_ns
        self.t0 = 0

    @property
    def paced(self) -> bool:
        return self.pace

    def start(self) -> int:
        self.t0 = time.monotonic_ns() + self.period_ns
        return self.t0

    def wait(self, k: int) -> int:
        if not self.pace:
            return 0
        return _wait_until(self.t0 + k * self.period_ns, self.margin_ns)

    def deadline(self, k: int) -> int:
        return self.t0 + k * self.period_ns


class RealtimeClock(SimClock):
    """Wall-clock deadlines ``t0 + k * period`` on CLOCK_MONOTONIC; sleep to ``margin``, then spin."""

    virtual = False

    def __init__(self, period_ns: int, margin_ns: int = 500_000):
        super().__init__(period_ns, pace=True, margin_ns=margin_ns)


def _wait_until(deadline_ns: int, margin_ns: int) -> int:
    """Wait for an absolute monotonic deadline; return the wake-up lateness in ns."""
    now = time.monotonic_ns()
    remaining = deadline_ns - now - margin_ns
    if remaining > 0:
        time.sleep(remaining * 1e-9)
    now = time.monotonic_ns()
    while now < deadline_ns:
        now = time.monotonic_ns()
    return now - deadline_ns


@dataclass
class OverrunAction:
    safe_stop: bool = False
    burst_ended: int = 0  # length of a burst of overruns that just ended (0 = none)
    burst_start_k: int = -1


# whole-run timing histogram: bin 0 holds values below 100 ns, then HIST_PER_DECADE log-spaced
# bins per decade up to 100 s, the last bin everything above (relative resolution 1.2 %)
HIST_LO_LOG10 = 2.0
HIST_PER_DECADE = 200
HIST_BINS = 9 * HIST_PER_DECADE + 2


@kernel
def hist_add(hist, value_ns):
    """Count one value (ns) in the log-spaced histogram. No allocation."""
    if value_ns < 100:
        hist[0] += 1
        return
    i = 1 + int((math.log10(value_ns) - HIST_LO_LOG10) * HIST_PER_DECADE)
    if i >= hist.shape[0]:
        i = hist.shape[0] - 1
    hist[i] += 1


@kernel
def window_percentiles(ring, end, m, scratch, out):
    """p50, p99 and max of the m ring entries before index ``end`` (wrapping) into out: sorted in
    scratch, no allocation (the status window, every ~0.1 s)."""
    cap = ring.shape[0]
    for j in range(m):
        scratch[j] = ring[(end - m + j) % cap]
    s = scratch[:m]
    s.sort()
    out[0] = s[min(m - 1, int(0.50 * (m - 1) + 0.5))]
    out[1] = s[min(m - 1, int(0.99 * (m - 1) + 0.5))]
    out[2] = s[m - 1]


@kernel
def hist_quantile(hist, q):
    """Value (ns) at quantile q: the geometric centre of the bin holding it."""
    total = 0
    for i in range(hist.shape[0]):
        total += hist[i]
    if total == 0:
        return 0.0
    rank = q * (total - 1)
    seen = 0
    for i in range(hist.shape[0]):
        seen += hist[i]
        if seen > rank:
            if i == 0:
                return 50.0
            return 10.0 ** (HIST_LO_LOG10 + (i - 0.5) / HIST_PER_DECADE)
    return 10.0 ** (HIST_LO_LOG10 + (hist.shape[0] - 1.5) / HIST_PER_DECADE)


class CycleStats:
    """Per-cycle wake-up lateness and compute time (ns): whole-run streaming statistics (fixed
    log-spaced histograms, exact maxima), a preallocated ring of the latest cycles (status window,
    record), and the overrun accounting.

    ``update`` is on the hot path: scalar stores and one numba histogram update per signal. Window
    percentiles are computed on demand in a preallocated scratch array (``ndarray.partition``).
    """

    def __init__(self, capacity: int, spec: SchedulerSpec, status_window: int = 1000):
        self.capacity = max(1, capacity)
        self.lateness = np.zeros(self.capacity, dtype=np.int64)
        self.compute = np.zeros(self.capacity, dtype=np.int64)
        self._scratch = np.zeros(self.capacity, dtype=np.int64)
        self._pct = np.zeros(3, dtype=np.int64)
        self.hist_lateness = np.zeros(HIST_BINS, dtype=np.int64)
        self.hist_compute = np.zeros(HIST_BINS, dtype=np.int64)
        self.max_lateness = 0
        self.max_compute = 0
        self.count = 0
        self.overruns = 0
        self.consecutive = 0
        self.max_consecutive = 0
        self.policy = spec.overrun_policy
        self.max_allowed = spec.max_consecutive_overruns
        self.window = max(1, min(status_window, self.capacity))
        self._burst_start = -1
        self._stop_requested = False

    def warm_up(self) -> None:
        """Call the kernels ``update`` and ``summary`` use, on scratch data (before the loop)."""
        scratch = np.zeros(HIST_BINS, dtype=np.int64)
        hist_add(scratch, 1000)
        hist_quantile(scratch, 0.5)
        window_percentiles(self.lateness, 0, 1, self._scratch, self._pct)

    def update(self, k: int, lateness_ns: int, compute_ns: int, overrun: bool, action: OverrunAction) -> None:
        i = k % self.capacity
        self.lateness[i] = lateness_ns
        self.compute[i] = compute_ns
        hist_add(self.hist_lateness, lateness_ns)
        hist_add(self.hist_compute, compute_ns)
        if lateness_ns > self.max_lateness:
            self.max_lateness = lateness_ns
        if compute_ns > self.max_compute:
            self.max_compute = compute_ns
        self.count += 1
        action.safe_stop = False
        action.burst_ended = 0
        if overrun:
            self.overruns += 1
            if self.consecutive == 0:
                self._burst_start = k
            self.consecutive += 1
            if self.consecutive > self.max_consecutive:
                self.max_consecutive = self.consecutive
            if not self._stop_requested and (
                    self.policy == "safe_stop"
                    or (self.max_allowed > 0 and self.consecutive >= self.max_allowed)):
                self._stop_requested = True
                action.safe_stop = True
        elif self.consecutive:
            action.burst_ended = self.consecutive
            action.burst_start_k = self._burst_start
            self.consecutive = 0
            self._stop_requested = False

    def _percentiles(self, arr: np.ndarray, last: int) -> dict[str, float]:
        """p50/p99/max (µs) of the last ``last`` entries of ring ``arr``, computed in scratch."""
        m = min(self.count, self.capacity, last)
        if m == 0:
            return {"p50_us": 0.0, "p99_us": 0.0, "max_us": 0.0}
        window_percentiles(arr, self.count % self.capacity, m, self._scratch, self._pct)
        p = self._pct
        return {"p50_us": float(p[0]) / 1e3, "p99_us": float(p[1]) / 1e3, "max_us": float(p[2]) / 1e3}

    def _run_percentiles(self, hist: np.ndarray, vmax: int) -> dict[str, float]:
        if self.count == 0:
            return {"p50_us": 0.0, "p99_us": 0.0, "max_us": 0.0}
        return {"p50_us": min(hist_quantile(hist, 0.50), vmax) / 1e3,
                "p99_us": min(hist_quantile(hist, 0.99), vmax) / 1e3, "max_us": vmax / 1e3}

    def summary(self, last: int | None = None) -> dict:
        """Whole-run statistics (``last=None``: histogram percentiles, 1.2 % resolution, exact
        maxima) or those of the last ``last`` cycles (exact, from the ring)."""
        if last is None:
            lat = self._run_percentiles(self.hist_lateness, self.max_lateness)
            comp = self._run_percentiles(self.hist_compute, self.max_compute)
            window = self.count
        else:
            lat = self._percentiles(self.lateness, last)
            comp = self._percentiles(self.compute, last)
            window = min(self.count, self.capacity, last)
        return {
            "cycles": self.count,
            "window": window,
            "lateness": lat,
            "compute": comp,
            "overruns": self.overruns,
            "max_consecutive_overruns": self.max_consecutive,
        }

    def status_summary(self) -> dict:
        """Stats over the last ``window`` cycles (status topic, about 10 Hz)."""
        return self.summary(self.window)

    def ordered(self) -> tuple[np.ndarray, np.ndarray]:
        """Lateness and compute of the cycles still in the ring, in cycle order (copies; end of run)."""
        m = min(self.count, self.capacity)
        end = self.count % self.capacity
        idx = (np.arange(m) + (end - m)) % self.capacity
        return self.lateness[idx].copy(), self.compute[idx].copy()


def make_clock(clock: str, period_ns: int, margin_ns: int, pace: bool):
    if clock == "realtime":
        return RealtimeClock(period_ns, margin_ns)
    return SimClock(period_ns, pace=pace, margin_ns=margin_ns)
