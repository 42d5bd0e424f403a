"""The live Foxglove view (``rtcore run --foxglove PORT``): a paced Comau run serving its view,
read by a plain WebSocket client speaking the Foxglove protocol (foxglove.sdk.v1: subscribe to the advertised
channels, binary message frames: opcode 1, subscription id u32, log time u64, payload). The joint
references it decodes equal the ``joint_ref`` samples published on Zenoh at the same seq; it
receives the URDF, the arm's transforms, the events and the status, on wall-clock log times."""
from __future__ import annotations

import asyncio
import json
import signal
import struct
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from drivers.zenoh import JointRefSubscriber, send_command
from runtime_helpers import free_port
from test_zenoh_e2e import start_daemon, wait_for

websockets = pytest.importorskip("websockets")
ROOT = Path(__file__).resolve().parent.parent
URDF = ROOT / "sim_backends" / "models" / "comau_smartsix.urdf"


def _config(tmp_path: Path, zport: int) -> Path:
    raw = yaml.safe_load((ROOT / "configs" / "comau_smartsix_tss.yaml").read_text())
    raw["target"]["name"] = "fox"
    raw["driver"] = {"type": "zenoh", "listen": [f"tcp/127.0.0.1:{zport}"], "congestion_control": "block"}
    raw["clock"] = "sim"
    raw["scheduler"] = {"overrun": {"max_consecutive": 0}}
    raw.pop("duration", None)
    path = tmp_path / "fox.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


async def _listen(port: int, seconds: float, during=None) -> tuple[dict, dict]:
    """Advertised channels by id and the (log time, payload) frames received per topic."""
    channels: dict[int, dict] = {}
    frames: dict[str, list[tuple[int, bytes]]] = {}
    async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"],
                                  max_size=None) as ws:
        loop = asyncio.get_running_loop()
        end = loop.time() + seconds
        acted = False
        while loop.time() < end:
            try:
                msg = await asyncio.wait_for(ws.recv(), 0.2)
            except asyncio.TimeoutError:
                msg = None
            if isinstance(msg, str):
                op = json.loads(msg)
                if op["op"] == "advertise":
                    new = [c for c in op["channels"] if c["id"] not in channels]
                    channels.update({c["id"]: c for c in new})
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                        {"id": c["id"], "channelId": c["id"]} for c in new]}))
            elif isinstance(msg, bytes) and msg[0] == 1:
                sub, log_time = struct.unpack_from("<IQ", msg, 1)
                frames.setdefault(channels[sub]["topic"], []).append((log_time, msg[13:]))
            if during is not None and not acted and loop.time() > end - seconds / 2:
                acted = True
                await loop.run_in_executor(None, during)
    return channels, frames


def test_a_foxglove_client_sees_the_published_references_the_urdf_and_the_events(tmp_path, zenoh_port, zenoh_peer):
    fport = free_port()
    proc = start_daemon(_config(tmp_path, zenoh_port), tmp_path, "--realtime", "--duration", "600",
                        "--foxglove", str(fport))
    session = zenoh_peer(connect=zenoh_port)
    try:
        refs = JointRefSubscriber(session, "fox")
        # the start's own wait (a cold cache compiles kernels first), then the view's
        assert wait_for(lambda: refs.received > 0 or proc.poll() is not None, 600), "no refs"
        assert proc.poll() is None, proc.stderr.read()
        wall_before = time.time_ns()
        channels, frames = asyncio.run(_listen(fport, 4.0, during=lambda: send_command(
            session, "fox", {"type": "stop", "id": "view"})))
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    topics = {c["topic"] for c in channels.values()}
    assert {"/fox/joint_ref", "/fox/joint_meas", "/fox/signals", "/fox/events", "/fox/status", "/tf",
            "/robot_description"} <= topics, topics
    # references: the same numbers as the Zenoh samples of the same seq
    by_seq = {r.seq: r for r in refs.refs}
    matched = 0
    for log_time, payload in frames["/fox/joint_ref"]:
        msg = json.loads(payload)
        assert msg["name"] == [f"joint_{i}" for i in range(1, 7)]
        ref = by_seq.get(msg["seq"])
        if ref is not None:
            np.testing.assert_array_equal(np.array(msg["position"]), ref.q)
            np.testing.assert_array_equal(np.array(msg["velocity"]), ref.qd)
            matched += 1
        # log times on the wall clock (a paced run), not sample time from 1970
        assert abs(log_time - wall_before) < 120e9
    assert matched >= 50, matched
    # the URDF as sent on /robot_description, the transforms of its joints
    urdf = [json.loads(p)["data"] for _, p in frames["/robot_description"]]
    assert urdf and urdf[0] == URDF.read_text()
    assert frames["/tf"] and b"link_6" in frames["/tf"][-1][1] and b"flange" in frames["/tf"][-1][1]
    # the stop command's events as foxglove.Log messages (protobuf: the text is verbatim)
    logs = b"".join(p for _, p in frames["/fox/events"])
    assert b'"type": "command_accepted"' in logs and b'"type": "safe_stop"' in logs
    assert b"SAFE STOP on the path" in logs
    status = [json.loads(p) for _, p in frames["/fox/status"]]
    assert status and "state" in status[-1]
    assert status[-1]["live_view"]["subscriptions"] >= 6 and status[-1]["live_view"]["published"] > 0
    signals = json.loads(frames["/fox/signals"][-1][1])
    assert "seq" in signals and any(k.startswith("tss") or k.startswith("psi") for k in signals), sorted(signals)


def test_the_layouts_show_what_the_view_publishes(capsys):
    """`rtcore layout`: a Foxglove layout per config (the SDK's layout model): the Comau's has the
    3D panel on /robot_description, the Quanser's none (no URDF of the closed chain); one plot per
    joint, its y range the joint's position limits, on the view's topics; the docs/ files are
    what the command writes today."""
    from rtcore.cli import main
    from rtcore.config import load_config

    for config, doc, has_3d in (("comau_smartsix_sas.yaml", "comau_smartsix.json", True),
                                ("quanser_2r_tss.yaml", "quanser_2r.json", False)):
        assert main(["layout", str(ROOT / "configs" / config)]) == 0
        text = capsys.readouterr().out.strip()
        assert text == (ROOT / "docs" / "foxglove" / doc).read_text().strip(), f"regenerate docs/foxglove/{doc}"
        panels = []

        def walk(node):
            if isinstance(node, dict):
                if node.get("type") == "panel":
                    panels.append(node)
                for v in node.values():
                    walk(v)
            elif isinstance(node, list):
                for v in node:
                    walk(v)
        walk(json.loads(text))
        target = load_config(ROOT / "configs" / config).target
        kinds = [p["panelType"] for p in panels]
        assert ("ThreeDee" in kinds) == has_3d
        plots = [p for p in panels if p["panelType"] == "Plot" and "limits" in p.get("title", "")]
        assert len(plots) == target.n
        for i, p in enumerate(plots):
            assert p["config"]["paths"][0]["value"] == f"/{target.name}/joint_ref.position[{i}]"
            assert (p["config"]["minYValue"], p["config"]["maxYValue"]) == (target.position_min[i],
                                                                          target.position_max[i])
        assert any(p["panelType"] == "Log" and p["config"]["topicToRender"] == f"/{target.name}/events"
                   for p in panels)


def test_the_log_levels_name_event_types_that_exist():
    """Every event type the view raises to a warning or an error is one the project emits (a
    misspelt name would leave a drive fault at Info)."""
    import importlib

    from foxglove.messages import LogLevel

    from rtcore.contracts.events import registered
    from rtcore.live_view import ERROR_EVENTS, WARNING_EVENTS, level_of

    for module in ("rtcore.runtime", "rtcore.loop", "drivers.zenoh.link", "drivers.can.driver", "drivers.can.recovery",
                   "planners.sas.block", "planners.tss.cartesian_block", "planners.tss.joint_block"):
        importlib.import_module(module)
    known = set(registered())
    assert ERROR_EVENTS | WARNING_EVENTS <= known, sorted((ERROR_EVENTS | WARNING_EVENTS) - known)
    assert level_of("driver_fault") == LogLevel.Error and level_of("safe_stop") == LogLevel.Warning
    assert level_of("resumed") == LogLevel.Info
