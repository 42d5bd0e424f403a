"""The daemon's status (the heartbeat the console prints, ``rtcore/<robot>/status``) and its
``info`` answer (``rtcore list``).

The status is built on the loop thread every ~100 ms of sample time (``status.rate``) and
published on the link; ``info`` is answered on Zenoh's thread and only reads the last status.
"""
from __future__ import annotations

import logging

log = logging.getLogger("rtcore.runtime")

#: cycles the status is built over (``StatusReporter.step``)
PHASES = 3


class StatusReporter:
    """Builds and publishes the status; answers ``info``."""

    def __init__(self, runtime, every: int):
        self.rt = runtime
        self.every = every
        self.last: dict = {}
        self.wanted = False  # build the status even without a Zenoh link (the console)
        self._stats: dict | None = None
        self._blocks: dict | None = None

    def _blocks_view(self, blocks: dict) -> tuple[float, dict | None]:
        scaling, bounds = 1.0, None
        for st in blocks.values():
            if isinstance(st, dict):
                if "scaling" in st and scaling == 1.0:
                    scaling = st["scaling"]
                if "bounds" in st and bounds is None:
                    bounds = st["bounds"]
        return scaling, bounds

    def build(self, k: int, stats: dict | None = None, blocks: dict | None = None) -> dict:
        """The status of cycle k; ``stats`` and ``blocks`` if taken already (``step``)."""
        rt = self.rt
        link, ros2 = rt.link, (rt.link.ros2 if rt.link is not None else None)
        blocks = rt.pipeline.status() if blocks is None else blocks
        stats = rt.stats.status_summary() if stats is None else stats
        scaling, bounds = self._blocks_view(blocks)
        return {
            "robot": rt.target.name, "k": k, "t": k * rt.period, "state": rt.supervisor.status_name(),
            "exiting": rt.supervisor.exiting, "fault": rt.supervisor.fault, "stats": stats,
            "scaling": scaling, "bounds": bounds if bounds is not None else rt.target.limits_dict(),
            "guard": rt.guard.status(), "driver": rt.driver.status(), "blocks": blocks,
            "commands_dropped": rt.commands.dropped,
            "commands_oversized": link.oversized_commands if link else 0,
            "events_dropped": link.events_dropped if link else 0,
            "subscribers": link.has_subscribers() if link else False,
            "ros2_subscribed": ros2.subscribed() if ros2 is not None else [],
            **({"live_view": rt.live.status()} if rt.live is not None else {}),
        }

    def step(self, k: int) -> None:
        """The loop's call at the cycles ``k % every < PHASES``: the window statistics at the
        first, the blocks' status at the second, the rest and the publication at the third, so
        no cycle pays the whole status (~0.3 ms on a 2-core PC in a paced run; the period may be
        1 ms). The status published at cycle k holds the blocks' status of k - 1 and the cycle
        statistics up to k - 2."""
        rt = self.rt
        if rt.link is None and not self.wanted:
            return
        phase = k % self.every
        if self.every < PHASES:
            if phase == 0:
                self.publish(k)
            return
        try:
            if phase == 0:
                self._stats = rt.stats.status_summary()
            elif phase == 1:
                self._blocks = rt.pipeline.status()
            else:
                self.last = self.build(k, self._stats, self._blocks)
                if rt.link is not None:
                    rt.link.publish_status(self.last)
        except Exception as exc:  # noqa: BLE001 - telemetry must not stop the loop
            log.warning("status failed: %s", exc)

    def publish(self, k: int) -> None:
        """Build the whole status now and publish it (the run's first and last, or a short ``every``)."""
        rt = self.rt
        if rt.link is None and not self.wanted:
            return
        try:
            self.last = self.build(k)
            if rt.link is not None:
                rt.link.publish_status(self.last)
        except Exception as exc:  # noqa: BLE001 - telemetry must not stop the loop
            log.warning("status publish failed: %s", exc)

    def info(self) -> dict:
        """What ``rtcore list`` shows (answered on Zenoh's thread: reads, never writes)."""
        rt = self.rt
        st = self.last
        return {"config": rt.cfg.source, "period": rt.period, "joints": list(rt.target.joint_names),
                "driver": rt.driver_type, "clock": rt.cfg.clock, "paced": rt.paced,
                "state": st.get("state", rt.supervisor.status_name()), "t": st.get("t", 0.0),
                "exiting": rt.supervisor.exiting,
                "pipeline": [spec.type for spec in rt.cfg.pipeline],
                "late": (st.get("stats") or {}).get("overruns", 0)}
