"""The fixed-period loop: pipeline -> LimitGuard -> driver -> plant, one cycle per sample.

One cycle k (release time t0 + k T):

1. wait for the release (lockstep: no wait), read the driver's feedback (CAN TPDOs);
2. apply commands: scripted ones due at k, then the local and network queues (bounded per cycle);
3. once the duration is over or an exit was requested, start the final stop (once);
4. step the pipeline, then the LimitGuard, which may replace the reference by its safe stop;
5. publish the checked reference (flags: safe stop, scaled, late), step the plant;
6. record the signal bank, emit the cycle's events, and the status every ~100 ms of sample time
   (built over three cycles: rtcore.status);
7. account lateness and compute time; an overrun burst of K cycles triggers a stop.

The sample index is never skipped: a late cycle publishes its own reference late (flagged), and
the next one starts at once against its own absolute deadline. The run ends once the final stop
is at rest (or after ``STOP_TIMEOUT_S``).
"""
from __future__ import annotations

import sys
import time

import numpy as np

from rtcore.approach import APPROACH_DONE
from rtcore.contracts.events import EventType
from rtcore.contracts.vocabulary import FLAG_LATE, FLAG_SAFE_STOP, FLAG_SCALED
from rtcore.status import PHASES as STATUS_PHASES
from rtcore.stop_supervisor import EXIT_STOP_PREFIX, STOP_TIMEOUT

STOP_TIMEOUT_S = 60.0

FAULT_INJECTED = EventType("fault_injected", "a scripted fault was injected into an emulated drive (faults:)",
                           "node, kind", lambda ev: f"injected {ev.get('kind')} into drive node {ev.get('node')}")
OVERRUN_BURST = EventType("overrun_burst", "consecutive cycles ended after their deadline", "start_k, length",
                          lambda ev: f"overrun burst of {ev.get('length')} cycles from cycle {ev.get('start_k')}")


class CycleLoop:
    """Runs the cycles of a built :class:`rtcore.runtime.Runtime` until its exit condition."""

    def __init__(self, rt):
        self.rt = rt
        self.k = 0

    def run(self, on_start=None) -> str:
        rt = self.rt
        sig = rt.signals
        q_ref, qd_ref, qdd_ref = sig["q_ref"], sig["qd_ref"], sig["qdd_ref"]
        q_meas, qd_meas, pflags = sig["q_meas"], sig["qd_meas"], sig["flags"]
        driver, guard, pipeline, clock, stats = rt.driver, rt.guard, rt.pipeline, rt.clock, rt.stats
        supervisor, commands, dispatcher = rt.supervisor, rt.commands, rt.dispatcher
        recorder = rt.record.ring
        action = rt.overrun
        period_ns = rt.period_ns
        has_feedback = driver.has_feedback
        has_plant = pipeline.plant is not None
        virtual = rt.virtual
        n_cycles = rt.n_cycles
        status_every = rt.status.every
        progress_every = max(1, n_cycles // 10) if (rt.progress and n_cycles) else 0
        monotonic_ns = time.monotonic_ns
        exit_request = supervisor.exit
        state_record = rt.state_record
        live = rt.live
        faults = list(rt.cfg.faults)
        approach = rt.approach
        if approach is not None:
            supervisor.pipeline_active = False
            rt.events.emit(approach.started(), 0)
        stop_deadline_k = None
        exit_reason = "duration"
        if rt.link is not None:
            rt.link.announce()
        if on_start is not None:
            on_start()
        rt.wall_start_ns = time.time_ns()   # cycle k's deadline is k periods after it (record, live view)
        clock.start()
        k = 0
        while True:
            lateness = clock.wait(k)
            t_wake = monotonic_ns()
            while faults and faults[0].k <= k:
                f = faults.pop(0)
                rt.emulated[f.node].inject_fault(f.kind)
                rt.events.emit(FAULT_INJECTED(node=f.node, kind=f.kind), k)
            if has_feedback:
                driver.read_feedback(q_meas, qd_meas)
            if commands.pending():
                dispatcher.k = k
                commands.take(k, dispatcher.apply)
            if stop_deadline_k is None:
                if n_cycles is not None and k >= n_cycles:
                    exit_request.request("duration")
                if exit_request.reason is not None:
                    exit_reason = exit_request.reason
                    supervisor.request_stop(EXIT_STOP_PREFIX + exit_reason, k)
                    stop_deadline_k = k + int(STOP_TIMEOUT_S / rt.period)
            if approach is None:
                pipeline.step(k)
            elif approach.step(q_ref, qd_ref, qdd_ref):
                approach = None
                self._hand_over(k)
            flags = guard.step(k)
            if supervisor.after_guard(k):
                flags |= FLAG_SAFE_STOP  # a controlled stop is a safe stop, on the path
            if int(pflags[0]) & FLAG_SCALED:
                flags |= FLAG_SCALED
            if not virtual and monotonic_ns() > clock.deadline(k + 1):
                flags |= FLAG_LATE
            if state_record is not None:
                state_record.write(k, q_ref, qd_ref, qdd_ref)  # persisted before it is published
            driver.publish(k, k * period_ns, flags, q_ref, qd_ref, qdd_ref)
            if has_plant:
                pipeline.step_plant(k)
            elif not has_feedback:
                np.copyto(q_meas, q_ref)  # ideal tracking when nothing measures the robot
                np.copyto(qd_meas, qd_ref)
            if recorder is not None:
                recorder.record(k, flags)
            self._events(k)
            phase = k % status_every
            if phase < STATUS_PHASES:
                if phase == 0:
                    rt.rejections.flush(k, commands.dropped)
                rt.status.step(k)
            if progress_every and k % progress_every == 0 and 0 < k <= n_cycles:  # not while braking after the end
                print(f"  {100 * k // n_cycles:3d} % ({k}/{n_cycles} cycles)", file=sys.stderr, flush=True)
            t_end = monotonic_ns()
            overrun = (not virtual) and t_end > clock.deadline(k + 1)
            stats.update(k, lateness, t_end - t_wake, overrun, action)
            if live is not None and live.active and k % live.every == 0:
                live.tick.set()  # the view's work in the idle rest of this period
            if overrun or action.burst_ended:
                self._overruns(k)
            if stop_deadline_k is not None:
                if supervisor.at_rest():
                    break
                if k >= stop_deadline_k:
                    rt.events.emit(STOP_TIMEOUT(reason="joints not at rest after the stop timeout"), k)
                    break
            k += 1
        self.k = k
        rt.rejections.flush(k, commands.dropped, force=True)
        rt.status.publish(k)
        return exit_reason

    def _hand_over(self, k: int) -> None:
        """The approach move ended at rest on the initial position (sample k): the pipeline starts
        from there at k + 1, its own sample 0."""
        rt = self.rt
        sig = rt.signals
        np.copyto(sig["q_meas"], sig["q_ref"])
        sig["qd_meas"][:] = 0.0
        rt.pipeline.reset()
        rt.pipeline.k0 = k + 1
        rt.approach = None
        rt.supervisor.pipeline_active = True
        rt.events.emit(APPROACH_DONE(q=[float(x) for x in sig["q_ref"]]), k)

    def _events(self, k: int) -> None:
        rt = self.rt
        evs = rt.guard.drain_events()
        if evs:
            rt.events.emit_all(evs, k)
        evs = rt.pipeline.drain_events()
        if evs:
            rt.events.emit_all(evs, k)
        faults = rt.driver.poll_faults()
        if faults:
            rt.supervisor.driver_events(faults, k)

    def _overruns(self, k: int) -> None:
        rt = self.rt
        a = rt.overrun
        if a.safe_stop:
            why = "overrun" if rt.stats.policy == "safe_stop" else f"{rt.stats.consecutive} consecutive overruns"
            rt.supervisor.request_stop(why, k)
        if a.burst_ended:
            rt.events.emit(OVERRUN_BURST(length=a.burst_ended, start_k=a.burst_start_k), k)
