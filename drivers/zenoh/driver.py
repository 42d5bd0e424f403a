"""The Zenoh driver: checked references on ``rtcore/<robot>/joint_ref`` through a ZenohLink.
"""
from __future__ import annotations

from drivers.zenoh.link import ZenohLink
from drivers.zenoh.session import ZenohSettings


class ZenohDriver:
    """Publishes checked references on ``rtcore/<robot>/joint_ref`` through a :class:`ZenohLink`."""

    kind = "zenoh"
    has_feedback = False
    _no_faults: list[dict] = []

    def __init__(self, link: ZenohLink):
        self.link = link
        self._fault: list[dict] = []
        self._failed = False

    @classmethod
    def validate(cls, params: dict, ctx) -> ZenohSettings:
        return ZenohSettings.parse(ctx.zenoh_params(params), ctx.source, ctx.key)

    @classmethod
    def from_config(cls, params: dict, ctx) -> "ZenohDriver":
        link = ZenohLink(ctx.target.name, ctx.target.n, cls.validate(params, ctx), blocking=ctx.lockstep)
        link.info_provider = ctx.info_provider
        return cls(link)

    def open(self) -> None:
        self.link.open()  # it also carries status, events and commands

    def read_feedback(self, q_meas, qd_meas) -> bool:
        return False

    def initial_position(self):
        return None

    def publish(self, seq, t_ns, flags, q, qd, qdd) -> None:
        try:
            self.link.publish_joint_ref(seq, t_ns, flags, q, qd, qdd)
        except Exception as exc:  # noqa: BLE001 - a transport error is a driver fault, not a crash
            if not self._failed:
                self._failed = True
                self._fault.append({"type": "driver_fault", "driver": "zenoh", "reason": f"put failed: {exc}"})

    def poll_faults(self) -> list[dict]:
        if not self._fault:
            return self._no_faults
        out, self._fault = self._fault, []
        return out

    def status(self) -> dict:
        return {"kind": "zenoh", "sent": self.link.sent}

    def close(self) -> None:
        self.link.close()
