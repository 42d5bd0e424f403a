"""The live Foxglove view of a running daemon (``rtcore run --foxglove [PORT]``).

A Foxglove WebSocket server (the ``foxglove-sdk`` package) on its own thread serves:

- ``/<robot>/joint_ref`` and ``/<robot>/joint_meas``: the published references and the
  measurements, shaped as ``sensor_msgs/msg/JointState`` (header, name, position, velocity,
  effort; JSON), with the record's ``seq``;
- ``/tf``: the transforms of every URDF joint (``foxglove.FrameTransforms``, forward kinematics
  by pinocchio on the robot's URDF, the model the blocks use), and the URDF itself on
  ``/robot_description`` (``std_msgs/msg/String`` shape) and as the asset
  ``package://rtcore/<file>.urdf``, so the 3D panel shows the arm moving;
- ``/<robot>/signals``: the planners' signals of the record (ψ, the TSS bounds, the SAS deviation
  and LP case, ...), one field per signal;
- ``/<robot>/events``: every event as a ``foxglove.Log`` (its console sentence, then its JSON);
- ``/<robot>/status``: the heartbeat's status.

The loop copies nothing for it: the thread reads the rows the loop already wrote into the
record's ring (:class:`rtcore.recording.Recorder`; row k is whole before ``count`` passes k, as
for the journal) and the events handed to it by one queue put. While a client is subscribed the
loop wakes the thread at the end of every ``every``-th cycle (one ``Event.set``), so that its
work falls in the idle rest of the period: a Python thread running while the loop's kernels
release the GIL would make the loop wait for it (measured: compute p99 1.2 ms instead of 0.2 ms
with a thread on its own timer). With no client the loop does nothing and the thread reads
nothing; rows the ring overwrote before the thread read them are counted (``dropped``). Log
times follow the record's rule (:func:`rtcore.mcap_record.log_time_ns`): the wall-clock times
of a paced run's cycles, sample time from 0 in a lockstep simulation.
"""
from __future__ import annotations

import json
import logging
import queue
import threading
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

log = logging.getLogger("rtcore.live_view")

DEFAULT_PORT = 8765
#: rows per second the view sends (a 500 Hz or 1 kHz loop is shown at this rate; the record keeps all)
RATE_HZ = 50.0
JOINT_STATE_SCHEMA = {
    "type": "object", "title": "sensor_msgs/msg/JointState",
    "properties": {
        "header": {"type": "object", "properties": {
            "stamp": {"type": "object", "properties": {"sec": {"type": "integer"}, "nanosec": {"type": "integer"}}},
            "frame_id": {"type": "string"}}},
        "name": {"type": "array", "items": {"type": "string"}},
        "position": {"type": "array", "items": {"type": "number"}},
        "velocity": {"type": "array", "items": {"type": "number"}},
        "effort": {"type": "array", "items": {"type": "number"}},
        "seq": {"type": "integer"},
    },
}
STRING_SCHEMA = {"type": "object", "title": "std_msgs/msg/String", "properties": {"data": {"type": "string"}}}
WARNING_EVENTS = {"safe_stop", "safe_stop_limit", "overrun_burst", "command_rejected", "commands_dropped",
                  "link_lost", "stop_timeout"}
ERROR_EVENTS = {"driver_fault", "fault_reset_failed", "quick_stop", "sas_fault", "tss_fault", "sas_lp_infeasible",
                "fault_injected"}


def robot_urdf(cfg, target) -> Path | None:
    """The URDF the view draws: the first block's ``urdf`` parameter, else the project's model of
    the arm when it has every joint of the target; None (no 3D model) otherwise."""
    from planners.kinematics.arm import DEFAULT_URDF

    for block in cfg.pipeline:
        path = (block.params or {}).get("urdf")
        if path:
            p = Path(path)
            return p if p.is_absolute() else Path(cfg.source).parent / p
    names = {j.get("name") for j in ET.parse(DEFAULT_URDF).getroot().iter("joint")}
    return DEFAULT_URDF if set(target.joint_names) <= names else None


class _Kinematics:
    """Transforms parent link -> child link of every URDF joint at q (pinocchio)."""

    def __init__(self, urdf: Path, joint_names):
        import pinocchio as pin

        self.pin = pin
        self.model = pin.buildModelFromUrdf(str(urdf))
        self.data = self.model.createData()
        root = ET.parse(urdf).getroot()
        self.pairs = [(j.find("parent").get("link"), j.find("child").get("link")) for j in root.iter("joint")]
        self.frames = {f.name: i for i, f in enumerate(self.model.frames)}
        # q of the target's joints in the model's order
        self.index = [self.model.joints[self.model.getJointId(n)].idx_q for n in joint_names]
        self.q = np.zeros(self.model.nq)

    def transforms(self, q_target: np.ndarray):
        pin = self.pin
        self.q[self.index] = q_target
        pin.framesForwardKinematics(self.model, self.data, self.q)
        out = []
        for parent, child in self.pairs:
            rel = self.data.oMf[self.frames[parent]].actInv(self.data.oMf[self.frames[child]])
            out.append((parent, child, rel.translation.copy(), pin.Quaternion(rel.rotation).coeffs().copy()))
        return out  # (parent, child, xyz, quaternion x y z w)


class LiveView:
    """A Foxglove server for one runtime; ``start`` before the loop, ``close`` after it."""

    def __init__(self, rt, port: int = DEFAULT_PORT, host: str = "127.0.0.1", rate_hz: float = RATE_HZ):
        import foxglove

        self.rt = rt
        self.robot = rt.target.name
        self.joint_names = list(rt.target.joint_names)
        self.rate_hz = rate_hz
        self.ring = rt.record.ring
        if self.ring is None:
            raise ValueError("the live view reads the record's ring: the run must keep one")
        self.layout = {name: (off, length) for name, off, length in rt.pipeline.layout}
        self.urdf = robot_urdf(rt.cfg, rt.target)
        self.urdf_text = self.urdf.read_text() if self.urdf is not None else ""
        self.kin = _Kinematics(self.urdf, self.joint_names) if self.urdf is not None else None
        self.events: queue.SimpleQueue = queue.SimpleQueue()
        self.sent = 0           # next record row to read
        self.dropped = 0        # rows the ring overwrote before the thread read them
        self.published = 0      # rows sent
        self.error: str | None = None
        self._subscriptions: set[tuple[int, int]] = set()
        self.active = False     # a client is subscribed: the loop ticks the thread
        self.every = max(1, int(round(1.0 / (rate_hz * rt.period))))
        self.tick = threading.Event()
        self._describe = threading.Event()
        self._stop = threading.Event()
        self._status_sent: dict | None = None
        self.ctx = foxglove.Context()
        ch = foxglove.Channel
        r = self.robot
        self.ch_ref = ch(f"/{r}/joint_ref", schema=JOINT_STATE_SCHEMA, context=self.ctx)
        self.ch_meas = ch(f"/{r}/joint_meas", schema=JOINT_STATE_SCHEMA, context=self.ctx)
        self.ch_signals = ch(f"/{r}/signals", schema={"type": "object"}, context=self.ctx)
        self.ch_status = ch(f"/{r}/status", schema={"type": "object"}, context=self.ctx)
        self.ch_urdf = ch("/robot_description", schema=STRING_SCHEMA, context=self.ctx)
        self.ch_events = foxglove.channels.LogChannel(f"/{r}/events", context=self.ctx)
        self.ch_tf = foxglove.channels.FrameTransformsChannel("/tf", context=self.ctx) if self.kin else None
        self._messages = foxglove.messages
        self.server = foxglove.start_server(
            name=f"rtcore {r}", host=host, port=port, context=self.ctx, server_listener=self,
            asset_handler=self._asset)
        self.port = self.server.port
        self._thread = threading.Thread(target=self._run, name="rtcore-foxglove", daemon=True)

    # the server's listener (its threads) ----------------------------------------------------
    def on_subscribe(self, client, channel) -> None:
        self._subscriptions.add((client.id, channel.id))
        self.active = True
        if channel.topic == "/robot_description":
            self._describe.set()

    def on_unsubscribe(self, client, channel) -> None:
        self._subscriptions.discard((client.id, channel.id))
        self.active = bool(self._subscriptions)

    def _asset(self, uri: str) -> bytes | None:
        if self.urdf is not None and uri == f"package://rtcore/{self.urdf.name}":
            return self.urdf_text.encode()
        return None

    # the loop's side ------------------------------------------------------------------------
    def add_event(self, event: dict) -> None:
        """One event for the view (the loop's side: one queue put)."""
        self.events.put(event)

    # the view's thread ----------------------------------------------------------------------
    def start(self) -> None:
        self.rt.status.wanted = True   # the status is built even without a Zenoh link
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        self.tick.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5.0)
        try:
            self.server.stop()
        except Exception:  # noqa: BLE001 - closing a server that is gone
            pass

    def status(self) -> dict:
        """For the heartbeat's status: subscriptions, rows sent, rows the ring overwrote first."""
        return {"url": self.url(), "subscriptions": len(self._subscriptions), "published": self.published,
                "dropped": self.dropped, "error": self.error}

    def url(self) -> str:
        return f"ws://127.0.0.1:{self.port}"

    def _run(self) -> None:
        idle = 0.1  # without a client (or a loop that stopped): look again at this interval
        while not self._stop.is_set():
            self.tick.wait(idle)
            self.tick.clear()
            try:
                self._send()
            except Exception as exc:  # noqa: BLE001 - the view must never stop the run
                if self.error is None:
                    log.warning("live view: %s", exc)
                self.error = f"{type(exc).__name__}: {exc}"
        try:
            self._send()
        except Exception:  # noqa: BLE001
            pass

    def _send(self) -> None:
        rec = self.ring
        count = rec.count
        if not self._subscriptions:
            self.sent = count   # nobody looks: nothing is read
            while not self.events.empty():
                self.events.get_nowait()
            return
        if self._describe.is_set():
            self._describe.clear()
            self.ch_urdf.log({"data": self.urdf_text})
        start = max(self.sent, count - rec.capacity + 1)
        if start > self.sent:
            self.dropped += start - self.sent
        if count > start:
            self._rows(count - 1)     # the newest whole row: the view shows now, not a backlog
            self.published += 1
        self.sent = count
        self._events()
        st = self.rt.status.last
        if st and st is not self._status_sent:
            self._status_sent = st
            self.ch_status.log(json.dumps(st, default=str))  # numpy values as text

    def _time(self, k: int) -> int:
        from rtcore.mcap_record import log_time_ns

        return log_time_ns(self.rt.paced, self.rt.wall_start_ns, k, self.rt.period_ns)

    def _signal(self, row: np.ndarray, name: str) -> list[float]:
        off, length = self.layout[name]
        return [float(x) for x in row[off:off + length]]

    def _rows(self, k: int) -> None:
        rec = self.ring
        row = rec.ring[k % rec.capacity].copy()
        if rec.count - k > rec.capacity:
            return  # overwritten while copying
        t = self._time(k)
        stamp = {"sec": t // 1_000_000_000, "nanosec": t % 1_000_000_000}
        names = self.joint_names
        for ch, (q, qd) in ((self.ch_ref, ("q_ref", "qd_ref")), (self.ch_meas, ("q_meas", "qd_meas"))):
            ch.log({"header": {"stamp": stamp, "frame_id": ""}, "name": names, "position": self._signal(row, q),
                    "velocity": self._signal(row, qd), "effort": [], "seq": k}, log_time=t)
        other = {name: self._signal(row, name) for name in self.layout
                 if name not in ("q_ref", "qd_ref", "qdd_ref", "q_meas", "qd_meas")}
        other["seq"] = k
        self.ch_signals.log(other, log_time=t)
        if self.kin is not None:
            m = self._messages
            ts = m.Timestamp(sec=stamp["sec"], nsec=stamp["nanosec"])
            tfs = [m.FrameTransform(timestamp=ts, parent_frame_id=p, child_frame_id=c,
                                    translation=m.Vector3(x=float(xyz[0]), y=float(xyz[1]), z=float(xyz[2])),
                                    rotation=m.Quaternion(x=float(qu[0]), y=float(qu[1]), z=float(qu[2]),
                                                          w=float(qu[3])))
                   for p, c, xyz, qu in self.kin.transforms(np.asarray(self._signal(row, "q_ref")))]
            self.ch_tf.log(m.FrameTransforms(transforms=tfs), log_time=t)

    def _events(self) -> None:
        from rtcore.contracts.events import registered

        m = self._messages
        types = registered()
        while True:
            try:
                ev = self.events.get_nowait()
            except queue.Empty:
                return
            kind = ev.get("type", "")
            et = types.get(kind)
            sentence = et.sentence(ev) if et is not None else kind
            level = level_of(kind)
            t = self._time(int(ev.get("k", 0)))
            body = json.dumps(ev, default=str, sort_keys=True)
            self.ch_events.log(m.Log(timestamp=m.Timestamp(sec=t // 1_000_000_000, nsec=t % 1_000_000_000),
                                     level=level, message=f"{sentence}  {body}", name=self.robot,
                                     file=kind), log_time=t)


def level_of(kind: str):
    """The foxglove.Log level of an event type."""
    from foxglove.messages import LogLevel

    return LogLevel.Error if kind in ERROR_EVENTS else LogLevel.Warning if kind in WARNING_EVENTS else LogLevel.Info


def layout(target, urdf: Path | None, signals: list[str]) -> str:
    """A Foxglove layout (JSON, built with the SDK's ``foxglove.layouts``) of a live view: the arm
    in 3D (URDF from /robot_description, frames from /tf), one plot per joint whose y range is
    its position limits (reference and measurement), the planners' ``signals``, the event log
    and the status."""
    import foxglove.layouts as fl

    r = target.name
    plots = [fl.SplitItem(content=fl.PlotPanel(title=f"{name} [rad], y range = its limits", config=fl.PlotConfig(
        paths=[fl.PlotSeries(value=f"/{r}/joint_ref.position[{i}]", label="reference"),
               fl.PlotSeries(value=f"/{r}/joint_meas.position[{i}]", label="measured")],
        min_y_value=float(target.position_min[i]), max_y_value=float(target.position_max[i]),
        show_legend=True, legend_display="top"))) for i, name in enumerate(target.joint_names)]
    planner = fl.PlotPanel(title="planner signals", config=fl.PlotConfig(
        paths=[fl.PlotSeries(value=f"/{r}/signals.{s}[0]", label=s) for s in signals],
        show_legend=True, legend_display="top"))
    right = fl.SplitContainer(direction="column", items=[
        fl.SplitItem(content=planner),
        fl.SplitItem(content=fl.LogPanel(title="events", config=fl.LogConfig(topic_to_render=f"/{r}/events"))),
        fl.SplitItem(proportion=0.6, content=fl.RawMessagesPanel(
            title="status", config=fl.RawMessagesConfig(topic_path=f"/{r}/status")))])
    items = [fl.SplitItem(proportion=1.2, content=fl.SplitContainer(direction="column", items=plots)),
             fl.SplitItem(content=right)]
    if urdf is not None:
        items.insert(0, fl.SplitItem(proportion=1.4, content=fl.ThreeDeePanel(
            title=f"{r} (URDF)", config=fl.ThreeDeeConfig(layers={"urdf": fl.BaseRendererUrdfLayerSettings(
                layer_id="foxglove.Urdf", source_type="topic", topic="/robot_description", label="URDF")}))))
    return fl.Layout(content=fl.SplitContainer(direction="row", items=items)).to_json()


PLANNER_SIGNALS = 8  # signals a layout plots (the first of the record's, after the joints)


def planner_signals(layout_rows) -> list[str]:
    """The signals a layout plots: the planners' own (tss_*, sas_*) first, then the plant's."""
    skip = {"q_ref", "qd_ref", "qdd_ref", "q_meas", "qd_meas", "flags", "tcp_ref", "tcp_meas", "q_raw", "qd_raw",
            "qdd_raw"}
    names = [name for name, _, _ in layout_rows if name not in skip]
    names.sort(key=lambda n: not n.startswith(("tss", "sas")))  # stable: record order within each group
    return names[:PLANNER_SIGNALS]
