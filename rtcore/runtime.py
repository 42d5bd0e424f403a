"""The rtcore daemon: builds a run from a config and runs it.

:class:`Runtime` composes small parts, each testable alone: the pipeline and the LimitGuard
(``rtcore.pipeline``, ``rtcore.limit_guard``), the driver (``rtcore.contracts.registry``), the
:class:`~rtcore.stop_supervisor.StopSupervisor` (every stop, resume and fault), the
:class:`~rtcore.command_queue.CommandQueue` and its dispatcher, the
:class:`~rtcore.event_log.EventLog`, the :class:`~rtcore.status.StatusReporter`, the
:class:`~rtcore.run_record.RunRecord` (ring, journal, record, persisted reference) and the
:class:`~rtcore.loop.CycleLoop` that runs the cycles.
"""
from __future__ import annotations

import dataclasses
import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rtcore.command_queue import CommandDispatcher, CommandQueue
from rtcore.commands import CommandDecoder
from rtcore.config import RunConfig, resolve_type
from rtcore.contracts import offloop, registry
from rtcore.contracts.driver import DriverContext
from rtcore.event_log import EventLog, Rejections
from rtcore.limit_guard import LimitGuard
from rtcore.loop import CycleLoop
from rtcore.pipeline import Pipeline, build_block
from rtcore.approach import ApproachMove
from rtcore.restart import StateRecord, robot_state, start_position
from rtcore.run_record import RunRecord, run_summary
from rtcore.scheduler import CycleStats, OverrunAction, RealtimeSetup, make_clock
from rtcore.status import StatusReporter
from rtcore.stop_supervisor import ExitRequest, StopSupervisor

log = logging.getLogger("rtcore.runtime")
UNPACED_DEFAULT_DURATION_S = 10.0  # sample time of an unpaced simulation without a duration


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
                 progress: bool = False, zenoh_overrides: dict | None = None, approach: float | None = None,
                 foxglove: int | None = None):
        self.cfg = cfg
        self.target = cfg.target
        self.period = cfg.period
        self.period_ns = cfg.period_ns
        self.driver_type = driver or cfg.driver_type
        self._init_clock(duration, realtime)
        self.progress = progress
        self.zenoh_overrides = dict(zenoh_overrides or {})  # CLI --listen/--connect/--zenoh-config
        self.warm_up_s = 0.0
        self.wall_start_ns: int | None = None   # wall clock at cycle 0 (the loop sets it)
        self.foxglove_port = foxglove           # serve the live Foxglove view on this port
        self.live = None
        self.start_source = "config initial position"
        self.emulated = None
        self.approach_scale = approach if approach is not None else cfg.restart.approach
        self.approach: ApproachMove | None = None  # the move to the initial position, while it runs
        self.state_record: StateRecord | None = None

        with offloop.building(lockstep=self.virtual):  # blocks' workers: results at fixed cycles
            self.pipeline = build_pipeline(cfg)
        self.signals = self.pipeline.signals
        self.guard = LimitGuard(self.target, self.period, cfg.guard_tolerance)
        self.guard.bind(self.signals)
        self.events = EventLog(self.period)
        self.rejections = Rejections(self.events, self.period)
        self.exit = ExitRequest()
        self.status = StatusReporter(self, every=max(1, int(round(1.0 / (cfg.status_rate * self.period)))))
        self.driver = self._make_driver()
        self.link = self.driver.link
        # setpoint streams arrive on the driver's Zenoh link; without one (driver none: an offline
        # run) nothing is streamed and the block holds its start position
        self.streams = [b.stream for b in self.pipeline.blocks if b.stream is not None and self.link is not None]
        self.events.link = self.link
        self.supervisor = StopSupervisor(self.guard, self.pipeline, self.driver, self.events, self.signals, self.exit)
        decoder = CommandDecoder(self.target, self.pipeline.command_specs())  # pure: used off the loop too
        self.commands = CommandQueue(cfg.commands, self.link, decoder)
        self.dispatcher = CommandDispatcher(decoder, self.supervisor, self.pipeline, self.events, self.rejections)
        # a robot may follow only a paced run: persist its last reference for the next start (an
        # unpaced simulation outruns any robot; a config with a plant is a simulation, which
        # starts fresh from its config every time)
        self.persist = self.driver_type in ("zenoh", "can") and self.paced and cfg.plant is None
        self.record = RunRecord(self, cfg.record_enabled if record is None else record, record_dir or cfg.record_dir,
                                keep_ring=foxglove is not None)
        keep = self.record.keep
        self.stats = CycleStats(self.record.capacity if self.n_cycles is not None else min(keep, 600_000),
                                cfg.scheduler, status_window=max(1, int(round(1.0 / self.period))))
        self.overrun = OverrunAction()
        self.rt_setup = self._realtime_setup()
        self.loop = CycleLoop(self)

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

    def _realtime_setup(self) -> RealtimeSetup | None:
        """Scheduler settings applied around the loop; a paced simulation keeps wall-clock
        deadlines, so it at least keeps the GC out (no priority, CPU pinning or memory lock)."""
        cfg = self.cfg
        if cfg.clock == "realtime":
            return RealtimeSetup(cfg.scheduler)
        if self.paced:
            return RealtimeSetup(dataclasses.replace(cfg.scheduler, priority=None, cpu=None, lock_memory=False))
        return None

    def _make_driver(self):
        """The config's driver (or ``--driver``) from the registry; it owns its links."""
        cfg = self.cfg
        key = "driver" if self.driver_type == cfg.driver_type else self.driver_type
        ctx = DriverContext(self.target, self.period, cfg.source, key, lockstep=self.virtual,
                            section=cfg.params_for_driver, zenoh_params=self._zenoh_params,
                            info_provider=self.info, restart=cfg.restart)
        cls = registry.resolve(self.driver_type, "driver", cfg.source, f"{key}.type")
        return cls.from_config(cfg.params_for_driver(self.driver_type), ctx)

    def _zenoh_params(self, params: dict) -> dict:
        """The config's Zenoh section with the CLI overrides; a ``--zenoh-config`` file given on the
        command line wins over the config's endpoints (not over ``--listen``/``--connect``)."""
        over = dict(self.zenoh_overrides)
        if over.get("connect") and "listen" not in over and "config_file" not in over:
            # --connect alone puts the daemon on a router as a client: it listens nowhere, so that
            # several daemons of a cell share one machine without taking each other's port
            over.update(mode="client", listen=[])
        merged = {**params, **over}
        if "config_file" in over:
            for k in ("listen", "connect", "mode"):
                if k not in over:
                    merged.pop(k, None)
        return merged

    # the public API --------------------------------------------------------------------------
    @property
    def on_event(self):
        return self.events.on_event

    @on_event.setter
    def on_event(self, sink) -> None:
        """callable(event), any thread-safe sink (the console); called in the loop."""
        self.events.on_event = sink

    @property
    def want_status(self) -> bool:
        return self.status.wanted

    @want_status.setter
    def want_status(self, wanted: bool) -> None:
        self.status.wanted = wanted

    @property
    def last_status(self) -> dict:
        return self.status.last

    @property
    def recorder(self):
        """The record's ring of signal-bank rows (None when the run keeps no record)."""
        return self.record.ring if self.record.enabled else None

    @property
    def k(self) -> int:
        return self.loop.k

    def submit_command(self, payload: bytes | str) -> None:
        """Queue one JSON command (any thread); applied at the next cycle boundary."""
        self.commands.submit(payload)

    def request_exit(self, reason: str = "request") -> None:
        """Safe stop, then end the run once every joint is at rest (signal handlers call this)."""
        self.exit.request(reason)

    def info(self) -> dict:
        """What ``rtcore list`` shows (answered on Zenoh's thread: reads, never writes)."""
        return self.status.info()

    def state_name(self) -> str:
        return self.supervisor.status_name()

    _state_name = state_name  # the name of earlier releases

    # run ---------------------------------------------------------------------------------------
    def open(self) -> None:
        if self.driver.wants_emulator:
            # the config declares the simulated hardware (like a plant): the runtime imports none
            cls = resolve_type(self.cfg.emulator, self.cfg.source, "for_driver", "(driver, target)")
            self.emulated = cls.for_driver(self.driver, self.target)
        self.driver.open()  # it opens the links it owns
        for stream in self.streams:
            self.link.carry_stream(stream)
        if self.link is not None and "move_l" in self.pipeline.command_specs():
            self.link.carry_target_pose()       # ROS 2 goal poses as move_l (docs/motion-server.md)
        if self.link is not None and "jog" in self.pipeline.command_specs():
            self.link.carry_twist_jog()         # MoveIt Servo's twists as jogs (docs/motion-server.md, "Jogging")
        sig = self.signals
        self.driver.bind(sig, measured=self.pipeline.plant is not None or self.driver.has_feedback)
        state = robot_state(self.driver, self.record.state_file if self.persist else None, self.target)
        q0, self.start_source, approach = start_position(self.target, state, self.cfg.restart.tolerance,
                                                         approach=self.approach_scale is not None)
        if approach:
            self.approach = ApproachMove(self.target, self.period, q0, self.approach_scale)
        if self.persist:
            self.state_record = StateRecord(self.record.state_file, self.target, self.period)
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
        self.record.open()
        if self.foxglove_port is not None:
            from rtcore.live_view import LiveView

            self.live = LiveView(self, port=self.foxglove_port)
            self.events.live = self.live
            self.live.start()

    def _warm_up(self, q0: np.ndarray) -> None:
        """Step pipeline, guard, plant and recorder, through a stop and its resume, then reset
        them all.

        The first call of every numba kernel and of each block's code is far slower than the
        steady state (dispatch, cache loading: up to ~0.1 s for a block's stop kernels); doing it
        before the clock starts keeps cycle 0, and the run's first stop, on time instead of
        starting them with an overrun burst."""
        sig = self.signals
        bank = self.pipeline.bank.copy()
        pipeline, guard = self.pipeline, self.guard
        for block in pipeline.blocks:
            block.warm_up()
        pipeline.step(0)
        guard.step(0)
        pipeline.step_plant(0)
        # a block's own stop and resume (on its path), then the guard's joint-space stop
        if pipeline.controlled_stop("warm-up"):
            for k in (1, 2):
                pipeline.step(k)
                guard.step(k)
            pipeline.at_rest()
            pipeline.resume()
            pipeline.step(3)
            guard.step(3)
        guard.safe_stop("warm-up", 4)
        guard.step(4)
        ring = self.record.ring
        if ring is not None:
            ring.record(0, 0)
            ring.count = 0
        self.stats.warm_up()
        self.guard.drain_events()
        self.pipeline.drain_events()
        self.pipeline.bank[:] = bank
        sig["q_meas"][:] = q0
        self.pipeline.reset()
        self.guard.reset(q0)

    def close(self) -> None:
        if self.live is not None:
            self.live.close()
        if self.state_record is not None:
            self.state_record.close(clean=self.supervisor.at_rest())
        for thing in (self.driver, self.emulated):  # a driver closes its links
            if thing is not None:
                try:
                    thing.close()
                except Exception as exc:  # noqa: BLE001 - best effort at shutdown
                    log.warning("close failed: %s", exc)

    def run(self, on_start=None) -> RunResult:
        """Open the driver, warm up, run the loop until the exit condition, write the record.

        ``on_start()`` is called right before the first cycle (the CLI logs it)."""
        started = _iso_now()
        wall0 = time.monotonic()
        try:
            self.open()
        except Exception:
            self.close()
            raise
        rt_results: dict = {}
        self.record.start()
        finished = False
        try:
            if self.rt_setup is not None:
                rt_results = self.rt_setup.apply()
            exit_reason = self.loop.run(on_start)
            finished = True
        finally:
            if self.rt_setup is not None:
                self.rt_setup.restore()
            self.close()
            if not finished:
                self.record.abort()
        wall = time.monotonic() - wall0
        return self._finish(exit_reason, started, wall, rt_results)

    def _finish(self, exit_reason: str, started: str, wall: float, rt_results: dict) -> RunResult:
        summary = run_summary(self, exit_reason, started, wall, rt_results)
        lateness, compute = self.stats.ordered()
        run_dir, record = self.record.finish(exit_reason, summary,
                                             {"lateness_ns": lateness, "compute_ns": compute})
        return RunResult(run_dir=run_dir, record=record, summary=summary, exit_reason=exit_reason)
