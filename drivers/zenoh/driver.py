"""The Zenoh driver: checked references on ``rtcore/<robot>/joint_ref`` through a ZenohLink, which
also carries status, events, commands, the ROS 2 JointState bridge and the start-state query.
"""
from __future__ import annotations

from drivers.zenoh.link import ZenohLink
from drivers.zenoh.session import ZenohSettings
from rtcore.contracts.driver import Driver, RobotState
from rtcore.contracts.driver import DRIVER_FAULT




class ZenohDriver(Driver):
    """Publishes checked references on ``rtcore/<robot>/joint_ref`` through a :class:`ZenohLink`."""

    kind = "zenoh"

    def __init__(self, link: ZenohLink, joint_names=(), source: str = "<config>", state_timeout: float = 0.0):
        self.link = link
        self.joint_names = tuple(joint_names)
        self.source = source
        self.state_timeout = state_timeout
        self._ros2 = None
        self._fault: list[dict] = []
        self._failed = False

    @classmethod
    def validate(cls, params: dict, ctx) -> ZenohSettings:
        return ZenohSettings.parse(ctx.zenoh_params(params), ctx.source, ctx.key)

    @classmethod
    def from_config(cls, params: dict, ctx) -> "ZenohDriver":
        link = ZenohLink(ctx.target.name, ctx.target.n, cls.validate(params, ctx), blocking=ctx.lockstep)
        link.info_provider = ctx.info_provider
        timeout = ctx.restart.joint_state_timeout if ctx.restart is not None else 0.3
        return cls(link, ctx.target.joint_names, ctx.source, timeout)

    def open(self) -> None:
        self.link.open()

    def bind(self, signals, measured: bool) -> None:
        self._ros2 = self.link.open_ros2(self.joint_names, signals, measured, self.source)

    def start_state(self) -> RobotState | None:
        """The joint state a downstream controller reports (``rtcore/<robot>/joint_state``)."""
        return self.link.query_joint_state(self.state_timeout)

    def publish(self, seq, t_ns, flags, q, qd, qdd) -> None:
        try:
            self.link.publish_joint_ref(seq, t_ns, flags, q, qd, qdd)
        except Exception as exc:  # noqa: BLE001 - a transport error is a driver fault, not a crash
            if not self._failed:
                self._failed = True
                self._fault.append(DRIVER_FAULT(driver="zenoh", reason=f"put failed: {exc}"))
        if self._ros2 is not None:
            self._ros2.publish(seq)

    def poll_faults(self) -> list[dict]:
        """Transport faults, and the link's loss and return (events that stop nothing: the
        robot side's own watchdog acts on missing references)."""
        notices = self.link.notices
        if not self._fault and not notices:
            return super().poll_faults()
        out, self._fault = self._fault, []
        while notices:
            out.append(notices.popleft())
        return out

    def status(self) -> dict:
        return {"kind": "zenoh", "sent": self.link.sent, "connected": self.link.connected}

    def close(self) -> None:
        self.link.close()
