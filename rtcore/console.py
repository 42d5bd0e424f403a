"""What the daemon says on stderr: events as they happen, a heartbeat, and the end-of-run summary.

The loop only hands events to a queue (``Runtime.on_event`` = ``SimpleQueue.put``, about 1 us) and
publishes its status dict every ~100 ms of sample time; a printer thread turns both into lines, so
a slow terminal or a full pipe never delays a cycle.
"""
from __future__ import annotations

import json
import queue
import sys
import threading
import time

from rtcore.contracts.events import sentence
from rtcore.limit_guard import EXIT_STOP_PREFIX



def format_event(ev: dict, robot: str) -> str | None:
    """One sentence per event, from its type's own (rtcore.contracts.events); None for a quiet or
    unknown type (verbose prints it as JSON)."""
    line = sentence(ev)
    if line is None:
        return None
    return f"t {ev.get('t', 0.0):.3f} s: {line.replace('<robot>', robot)}"


def format_bursts(bursts: list[dict], span_s: float) -> str:
    """One line for the overrun bursts of the last ``span_s`` seconds."""
    cycles = sum(int(b.get("length", 0)) for b in bursts)
    longest = max(int(b.get("length", 0)) for b in bursts)
    t0, t1 = bursts[0].get("t", 0.0), bursts[-1].get("t", 0.0)
    if len(bursts) == 1:
        return f"t {t1:.3f} s: overrun burst of {cycles} cycles from cycle {bursts[0].get('start_k')}"
    return (f"t {t0:.3f}-{t1:.3f} s: {len(bursts)} overrun bursts, {cycles} late cycles, longest {longest} "
            f"(in {span_s:.1f} s of wall time; -v lists each)")


def speed_and_psi(status: dict) -> tuple[float | None, float | None]:
    """Speed override and TSS ψ from the blocks' status (None where no block reports one)."""
    speed = psi = None
    for st in (status.get("blocks") or {}).values():
        if isinstance(st, dict):
            if speed is None and "speed" in st:
                speed = st["speed"]
            if psi is None and "psi" in st:
                psi = st["psi"]
    if speed is None:
        speed = status.get("scaling")
    return speed, psi


def format_heartbeat(status: dict) -> str:
    st = status.get("stats") or {}
    speed, psi = speed_and_psi(status)
    parts = [f"t {status.get('t', 0.0):8.3f} s", f"{status.get('state', '?'):<8}"]
    if speed is not None:
        parts.append(f"speed {speed:.2f}")
    if psi is not None:
        parts.append(f"ψ {psi:.3f}")
    late = (st.get("lateness") or {}).get("p99_us")
    comp = (st.get("compute") or {}).get("p99_us")
    parts.append(f"overruns {st.get('overruns', 0)}")
    if late is not None and comp is not None:
        parts.append(f"late p99 {late:.0f} us, compute p99 {comp:.0f} us")
    subs = (["joint_ref"] if status.get("subscribers") else []) + list(status.get("ros2_subscribed") or [])
    parts.append("subscribers: " + (", ".join(subs) if subs else "none"))
    if status.get("commands_dropped"):
        parts.append(f"commands dropped {status['commands_dropped']}")
    if status.get("exiting"):
        parts.append(f"exiting ({status['exiting']})")
    return "rtcore: " + " | ".join(parts)


class Console:
    """Printer thread: events as they come, a heartbeat every ``heartbeat_s`` of wall time.

    Overrun bursts are summed into one line per second (a loaded machine has dozens a second);
    ``verbose`` prints every event as JSON instead."""

    def __init__(self, runtime, stream=None, heartbeat_s: float | None = 1.0, verbose: bool = False):
        self.rt = runtime
        self.stream = stream if stream is not None else sys.stderr
        self.heartbeat_s = heartbeat_s
        self.verbose = verbose
        self.events: queue.SimpleQueue = queue.SimpleQueue()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._bursts: list[dict] = []
        self._bursts_since = time.monotonic()
        runtime.on_event = self.events.put
        runtime.want_status = heartbeat_s is not None

    def start(self) -> None:
        self._bursts_since = time.monotonic()  # not from construction: the warm-up comes between
        self._thread = threading.Thread(target=self._run, name="rtcore-console", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self._drain(flush=True)

    def _print(self, line: str) -> None:
        try:
            print(line, file=self.stream, flush=True)
        except (OSError, ValueError):  # closed pipe: keep the daemon running
            pass

    def _drain(self, flush: bool = False) -> None:
        robot = self.rt.target.name
        while True:
            try:
                ev = self.events.get_nowait()
            except queue.Empty:
                break
            if self.verbose:
                self._print(f"rtcore: event {json.dumps(ev, default=str, sort_keys=True)}")
                continue
            if ev.get("type") == "overrun_burst":
                self._bursts.append(ev)
                continue
            line = format_event(ev, robot)
            if line is not None:
                self._print(f"rtcore: {line}")
        now = time.monotonic()
        if self._bursts and (flush or now - self._bursts_since >= 1.0):
            self._print(f"rtcore: {format_bursts(self._bursts, now - self._bursts_since)}")
            self._bursts = []
        if not self._bursts:
            self._bursts_since = now

    def _run(self) -> None:
        next_beat = time.monotonic() + (self.heartbeat_s or 0.0)
        last_k, since = None, time.monotonic()
        while not self._stop.wait(0.05):
            self._drain()
            now = time.monotonic()
            if self.heartbeat_s is not None and now >= next_beat:
                next_beat += self.heartbeat_s
                st = self.rt.last_status
                if st:
                    line = format_heartbeat(st)
                    if st.get("k") == last_k:  # the loop has not published a status since the last beat
                        line += f" | no new status for {now - since:.1f} s (loop behind)"
                    else:
                        last_k, since = st.get("k"), now
                    self._print(line)


def _us(stats: dict, which: str, q: str) -> str:
    v = (stats.get(which) or {}).get(q)
    return "-" if v is None else f"{v:.1f}"


def summary_lines(summary: dict, events=()) -> list[str]:
    """The end-of-run summary as sentences and one table (no dicts).

    Stops and command counts come from the summary (counters and the stops kept apart from the
    event ring: ``safe_stops``, ``commands``), so these lines agree with summary.json whatever the
    ring kept; ``events`` (the ring) is read only for a summary without them (older records)."""
    s = summary
    st = s.get("stats") or {}
    exit_reason = s.get("exit")
    how = {"duration": "ended at the end of --duration", "SIGINT": "was stopped by SIGINT (Ctrl-C)",
           "SIGTERM": "was stopped by SIGTERM"}.get(exit_reason, f"ended ({exit_reason})")
    lines = [f"The run of {s.get('robot')} {how} after {s.get('cycles')} cycles "
             f"({s.get('sample_time_s', 0.0):.3f} s of sample time in {s.get('wall_s', 0.0):.2f} s of wall time); "
             f"the joints ended {s.get('final_state')}."]
    kept = s.get("safe_stops")
    if isinstance(kept, dict):
        stops, n_stops = list(kept.get("first") or []), int(kept.get("count", 0))
    else:
        stops = [e for e in events if e.get("type") == "safe_stop"
                 and not str(e.get("reason", "")).startswith(EXIT_STOP_PREFIX)]
        n_stops = len(stops)
    if n_stops:
        causes = "; ".join(f"t {e.get('t', 0.0):.3f} s: {e.get('reason')}" for e in stops[:5])
        more = f" (and {n_stops - min(5, len(stops))} more)" if n_stops > min(5, len(stops)) else ""
        lines.append(f"There {'was 1 safe stop' if n_stops == 1 else f'were {n_stops} safe stops'}: "
                     f"{causes}{more}.")
    else:
        lines.append("There was no safe stop.")
    g = s.get("guard") or {}
    if g.get("violations"):
        lines.append(f"The limit guard refused {g['violations']} references and published its safe stop instead.")
    if s.get("fault"):
        lines.append(f"Driver fault: {s['fault']}.")
    rej = [e for e in events if e.get("type") == "command_rejected"]
    counted = s.get("commands")
    if isinstance(counted, dict):
        acc, n_rej = int(counted.get("accepted", 0)), int(counted.get("rejected", 0))
    else:
        acc, n_rej = sum(e.get("type") == "command_accepted" for e in events), len(rej)
    if acc or n_rej:
        lines.append(f"Commands: {acc} accepted, {n_rej} rejected"
                     + (f" (last: {rej[-1].get('reason')})" if rej and n_rej else "") + ".")
    if s.get("commands_dropped"):
        lines.append(f"{s['commands_dropped']} commands were dropped (queue full).")
    if s.get("events_dropped_by_link"):
        lines.append(f"{s['events_dropped_by_link']} events were not sent: more than the link holds waited behind "
                     "a stalled network (the record keeps them all).")
    if s.get("warm_up_s") is not None:
        lines.append(f"The warm-up cycle (before the clock started, not counted) took {1e3 * s['warm_up_s']:.1f} ms.")
    paced = s.get("paced")
    lines.append(f"{'':<14}{'p50 [us]':>12}{'p99 [us]':>12}{'max [us]':>12}"
                 + ("" if paced else "   (unpaced simulation: wall time of each cycle)"))
    for which, label in (("lateness", "wake-up late"), ("compute", "compute")):
        lines.append(f"{label:<14}{_us(st, which, 'p50_us'):>12}{_us(st, which, 'p99_us'):>12}"
                     f"{_us(st, which, 'max_us'):>12}")
    lines.append(f"Overruns: {st.get('overruns', 0)} (longest burst {st.get('max_consecutive_overruns', 0)}).")
    for name, blk in (s.get("blocks") or {}).items():
        if blk:
            items = ", ".join(f"{k} {_num(v)}" for k, v in blk.items() if not isinstance(v, (dict, list)))
            if items:
                lines.append(f"{name}: {items}.")
    return lines


def _num(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)
