"""The rtcore daemon loop: pipeline -> LimitGuard -> driver -> plant, with commands and status.

One cycle k (release time t0 + k T):

1. wait for the release (sim: no wait unless paced), read driver feedback (CAN TPDOs);
2. apply commands: scripted ones due at k, then the network queue (bounded per cycle);
3. step the pipeline, then the LimitGuard, which may replace the reference by its safe stop;
4. publish the checked reference (flags: safe stop, scaled, late), step the plant;
5. record the signal bank, publish events, and the status every ~100 ms of sample time;
6. account lateness/compute; an overrun burst of K cycles triggers a safe stop.

The sample index is never skipped: a late cycle publishes its own reference late (flagged), and
the next one starts at once against its own absolute deadline.
"""
from __future__ import annotations

import collections
import dataclasses
import hashlib
import logging
import math
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from drivers.base import DriverError
from rtcore.commands import MAX_PAYLOAD_BYTES, CommandDecoder, command_id
from rtcore.config import RunConfig, resolve_type
from rtcore.limit_guard import LimitGuard, at_rest
from rtcore.vocabulary import FLAG_LATE, FLAG_SAFE_STOP, FLAG_SCALED
from rtcore.pipeline import Pipeline, build_block
from rtcore.recording import JournalWriter, Recorder, journal_header, new_run_dir, write_run
from rtcore.restart import (RestartSpec, check_start, load_last_reference, query_joint_state,
                            save_last_reference, state_path)
from rtcore.scheduler import CycleStats, OverrunAction, RealtimeSetup, make_clock

log = logging.getLogger("rtcore.runtime")
MAX_COMMANDS_PER_CYCLE = 8
EVENT_RING = 10_000  # events kept for the record (the oldest go first; counts cover them all)
REPEAT_INTERVAL_S = 1.0  # at most one event per rejection reason (and for drops) per second
MAX_REASONS = 256  # distinct rejection reasons counted separately; the rest as "other reasons"
MAX_LOCAL_QUEUE = 1024  # commands queued by submit_command (another thread) before dropping
STOP_TIMEOUT_S = 60.0
UNPACED_DEFAULT_DURATION_S = 10.0  # sample time allowed for the final safe stop before giving up


@dataclass
class RunResult:
    run_dir: Path | None
    record: Path | None
    summary: dict
    exit_reason: str


def build_pipeline(cfg: RunConfig) -> Pipeline:
    """Blocks and plant from the config, signals allocated and bound (``rtcore check`` uses it)."""
    blocks = [build_block(spec, cfg.target, cfg.period, cfg.source) for spec in cfg.pipeline]
    plant = build_block(cfg.plant, cfg.target, cfg.period, cfg.source) if cfg.plant is not None else None
    n = cfg.target.n
    return Pipeline(blocks, cfg.target, plant, extra_outputs={"q_raw": n, "qd_raw": n, "qdd_raw": n},
                    source=cfg.source, keys=[spec.key for spec in cfg.pipeline])


def _iso_now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S%z")


class Runtime:
    """Builds everything from a :class:`RunConfig` and runs the loop (``run``)."""

    def __init__(self, cfg: RunConfig, *, driver: str | None = None, realtime: bool = False,
                 duration: float | None = None, record_dir: str | None = None, record: bool | None = None,
                 progress: bool = False, zenoh_overrides: dict | None = None):
        self.cfg = cfg
        self.target = cfg.target
        self.period = cfg.period
        self.period_ns = cfg.period_ns
        self.driver_type = driver or cfg.driver_type
        self._init_clock(duration, realtime)
        self.progress = progress
        self.record_enabled = cfg.record_enabled if record is None else record
        self.record_root = record_dir or cfg.record_dir
        self.zenoh_overrides = dict(zenoh_overrides or {})  # CLI --listen/--connect/--zenoh-config
        self.on_event = None  # callable(event), any thread-safe sink (the console); called in the loop
        self.want_status = False  # build the status every ~100 ms even without a Zenoh link
        self.warm_up_s = 0.0

        self.pipeline = build_pipeline(cfg)
        self.signals = self.pipeline.signals
        self.decoder = CommandDecoder(self.target, self.pipeline.command_specs())
        self.guard = LimitGuard(self.target, self.period, cfg.guard_tolerance)
        self.guard.bind(self.signals)

        self.link = None
        self.ros2 = None  # drivers.ros2.Ros2JointStates when the Zenoh section has ros2:
        self.emulated = None
        self.driver = self._make_driver()

        self._init_recording()
        self.rt_setup = self._realtime_setup()
        self._init_command_state()

    # construction helpers ------------------------------------------------------------------
    def _init_clock(self, duration: float | None, realtime: bool) -> None:
        """Duration, cycle count and clock: paced (wall-clock deadlines) or virtual (lockstep)."""
        cfg = self.cfg
        self.duration = duration if duration is not None else cfg.duration
        if self.duration is None and cfg.clock == "sim" and not realtime:
            # an unpaced simulation has nothing to wait for: without a duration it would spin
            # until a signal; run a demo-length span instead (paced and real-time runs go on)
            self.duration = UNPACED_DEFAULT_DURATION_S
        self.n_cycles = None if self.duration is None else int(round(self.duration / self.period))
        self.paced = realtime or cfg.clock == "realtime"
        self.clock = make_clock(cfg.clock, self.period_ns, int(cfg.scheduler.margin * 1e9), self.paced)
        self.virtual = cfg.clock == "sim" and not self.paced  # wall time plays no part in the loop

    def _init_recording(self) -> None:
        """Record ring, restart persistence and cycle statistics, sized to the run (plus its stop)."""
        cfg = self.cfg
        self._stop_margin = int(math.ceil(self._max_stop_time() / self.period)) + 10
        keep = int(cfg.record_keep_seconds / self.period)
        cap = keep if self.n_cycles is None else min(keep, self.n_cycles + self._stop_margin)
        self.restart = cfg.restart or RestartSpec()
        # a robot may follow only a paced run: persist its last reference for the next start (an
        # unpaced simulation outruns any robot, so its references say nothing about one)
        self.persist = self.driver_type in ("zenoh", "can") and self.paced
        self.state_file = state_path(self.restart, self.record_root, self.target.name)
        ring_cap = cap if self.record_enabled else int(round(2.0 / self.period)) + 1
        self._ring = (Recorder(self.pipeline.layout, self.pipeline.bank, ring_cap)
                      if self.record_enabled or self.persist else None)
        self.recorder = self._ring if self.record_enabled else None
        self.run_dir: Path | None = None
        self._journal: JournalWriter | None = None
        self.start_source = "config initial position"
        self.stats = CycleStats(cap if self.n_cycles is not None else min(keep, 600_000), cfg.scheduler,
                                status_window=max(1, int(round(1.0 / self.period))))
        self._action = OverrunAction()

    def _realtime_setup(self) -> RealtimeSetup | None:
        """Scheduler settings applied around the loop; a paced simulation keeps wall-clock
        deadlines, so it at least keeps the GC out (no priority, CPU pinning or memory lock)."""
        cfg = self.cfg
        if cfg.clock == "realtime":
            return RealtimeSetup(cfg.scheduler)
        if self.paced:
            return RealtimeSetup(dataclasses.replace(cfg.scheduler, priority=None, cpu=None, lock_memory=False))
        return None

    def _init_command_state(self) -> None:
        """Command queues, stop/exit state, event ring and the rejection/drop counters."""
        cfg = self.cfg
        self._commands: collections.deque[bytes] = collections.deque()
        self._scripted = list(cfg.commands)
        self._exit_reason: str | None = None
        self._exit_lock = threading.Lock()
        self._fault: str | None = None
        self._stop_kind: str | None = None  # "path" while a block's controlled stop runs
        self._path_rest_k: int | None = None
        self.events: collections.deque[dict] = collections.deque(maxlen=EVENT_RING)
        self.event_counts: dict[str, int] = {}
        # reason -> [total, suppressed since its last event, k of its last event]
        self.rejections: dict[str, list] = {}
        self.local_dropped = 0
        self._dropped_reported = 0
        self._dropped_event_k: int | None = None
        self._repeat_cycles = max(1, int(round(REPEAT_INTERVAL_S / self.period)))
        self._event_seq = 0
        self._status_every = max(1, int(round(1.0 / (cfg.status_rate * self.period))))
        self.k = 0
        self.last_status: dict = {}

    def _make_driver(self):
        """The config's driver (or ``--driver``) from the registry; it owns its links."""
        from drivers import make_driver
        from drivers.base import DriverContext

        cfg = self.cfg
        key = "driver" if self.driver_type == cfg.driver_type else self.driver_type
        ctx = DriverContext(self.target, self.period, cfg.source, key, lockstep=self.virtual,
                            section=cfg.params_for_driver, zenoh_params=self._zenoh_params,
                            info_provider=self.info)
        driver = make_driver(self.driver_type, cfg.params_for_driver(self.driver_type), ctx)
        self.link = driver.link
        return driver

    def _zenoh_params(self, params: dict) -> dict:
        """The config's Zenoh section with the CLI overrides; a ``--zenoh-config`` file given on the
        command line wins over the config's endpoints (not over ``--listen``/``--connect``)."""
        over = self.zenoh_overrides
        merged = {**params, **over}
        if "config_file" in over:
            for k in ("listen", "connect", "mode"):
                if k not in over:
                    merged.pop(k, None)
        return merged

    def _max_stop_time(self) -> float:
        """Upper bound of the time to brake every joint from its velocity limit (for sizing)."""
        t = self.target
        vmax = np.maximum(-t.velocity_min, t.velocity_max)
        dec = np.minimum(-t.acceleration_min, t.acceleration_max)
        jerk = np.minimum(-t.jerk_min, t.jerk_max)
        return float(np.max(vmax / dec + 2.0 * np.maximum(-t.acceleration_min, t.acceleration_max) / jerk)) * 2 + 1.0

    # thread-safe requests ------------------------------------------------------------------
    def submit_command(self, payload: bytes | str) -> None:
        """Queue one JSON command (any thread); applied at the next cycle boundary."""
        if len(self._commands) >= MAX_LOCAL_QUEUE:
            self.local_dropped += 1
            return
        if len(payload) > MAX_PAYLOAD_BYTES:  # refuse before copying (the decoder names it)
            self._commands.append(len(payload))
            return
        if isinstance(payload, str):
            payload = payload.encode()
        self._commands.append(bytes(payload))

    def request_exit(self, reason: str = "request") -> None:
        """Safe stop, then end the run once every joint is at rest (signal handlers call this)."""
        with self._exit_lock:
            if self._exit_reason is None:
                self._exit_reason = reason

    def info(self) -> dict:
        """What ``rtcore list`` shows (answered on Zenoh's thread: reads, never writes)."""
        st = self.last_status
        return {"config": self.cfg.source, "period": self.period, "joints": list(self.target.joint_names),
                "driver": self.driver_type, "clock": self.cfg.clock, "paced": self.paced,
                "state": st.get("state", self.guard.state), "t": st.get("t", 0.0), "exiting": self._exit_reason}

    # events ----------------------------------------------------------------------------------
    def _emit(self, event: dict, k: int) -> dict:
        ev = {"seq": self._event_seq, "k": k, "t": k * self.period}
        ev.update(event)
        self._event_seq += 1
        self.events.append(ev)
        if self._journal is not None:
            self._journal.add_event(ev)
        t = ev.get("type", "")
        self.event_counts[t] = self.event_counts.get(t, 0) + 1
        log.info("event %s", ev)
        if self.on_event is not None:
            self.on_event(ev)
        if self.link is not None:
            try:
                self.link.publish_event(ev)
            except Exception as exc:  # noqa: BLE001 - telemetry must not stop the loop
                log.warning("event publish failed: %s", exc)
        return ev

    # commands --------------------------------------------------------------------------------
    def _reject(self, event: dict, k: int) -> dict:
        """One ``command_rejected`` event per reason per second; repeats are counted and reported
        with the next event of that reason (``count`` = rejections it stands for)."""
        key = event["reason"]
        entry = self.rejections.get(key)
        if entry is None:
            if len(self.rejections) >= MAX_REASONS:
                key = "other reasons"
                entry = self.rejections.get(key)
            if entry is None:
                entry = self.rejections[key] = [0, 0, None]
        entry[0] += 1
        if entry[2] is not None and k - entry[2] < self._repeat_cycles:
            entry[1] += 1
            event.update(k=k, t=k * self.period)  # not emitted: a querier is still answered
            return event
        event["count"] = entry[1] + 1
        event["total"] = entry[0]
        entry[1] = 0
        entry[2] = k
        return self._emit(event, k)

    def _flush_repeats(self, k: int, force: bool = False) -> None:
        """Report rejections and dropped commands counted but not yet in an event."""
        for key, entry in self.rejections.items():
            if entry[1] and (force or k - entry[2] >= self._repeat_cycles):
                self._emit({"type": "command_rejected", "reason": key, "count": entry[1], "total": entry[0],
                            "repeated": True}, k)
                entry[1] = 0
                entry[2] = k
        dropped = self.local_dropped + (self.link.dropped_commands if self.link is not None else 0)
        if dropped > self._dropped_reported and (
                force or self._dropped_event_k is None or k - self._dropped_event_k >= self._repeat_cycles):
            self._emit({"type": "commands_dropped", "count": dropped - self._dropped_reported, "total": dropped,
                        "reason": "command queue full"}, k)
            self._dropped_reported = dropped
            self._dropped_event_k = k

    def _apply_command(self, payload: bytes | int | None, k: int, origin: str,
                       refused: str | None = None) -> dict:
        """Apply one command; return its event (the reply to a query is built from it)."""
        if refused is not None:  # refused by the link before decoding (size, empty query)
            return self._reject({"type": "command_rejected", "reason": refused, "id": None, "origin": origin}, k)
        if isinstance(payload, int):  # submit_command refused it by size, before copying
            return self._reject({"type": "command_rejected", "reason": f"payload of {payload} bytes exceeds "
                                 f"{MAX_PAYLOAD_BYTES}", "id": None, "origin": origin}, k)
        try:
            cmd, reason = self.decoder.decode(payload)
        except Exception as exc:  # noqa: BLE001 - a decoder bug must not stop the loop
            cmd, reason = None, f"internal decoder error: {type(exc).__name__}"
        if cmd is None:
            return self._reject({"type": "command_rejected", "reason": reason, "id": command_id(payload),
                                 "origin": origin}, k)
        ctype = cmd["type"]
        if ctype == "stop":
            self._request_stop("stop command", k)
            reason = None
        elif ctype == "resume":
            if self._exit_reason is not None:
                reason = f"shutting down ({self._exit_reason})"
            elif self._fault is not None:
                reason = f"driver fault: {self._fault}"
            else:
                blocker = getattr(self.driver, "resume_blocker", None)
                reason = (blocker() if blocker is not None else None) or self._resume(k)
        elif ctype == "reset":
            reason = self._fault_reset()
        else:
            try:
                reason = self.pipeline.handle_command(cmd)
            except Exception as exc:  # noqa: BLE001 - a block bug rejects its command, not the loop
                reason = f"block error: {type(exc).__name__}: {exc}"
        if reason is None:
            return self._emit({"type": "command_accepted", "command": ctype, "id": cmd.get("id"), "origin": origin}, k)
        return self._reject({"type": "command_rejected", "command": ctype, "reason": reason, "id": cmd.get("id"),
                             "origin": origin}, k)

    def _fault_reset(self) -> str | None:
        """Start clearing a latched driver fault; the reason it cannot, or None (outcome: event)."""
        if self._exit_reason is not None:
            return f"shutting down ({self._exit_reason})"
        request = getattr(self.driver, "request_reset", None)
        needs = getattr(self.driver, "needs_reset", None)
        if self._fault is None and not (needs is not None and needs()):
            return "no fault to reset"
        if request is None:
            return f"the {self.driver.kind} driver has no fault reset: restart the daemon"
        if not self.guard.at_rest:
            return f"joints not at rest yet (guard {self.guard.state}): reset once stopped"
        reason = request()
        if reason is None:
            # the drives are re-enabled at their measured positions: hold the reference there
            self._hold_guard_at(self.signals["q_meas"])
        return reason

    def _hold_guard_at(self, q: np.ndarray) -> None:
        """Move the stopped guard's rest point to ``q`` (at rest), so nothing jumps on re-enable."""
        self.guard.hold_at(q)

    # stops -----------------------------------------------------------------------------------
    def _request_stop(self, reason: str, k: int) -> None:
        """Controlled stop: the pipeline's own (on its path) if a block takes it, else the guard's."""
        if self.guard.active:
            self.guard.safe_stop(reason, k)  # no-op while the guard already stops
            return
        if self._stop_kind == "path":
            return
        try:
            takers = self.pipeline.controlled_stop(reason)
        except Exception as exc:  # noqa: BLE001 - a block bug falls back to the guard's stop
            log.warning("controlled_stop failed: %s", exc)
            takers = []
        if takers:
            self._stop_kind = "path"
            self._path_rest_k = None
            self._emit({"type": "safe_stop", "stop_kind": "path", "reason": reason, "blocks": takers}, k)
        else:
            self.guard.safe_stop(reason, k)

    def _watch_path_stop(self, k: int) -> None:
        """While a block stops on its path: the guard's fallback, and the moment of rest."""
        if self.guard.active:
            # the block's stop would have left the limits: the guard's joint-space stop runs
            self._stop_kind = None
            for ev in self.guard.drain_events():
                if ev.get("type") == "safe_stop":
                    ev["fallback_from"] = "path"
                self._emit(ev, k)
            return
        if self._path_rest_k is None and self.pipeline.at_rest() and self._ref_at_rest():
            self._path_rest_k = k
            self._emit({"type": "stopped", "stop_kind": "path", "q": [float(x) for x in self.signals["q_ref"]]}, k)

    def _ref_at_rest(self) -> bool:
        g = self.guard
        return at_rest(self.signals["qd_ref"], self.signals["qdd_ref"], g._rest_v, g._rest_a)  # numba, no allocation

    def _resume(self, k: int) -> str | None:
        """After a path stop the blocks' resume; after a guard stop the guard's rejoin."""
        if self.guard.active:
            reason = self.guard.resume()
            if reason is None and self.pipeline.stopped_by:
                self.pipeline.resume()  # the guard rejoins the replanned reference
            self._stop_kind = None
            return reason
        if self._stop_kind == "path":
            reason = self.pipeline.resume()
            if reason is None:
                self._stop_kind = None
                self._path_rest_k = None
                self._emit({"type": "resumed", "stop_kind": "path"}, k)
            return reason
        return "not stopped"

    def _poll_commands(self, k: int) -> None:
        while self._scripted and self._scripted[0].k <= k:
            self._apply_command(self._scripted.pop(0).payload, k, "config")
        for _ in range(MAX_COMMANDS_PER_CYCLE):
            if not self._commands:
                break
            self._apply_command(self._commands.popleft(), k, "local")
        link = self.link
        if link is not None:
            for _ in range(MAX_COMMANDS_PER_CYCLE):
                if not link.commands:
                    break
                payload, origin, query, refused = link.commands.popleft()
                ev = self._apply_command(payload, k, origin, refused)
                if query is not None:
                    link.answer(query, ev)  # one queue put; the reply thread sends it

    # status ----------------------------------------------------------------------------------
    def _status(self, k: int) -> dict:
        blocks = self.pipeline.status()
        scaling, bounds = 1.0, None
        for st in blocks.values():
            if isinstance(st, dict):
                if "scaling" in st and scaling == 1.0:
                    scaling = st["scaling"]
                if "bounds" in st and bounds is None:
                    bounds = st["bounds"]
        return {
            "robot": self.target.name, "k": k, "t": k * self.period, "state": self._state_name(),
            "exiting": self._exit_reason, "fault": self._fault, "stats": self.stats.status_summary(),
            "scaling": scaling, "bounds": bounds if bounds is not None else self.target.limits_dict(),
            "guard": self.guard.status(), "driver": self.driver.status(), "blocks": blocks,
            "commands_dropped": self.local_dropped + (self.link.dropped_commands if self.link else 0),
            "commands_oversized": self.link.oversized_commands if self.link else 0,
            "subscribers": self.link.has_subscribers() if self.link else False,
            "ros2_subscribed": self.ros2.subscribed() if self.ros2 is not None else [],
        }

    def _state_name(self) -> str:
        if self._stop_kind == "path":
            return "stopped" if self._path_rest_k is not None else "stopping"
        return self.guard.state

    # run ---------------------------------------------------------------------------------------
    def _robot_state(self):
        """Where the robot is: measured by the driver, reported downstream, or persisted."""
        from rtcore.restart import RobotState

        q = self.driver.initial_position()
        if q is not None:
            return RobotState(np.asarray(q, dtype=np.float64), "position measured by the drives")
        if self.driver_type == "zenoh" and self.link is not None and self.restart.joint_state_timeout > 0:
            st = query_joint_state(self.link.session, self.target.name, self.target.n, self.restart.joint_state_timeout)
            if st is not None:
                return st
        if self.persist:
            return load_last_reference(self.state_file, self.target.name, self.target.joint_names)
        return None

    def _initial_state(self) -> np.ndarray:
        state = self._robot_state()
        if state is None:
            q0 = self.target.initial.copy()
        else:
            q0 = check_start(self.target.initial, state, self.target.joint_names, self.restart.tolerance)
            self.start_source = state.source
        t = self.target
        if np.any(q0 < t.position_min) or np.any(q0 > t.position_max):
            raise DriverError(f"measured start position {q0.tolist()} is outside the position limits")
        return q0

    def open(self) -> None:
        if getattr(self.driver, "wants_emulator", False):
            # the config declares the simulated hardware (like a plant): the runtime imports none
            cls = resolve_type(self.cfg.emulator, self.cfg.source, "for_driver", "(driver, target)")
            self.emulated = cls.for_driver(self.driver, self.target)
        self.driver.open()  # it opens the links it owns
        sig = self.signals
        if self.link is not None and self.link.settings.ros2 is not None:
            self._open_ros2(sig)
        q0 = self._initial_state()
        sig["q_meas"][:] = q0
        sig["qd_meas"][:] = 0.0
        sig["q_ref"][:] = q0
        sig["qd_ref"][:] = 0.0
        sig["qdd_ref"][:] = 0.0
        sig["flags"][:] = 0.0
        self.pipeline.reset()
        self.guard.reset(q0)
        t0 = time.perf_counter()
        self._warm_up(q0)
        self.warm_up_s = time.perf_counter() - t0
        if self._ring is not None:
            if self.record_enabled:
                self.run_dir = new_run_dir(self.record_root)
            header = journal_header(self.pipeline.layout, self.pipeline.bank.shape[0], self.period_ns, self.target,
                                    self._meta())
            self._journal = JournalWriter(self.run_dir, self._ring, header, self.events,
                                          on_flush=self._persist_reference if self.persist else None)

    def _persist_reference(self, row: np.ndarray, seq: int, exit_reason: str | None = None) -> None:
        off = {name: (o, n) for name, o, n in self.pipeline.layout}
        (qo, n), (vo, _) = off["q_ref"], off["qd_ref"]
        try:
            save_last_reference(self.state_file, self.target.name, self.target.joint_names, row[qo:qo + n],
                                row[vo:vo + n], seq, seq * self.period, exit_reason)
        except OSError as exc:
            log.warning("cannot persist the last reference to %s: %s", self.state_file, exc)

    def _meta(self) -> dict:
        cfg = self.cfg
        try:
            text = Path(cfg.source).read_bytes()
        except OSError:
            text = cfg.source.encode()
        return {"robot": self.target.name, "joints": list(self.target.joint_names), "period": self.period,
                "clock": cfg.clock, "paced": self.paced, "seed": cfg.seed, "driver": self.driver_type,
                "config_sha256": hashlib.sha256(text).hexdigest(), "signals": [s for s, _, _ in self.pipeline.layout]}

    def _warm_up(self, q0: np.ndarray) -> None:
        """Step pipeline, guard, plant and recorder once, then reset them all.

        The first call of every numba kernel and of each block's code is far slower than the
        steady state (dispatch, cache loading); doing it before the clock starts keeps cycle 0
        on time instead of starting the run with an overrun burst."""
        sig = self.signals
        bank = self.pipeline.bank.copy()
        self.pipeline.step(0)
        self.guard.step(0)
        self.pipeline.step_plant(0)
        if self._ring is not None:
            self._ring.record(0, 0)
            self._ring.count = 0
        self.stats.status_summary()
        self.guard.drain_events()
        self.pipeline.drain_events()
        self.pipeline.bank[:] = bank
        sig["q_meas"][:] = q0
        self.pipeline.reset()
        self.guard.reset(q0)

    def _open_ros2(self, sig) -> None:
        from drivers.ros2 import Ros2JointStates, Ros2Settings

        measured = self.pipeline.plant is not None or self.driver.has_feedback
        self.ros2 = Ros2JointStates(self.link.session, self.link.zid, self.target.name, list(self.target.joint_names),
                                    Ros2Settings.parse(self.link.settings.ros2, self.cfg.source),
                                    sig["q_ref"], sig["qd_ref"], sig["q_meas"] if measured else None,
                                    sig["qd_meas"] if measured else None, blocking=self.link.blocking)

    def close(self) -> None:
        for thing in (self.ros2, self.driver, self.emulated):  # a driver closes its links
            if thing is not None:
                try:
                    thing.close()
                except Exception as exc:  # noqa: BLE001 - best effort at shutdown
                    log.warning("close failed: %s", exc)

    def run(self, on_start=None) -> RunResult:
        """Open the driver, warm up, run the loop until the exit condition, write the record.

        ``on_start()`` is called right before the first cycle (the CLI logs it)."""
        self._on_start = on_start
        started = _iso_now()
        wall0 = time.monotonic()
        try:
            self.open()
        except Exception:
            self.close()
            raise
        rt_results: dict = {}
        if self._journal is not None:
            self._journal.start()
        finished = False
        try:
            if self.rt_setup is not None:
                rt_results = self.rt_setup.apply()
            exit_reason = self._loop()
            finished = True
        finally:
            if self.rt_setup is not None:
                self.rt_setup.restore()
            self.close()
            if not finished and self._journal is not None:
                self._journal.close()  # the journal stays: readable like a killed run's
        wall = time.monotonic() - wall0
        return self._finish(exit_reason, started, wall, rt_results)

    def _loop(self) -> str:
        sig = self.signals
        q_ref, qd_ref, qdd_ref = sig["q_ref"], sig["qd_ref"], sig["qdd_ref"]
        q_meas, qd_meas, pflags = sig["q_meas"], sig["qd_meas"], sig["flags"]
        driver, guard, pipeline, clock, stats = self.driver, self.guard, self.pipeline, self.clock, self.stats
        recorder = self._ring
        ros2 = self.ros2
        action = self._action
        period_ns = self.period_ns
        has_feedback = driver.has_feedback
        has_plant = pipeline.plant is not None
        virtual = self.virtual
        n_cycles = self.n_cycles
        status_every = self._status_every
        progress_every = max(1, n_cycles // 10) if (self.progress and n_cycles) else 0
        monotonic_ns = time.monotonic_ns
        stop_deadline_k = None
        exit_reason = "duration"
        if self.link is not None:
            self.link.announce()
        if getattr(self, "_on_start", None) is not None:
            self._on_start()
        clock.start()
        k = 0
        while True:
            lateness = clock.wait(k)
            t_wake = monotonic_ns()
            if has_feedback:
                driver.read_feedback(q_meas, qd_meas)
            if self._scripted or self._commands or (self.link is not None and self.link.commands):
                self._poll_commands(k)
            if stop_deadline_k is None:
                if n_cycles is not None and k >= n_cycles and self._exit_reason is None:
                    self.request_exit("duration")
                if self._exit_reason is not None:
                    exit_reason = self._exit_reason
                    self._request_stop(f"exit: {exit_reason}", k)
                    stop_deadline_k = k + int(STOP_TIMEOUT_S / self.period)
            pipeline.step(k)
            flags = guard.step(k)
            if self._stop_kind == "path":
                self._watch_path_stop(k)
                flags |= FLAG_SAFE_STOP  # a controlled stop is a safe stop, on the path
            if int(pflags[0]) & FLAG_SCALED:
                flags |= FLAG_SCALED
            if not virtual and monotonic_ns() > clock.deadline(k + 1):
                flags |= FLAG_LATE
            driver.publish(k, k * period_ns, flags, q_ref, qd_ref, qdd_ref)
            if ros2 is not None:
                ros2.publish(k)
            if has_plant:
                pipeline.step_plant(k)
            elif not has_feedback:
                np.copyto(q_meas, q_ref)  # ideal tracking when nothing measures the robot
                np.copyto(qd_meas, qd_ref)
            if recorder is not None:
                recorder.record(k, flags)
            self._drain_events(k)
            if k % status_every == 0:
                self._flush_repeats(k)
                self._publish_status(k)
            if progress_every and k % progress_every == 0 and 0 < k <= n_cycles:  # not while braking after the end
                print(f"  {100 * k // n_cycles:3d} % ({k}/{n_cycles} cycles)", file=sys.stderr, flush=True)
            t_end = monotonic_ns()
            overrun = (not virtual) and t_end > clock.deadline(k + 1)
            stats.update(k, lateness, t_end - t_wake, overrun, action)
            if overrun or action.burst_ended:
                self._overrun_events(k)
            if stop_deadline_k is not None:
                if guard.at_rest or (self._stop_kind == "path" and self._path_rest_k is not None):
                    break
                if k >= stop_deadline_k:
                    self._emit({"type": "stop_timeout", "reason": "joints not at rest after the stop timeout"}, k)
                    break
            k += 1
        self.k = k
        self._flush_repeats(k, force=True)
        self._publish_status(k)
        return exit_reason

    def _drain_events(self, k: int) -> None:
        for ev in self.guard.drain_events():
            self._emit(ev, k)
        evs = self.pipeline.drain_events()
        if evs:
            for ev in evs:
                self._emit(ev, k)
        faults = self.driver.poll_faults()
        if faults:
            for ev in faults:
                self._emit(ev, k)
                if ev["type"] == "fault_reset":
                    self._fault = None
                    self._hold_guard_at(np.asarray(ev["q"], dtype=np.float64))
                    continue
                if ev["type"] != "driver_fault":
                    continue
                if self._fault is None:
                    self._fault = ev.get("reason", "driver fault")
                self.guard.safe_stop(f"driver fault: {ev.get('reason', '')}", k)
                for gev in self.guard.drain_events():
                    self._emit(gev, k)

    def _overrun_events(self, k: int) -> None:
        a = self._action
        if a.safe_stop:
            pol = self.stats.policy
            why = "overrun" if pol == "safe_stop" else f"{self.stats.consecutive} consecutive overruns"
            self._request_stop(why, k)
        if a.burst_ended:
            self._emit({"type": "overrun_burst", "length": a.burst_ended, "start_k": a.burst_start_k}, k)

    def _publish_status(self, k: int) -> None:
        if self.link is None and not self.want_status:
            return
        try:
            self.last_status = self._status(k)
            dropped = self.last_status["commands_dropped"]
            if dropped > self._dropped_reported:
                self._emit({"type": "commands_dropped", "count": dropped - self._dropped_reported,
                            "total": dropped, "reason": "command queue full"}, k)
                self._dropped_reported = dropped
            if self.link is not None:
                self.link.publish_status(self.last_status)
        except Exception as exc:  # noqa: BLE001 - telemetry must not stop the loop
            log.warning("status publish failed: %s", exc)

    def _finish(self, exit_reason: str, started: str, wall: float, rt_results: dict) -> RunResult:
        cfg = self.cfg
        cycles = self.k + 1
        stats = self.stats.summary()
        counts = dict(self.event_counts)
        lateness, compute = self.stats.ordered()
        timing = {"lateness_ns": lateness, "compute_ns": compute}
        meta = self._meta()
        if self._journal is not None:
            self._journal.close()
            if self.persist and self._ring.count:
                row = self._ring.ring[(self._ring.count - 1) % self._ring.capacity]
                self._persist_reference(row, self._ring.count - 1, exit_reason)
        summary = {
            "config": cfg.source, "robot": self.target.name, "period": self.period, "clock": cfg.clock,
            "paced": self.paced, "driver": self.driver_type, "started": started, "wall_s": wall,
            "cycles": cycles, "sample_time_s": cycles * self.period,
            "cycles_per_s": cycles / wall if wall > 0 else None, "exit": exit_reason,
            "final_state": self._state_name(), "fault": self._fault, "stats": stats, "events": counts,
            "rt_setup": rt_results, "guard": self.guard.status(), "blocks": self.pipeline.status(),
            "start": self.start_source,
            "warm_up_s": self.warm_up_s,
            "rejections": {key: entry[0] for key, entry in self.rejections.items()},
            "commands_dropped": self.local_dropped + (self.link.dropped_commands if self.link is not None else 0),
            "events_kept": len(self.events),
        }
        run_dir = record = None
        if self.record_enabled:
            run_dir = self.run_dir or new_run_dir(self.record_root)
            record = write_run(run_dir, self.recorder, self.target, self.period_ns, meta, list(self.events), timing,
                               timing_in_record=not self.virtual, summary=summary)
            if self._journal is not None:
                self._journal.close(remove=True)  # record.npz holds it all now
        return RunResult(run_dir=run_dir, record=record, summary=summary, exit_reason=exit_reason)
