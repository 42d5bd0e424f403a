"""Scheduler: absolute deadlines, cycle statistics, overrun policy, real-time set-up refusals."""
from __future__ import annotations

import logging
import os
import time

import numpy as np
import pytest

from rtcore.config import SchedulerSpec
from rtcore.scheduler import CycleStats, OverrunAction, RealtimeClock, RealtimeSetup, SimClock


def test_sim_clock_never_waits():
    c = SimClock(1_000_000)
    c.start()
    t = time.monotonic()
    assert all(c.wait(k) == 0 for k in range(100_000))
    assert time.monotonic() - t < 1.0  # 100 s of sample time, no sleeping


def test_realtime_deadlines_are_absolute_and_do_not_drift():
    period = 1_000_000
    c = RealtimeClock(period, margin_ns=200_000)
    t0 = c.start()
    wakes = []
    for k in range(60):
        c.wait(k)
        wakes.append(time.monotonic_ns())
        if k == 10:
            time.sleep(0.02)  # a 20-cycle stall
    wakes = np.array(wakes)
    deadlines = t0 + np.arange(60) * period
    assert np.all(wakes >= deadlines)  # never early
    # after the stall the loop catches up on its own grid instead of shifting by 20 ms
    assert wakes[-1] - deadlines[-1] < 10_000_000
    assert wakes[-1] - t0 < 60 * period + 10_000_000


def _spec(**kw):
    return SchedulerSpec(**kw)


def test_overrun_policy_late_stops_after_k_consecutive():
    s = CycleStats(100, _spec(overrun_policy="late", max_consecutive_overruns=3))
    a = OverrunAction()
    seq = [0, 1, 1, 0, 1, 1, 1, 1, 0, 1]
    stops, bursts = [], []
    for k, ov in enumerate(seq):
        s.update(k, 0, 10, bool(ov), a)
        if a.safe_stop:
            stops.append(k)
        if a.burst_ended:
            bursts.append((a.burst_start_k, a.burst_ended))
    assert stops == [6]  # third consecutive overrun of the second burst, once
    assert bursts == [(1, 2), (4, 4)]
    assert s.overruns == 7 and s.max_consecutive == 4


def test_overrun_policy_safe_stop_on_first():
    s = CycleStats(10, _spec(overrun_policy="safe_stop"))
    a = OverrunAction()
    s.update(0, 0, 0, False, a)
    assert not a.safe_stop
    s.update(1, 0, 0, True, a)
    assert a.safe_stop


def test_percentiles_match_numpy_including_ring_wrap():
    rng = np.random.default_rng(1)
    s = CycleStats(1000, _spec(), status_window=300)
    a = OverrunAction()
    data = rng.integers(0, 10**6, size=2500)
    for k, x in enumerate(data):
        s.update(k, int(x), int(2 * x), False, a)
    last = data[-1000:]
    # the whole run (2500 cycles, more than the ring holds): histogram percentiles within their
    # 1.2 % bin resolution, exact maxima
    summ = s.summary()
    assert summ["window"] == 2500
    assert summ["lateness"]["max_us"] == data.max() / 1e3
    assert summ["lateness"]["p50_us"] == pytest.approx(np.percentile(data, 50, method="nearest") / 1e3, rel=6e-3)
    assert summ["compute"]["p99_us"] == pytest.approx(np.percentile(2 * data, 99, method="nearest") / 1e3, rel=6e-3)
    ring = s.summary(1000)  # the ring's last 1000 cycles: exact
    assert ring["lateness"]["max_us"] == last.max() / 1e3
    assert ring["lateness"]["p50_us"] == pytest.approx(np.percentile(last, 50, method="nearest") / 1e3)
    win = s.status_summary()
    assert win["window"] == 300 and win["lateness"]["max_us"] == data[-300:].max() / 1e3
    lat, comp = s.ordered()
    np.testing.assert_array_equal(lat, last)


def test_refused_realtime_settings_are_logged_once_and_undone(caplog):
    spec = _spec(priority=1000, cpu=4096, lock_memory=True, freeze_gc=True)
    caplog.set_level(logging.WARNING, logger="rtcore.scheduler")
    before = os.sched_getaffinity(0)
    for _ in range(2):
        setup = RealtimeSetup(spec)
        res = setup.apply()
        assert res["sched_fifo"].startswith("refused") and res["affinity"].startswith("refused")
        setup.restore()
    msgs = [r.getMessage() for r in caplog.records]
    assert sum("SCHED_FIFO priority 1000" in m for m in msgs) == 1
    assert sum("CPU affinity 4096" in m for m in msgs) == 1
    assert os.sched_getaffinity(0) == before
    import gc
    assert gc.isenabled()


def test_accepted_realtime_settings_are_restored():
    if os.sched_get_priority_max(os.SCHED_FIFO) < 1:
        pytest.skip("no SCHED_FIFO")
    setup = RealtimeSetup(_spec(priority=1, cpu=sorted(os.sched_getaffinity(0))[0], lock_memory=False, freeze_gc=False))
    before = (os.sched_getscheduler(0), os.sched_getaffinity(0))
    res = setup.apply()
    try:
        refused = res.get("sched_fifo", "not attempted")
        fifo = os.sched_getscheduler(0) == os.SCHED_FIFO
    finally:
        setup.restore()
    assert (os.sched_getscheduler(0), os.sched_getaffinity(0)) == before
    if refused.startswith("refused"):
        pytest.skip(f"SCHED_FIFO {refused} on this machine (needs CAP_SYS_NICE or an rtprio limit); "
                    "the restore of the affinity was checked")
    assert fifo


def test_whole_run_statistics_stay_bounded_and_cover_every_cycle():
    """A run far longer than the ring: the histogram memory is fixed and the run's p99 reflects
    a slow phase that the ring has long forgotten."""
    s = CycleStats(100, _spec(), status_window=50)
    a = OverrunAction()
    nbytes = s.hist_lateness.nbytes + s.lateness.nbytes
    for k in range(20000):
        s.update(k, 1_000_000 if k < 1000 else 1_000, 10, False, a)  # 5 % of the cycles 1 ms late
    assert s.hist_lateness.nbytes + s.lateness.nbytes == nbytes
    run = s.summary()
    assert run["lateness"]["p99_us"] == pytest.approx(1000.0, rel=6e-3)
    assert run["lateness"]["p50_us"] == pytest.approx(1.0, rel=6e-3)
    assert s.status_summary()["lateness"]["p99_us"] == 1.0
