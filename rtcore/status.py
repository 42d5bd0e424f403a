"""The daemon's status (the heartbeat the console prints, ``rtcore/<robot>/status``) and its
``info`` answer (``rtcore list``).

The status is built on the loop thread every ~100 ms of sample time (``status.rate``) and
published on the link; ``info`` is answered on Zenoh's thread and only reads the last status.
"""
from __future__ import annotations

import logging

log = logging.getLogger("rtcore.runtime")


class StatusReporter:
    """Builds and publishes the status; answers ``info``."""

    def __init__(self, runtime, every: int):
        self.rt = runtime
        self.every = every
        self.last: dict = {}
        self.wanted = False  # build the status even without a Zenoh link (the console)

    def _blocks_view(self, blocks: dict) -> tuple[float, dict | None]:
        scaling, bounds = 1.0, None
        for st in blocks.values():
            if isinstance(st, dict):
                if "scaling" in st and scaling == 1.0:
                    scaling = st["scaling"]
                if "bounds" in st and bounds is None:
                    bounds = st["bounds"]
        return scaling, bounds

    def build(self, k: int) -> dict:
        rt = self.rt
        link, ros2 = rt.link, (rt.link.ros2 if rt.link is not None else None)
        blocks = rt.pipeline.status()
        scaling, bounds = self._blocks_view(blocks)
        return {
            "robot": rt.target.name, "k": k, "t": k * rt.period, "state": rt.supervisor.status_name(),
            "exiting": rt.supervisor.exiting, "fault": rt.supervisor.fault, "stats": rt.stats.status_summary(),
            "scaling": scaling, "bounds": bounds if bounds is not None else rt.target.limits_dict(),
            "guard": rt.guard.status(), "driver": rt.driver.status(), "blocks": blocks,
            "commands_dropped": rt.commands.dropped,
            "commands_oversized": link.oversized_commands if link else 0,
            "subscribers": link.has_subscribers() if link else False,
            "ros2_subscribed": ros2.subscribed() if ros2 is not None else [],
        }

    def publish(self, k: int) -> None:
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
                "exiting": rt.supervisor.exiting}
