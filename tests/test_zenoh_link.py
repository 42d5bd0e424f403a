"""Zenoh sessions on loopback: scouting off, explicit endpoints, topics, commands in."""
from __future__ import annotations

import json
import threading
import time

import numpy as np
import pytest

from drivers.zenoh.link import MAX_COMMAND_BYTES, MAX_PENDING_EVENTS
from rtcore.contracts.errors import DriverError
from drivers.zenoh import (JointRefSubscriber, ZenohLink, ZenohSettings, make_config, open_session, send_command,
                           subscribe_json)
from rtcore.config import ConfigError
from runtime_helpers import free_port


def wait_for(pred, timeout=5.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.01)
    return pred()


def test_config_turns_scouting_off_and_passes_settings_through():
    s = ZenohSettings.parse({"connect": ["tcp/10.0.0.5:7447"],
                             "config": {"transport": {"unicast": {"max_links": 3}}}})
    cfg = make_config(s)
    assert json.loads(cfg.get_json("scouting/multicast/enabled")) is False
    assert json.loads(cfg.get_json("mode")) == "peer"
    assert json.loads(cfg.get_json("listen/endpoints")) == ["tcp/127.0.0.1:7447"]
    assert json.loads(cfg.get_json("connect/endpoints")) == ["tcp/10.0.0.5:7447"]
    assert json.loads(cfg.get_json("transport/unicast/max_links")) == 3


def test_bad_passthrough_key_is_a_config_error():
    with pytest.raises(ConfigError) as ei:
        ZenohSettings.parse({"config": {"transport": {"no_such_setting": 1}}}, "x.yaml", "driver")
    assert ei.value.key == "driver.config" and "transport/no_such_setting" in ei.value.reason


def test_link_topics_over_loopback(zenoh_port, zenoh_peer):
    link = ZenohLink("bot", 3, ZenohSettings.parse({"listen": [f"tcp/127.0.0.1:{zenoh_port}"]}), blocking=True)
    link.open()
    peer = zenoh_peer(connect=zenoh_port)
    try:
        refs = JointRefSubscriber(peer, "bot")
        events, statuses = [], []
        subscribe_json(peer, "bot", "events", events.append)
        subscribe_json(peer, "bot", "status", statuses.append)
        assert wait_for(lambda: len(list(peer.info.peers_zid())) == 1)
        time.sleep(0.2)  # subscriber declarations propagate to the publisher's session
        n_msgs = 500
        for k in range(n_msgs):
            q = np.full(3, 0.001 * k)
            link.publish_joint_ref(k, k * 1_000_000, 0, q, -q, 2 * q)
        link.publish_event({"type": "safe_stop", "k": 3})
        link.publish_status({"state": "running", "scaling": np.float64(0.5)})
        send_command(peer, "bot", {"type": "stop", "id": 1})
        assert wait_for(lambda: refs.received == n_msgs and events and statuses and link.commands)
        assert refs.lost == 0 and refs.bad == 0
        assert link.sent == n_msgs  # the driver's status reports it
        assert [r.seq for r in refs.refs] == list(range(n_msgs))
        np.testing.assert_array_equal(refs.refs[-1].qdd, np.full(3, 2 * 0.001 * (n_msgs - 1)))
        assert events == [{"type": "safe_stop", "k": 3}]
        assert statuses[0]["scaling"] == 0.5
        payload, origin, query, refused = link.commands.popleft()
        assert json.loads(payload) == {"type": "stop", "id": 1} and query is None and refused is None
        assert origin.startswith("zenoh put")
    finally:
        link.close()


def test_seq_gaps_are_counted_as_lost(zenoh_port, zenoh_peer):
    link = ZenohLink("gap", 1, ZenohSettings.parse({"listen": [f"tcp/127.0.0.1:{zenoh_port}"]}), blocking=True)
    link.open()
    peer = zenoh_peer(connect=zenoh_port)
    try:
        refs = JointRefSubscriber(peer, "gap")
        assert wait_for(lambda: len(list(peer.info.peers_zid())) == 1)
        time.sleep(0.2)
        for seq in (0, 1, 2, 5, 6, 10):
            link.publish_joint_ref(seq, 0, 0, np.zeros(1), np.zeros(1), np.zeros(1))
        assert wait_for(lambda: refs.received == 6)
        assert refs.lost == 2 + 3
    finally:
        link.close()


def test_the_settings_congestion_control_decides_and_auto_follows_the_caller():
    """drop/block in the settings win over what the runtime asks (an unpaced run blocks); auto
    takes the runtime's choice."""
    for cc, asked, blocking in [("auto", True, True), ("auto", False, False), ("drop", True, False),
                                ("block", False, True), ("drop", False, False), ("block", True, True)]:
        link = ZenohLink("cc", 1, ZenohSettings.parse({"congestion_control": cc}), blocking=asked)
        assert link.blocking is blocking, (cc, asked)


def test_a_lost_link_and_its_return_are_reported_with_the_time_it_was_down(zenoh_port, zenoh_peer):
    """A daemon connected to one peer: the peer goes away for 1.5 s or more and comes back on the
    same endpoint; the link watcher reports link_lost, then link_restored with down_s between the
    times the test saw the link down (not a rounded or made-up figure)."""
    peer_port = free_port()
    link = ZenohLink("lossy", 1, ZenohSettings.parse({"listen": [f"tcp/127.0.0.1:{zenoh_port}"],
                                                      "connect": [f"tcp/127.0.0.1:{peer_port}"]}))
    first = open_session(listen=[f"tcp/127.0.0.1:{peer_port}"])
    link.open()
    try:
        assert wait_for(lambda: link.connected is True)
        assert list(link.notices) == []
        t_close = time.monotonic()
        first.close()
        assert wait_for(lambda: len(link.notices) == 1)
        t_lost = time.monotonic()
        assert link.connected is False
        time.sleep(1.5)
        t_reopen = time.monotonic()
        zenoh_peer(listen=peer_port)
        assert wait_for(lambda: len(link.notices) == 2, timeout=10.0)
        t_back = time.monotonic()
        lost, back = link.notices
        assert lost["type"] == "link_lost" and lost["connect"] == [f"tcp/127.0.0.1:{peer_port}"]
        assert back["type"] == "link_restored" and back["connect"] == lost["connect"]
        # noticed down after the close and before t_lost, back after t_reopen and before t_back
        assert t_reopen - t_lost - 0.01 <= back["down_s"] <= t_back - t_close + 0.01, (back, t_back - t_close)
        assert link.connected is True
    finally:
        link.close()
        if not first.is_closed():
            first.close()


def test_events_waiting_behind_a_stalled_subscriber_are_bounded_and_the_rest_arrive_in_order(zenoh_port, zenoh_peer):
    """A subscriber whose callback blocks stops its session reading: the events publisher (congestion
    control BLOCK) stalls on the reply thread, and events pile up on the loop side. Exactly
    MAX_PENDING_EVENTS wait (the loop drops and counts the rest instead of growing a queue without
    end); once the subscriber reads again every event not counted as dropped arrives, in order."""
    link = ZenohLink("stall", 1, ZenohSettings.parse({"listen": [f"tcp/127.0.0.1:{zenoh_port}"]}))
    link.open()
    peer = zenoh_peer(connect=zenoh_port)
    gate = threading.Event()
    got: list[int] = []

    def slow(sample):
        gate.wait()
        got.append(json.loads(sample.payload.to_bytes())["n"])

    sub = peer.declare_subscriber("rtcore/stall/events", slow)
    pad = "x" * 4096
    published = 0

    def publish(count):
        nonlocal published
        for _ in range(count):
            link.publish_event({"type": "note", "n": published, "pad": pad})
            published += 1

    def taken_settles():
        # the reply thread blocked in put: what it has taken stops moving
        before = link._events_taken
        time.sleep(0.3)
        return link._events_taken == before

    try:
        assert wait_for(lambda: len(list(peer.info.peers_zid())) == 1)
        time.sleep(0.2)
        while True:  # fill the sockets until the reply thread blocks
            publish(500)
            if taken_settles() and link._events_taken < published:
                break
            assert published < 200_000, "the events publisher never stalled"
        assert link.events_dropped == 0
        while True:
            publish(MAX_PENDING_EVENTS + 100)
            if taken_settles():
                break
        assert link.events_dropped > 0
        while True:  # top up what the thread took while the burst ran, until it is blocked for sure
            publish(10)
            if taken_settles():
                break
        waiting = published - link.events_dropped - link._events_taken
        assert waiting == MAX_PENDING_EVENTS == 10_000  # the bound docs/runtime.md gives
        gate.set()
        assert wait_for(lambda: len(got) == published - link.events_dropped, timeout=30.0), (len(got), published)
        assert got[0] == 0 and all(a < b for a, b in zip(got, got[1:]))
    finally:
        gate.set()
        sub.undeclare()
        link.close()


def test_a_command_payload_is_taken_up_to_the_size_limit_and_refused_beyond_it(zenoh_port, zenoh_peer):
    """MAX_COMMAND_BYTES exactly is queued as it came; one byte more is refused on Zenoh's thread
    without a copy (no payload in the queue, a reason, the oversized count the status reports)."""
    link = ZenohLink("big", 1, ZenohSettings.parse({"listen": [f"tcp/127.0.0.1:{zenoh_port}"]}))
    link.open()
    peer = zenoh_peer(connect=zenoh_port)
    try:
        assert wait_for(lambda: len(list(peer.info.peers_zid())) == 1)
        time.sleep(0.2)
        edge = b'{"type": "stop", "pad": "' + b"x" * (MAX_COMMAND_BYTES - 27) + b'"}'
        assert len(edge) == MAX_COMMAND_BYTES
        send_command(peer, "big", edge)
        send_command(peer, "big", edge[:-2] + b'x"}')
        assert wait_for(lambda: len(link.commands) == 2)
        (p0, _, _, r0), (p1, _, _, r1) = link.commands
        assert p0 == edge and r0 is None
        assert p1 is None and r1 == f"payload of {MAX_COMMAND_BYTES + 1} bytes exceeds {MAX_COMMAND_BYTES}"
        assert link.oversized_commands == 1
    finally:
        link.close()


def test_a_name_held_by_a_peer_whose_info_is_not_json_is_still_refused(zenoh_port, zenoh_peer):
    """Another process holds rtcore/<robot>/alive and answers info with bytes that are not JSON:
    the name is taken whatever its info says; the start is refused as taken, endpoints unknown."""
    holder = zenoh_peer(listen=zenoh_port)
    token = holder.liveliness().declare_token("rtcore/twin/alive")
    info = holder.declare_queryable("rtcore/twin/info", lambda q: q.reply(q.key_expr, b"\xff not json"),
                                    complete=True)
    link = ZenohLink("twin", 1, ZenohSettings.parse({"listen": [f"tcp/127.0.0.1:{free_port()}"],
                                                     "connect": [f"tcp/127.0.0.1:{zenoh_port}"]}))
    try:
        with pytest.raises(DriverError, match="robot name 'twin' is taken .* at unknown endpoints"):
            link.open()
        assert link.session is None
    finally:
        link.close()
        info.undeclare()
        token.undeclare()


def test_ros2_joint_states_are_published_when_the_settings_ask_for_them(zenoh_port, zenoh_peer):
    """ros2: {} in the settings: open_ros2 makes the JointState bridge on the link's session and a
    peer subscribed to its key receives the reference; without ros2: no bridge."""
    names = ["j1", "j2"]
    signals = {"q_ref": np.array([0.25, -0.5]), "qd_ref": np.array([1.0, 2.0])}
    plain = ZenohLink("noros", 2, ZenohSettings.parse({"listen": [f"tcp/127.0.0.1:{free_port()}"]}))
    plain.open()
    try:
        assert plain.open_ros2(names, signals, False, "test") is None
    finally:
        plain.close()
    link = ZenohLink("rosbot", 2, ZenohSettings.parse({"listen": [f"tcp/127.0.0.1:{zenoh_port}"], "ros2": {}}))
    link.open()
    peer = zenoh_peer(connect=zenoh_port)
    got = []
    try:
        bridge = link.open_ros2(names, signals, False, "test")
        assert bridge is not None and link.ros2 is bridge
        peer.declare_subscriber("0/rosbot/joint_states/**", lambda s: got.append(s.payload.to_bytes()))
        assert wait_for(lambda: bridge.subscribed() == ["/rosbot/joint_states"])
        bridge.publish(0)
        assert wait_for(lambda: len(got) == 1)
        msg = bridge.reference.template  # the bytes it sent carry the signals' values
        np.testing.assert_array_equal(msg.position, signals["q_ref"])
        assert got[0] == bytes(msg.buffer)
    finally:
        link.close()


def test_setpoint_inputs_listen_on_the_configured_ros2_domain(zenoh_port, zenoh_peer):
    """ros2: {domain: 7}: a position command published on domain 7 reaches the stream; the same
    message on domain 0 (another ROS 2 network) does not."""
    from drivers.zenoh.ros2 import typestore
    from drivers.zenoh.setpoints import MULTI_ARRAY, ros2_input_key
    from rtcore.contracts.setpoints import SetpointStream, SetpointTrajectory

    link = ZenohLink("arm7", 2, ZenohSettings.parse({"listen": [f"tcp/127.0.0.1:{zenoh_port}"],
                                                     "ros2": {"domain": 7}}))
    link.open()
    peer = zenoh_peer(connect=zenoh_port)
    stream = SetpointStream(["j1", "j2"], [-1.0, -1.0], [1.0, 1.0])
    link.carry_stream(stream)
    try:
        assert wait_for(lambda: len(list(peer.info.peers_zid())) == 1)
        time.sleep(0.2)
        ts = typestore("jazzy")
        layout = ts.types["std_msgs/msg/MultiArrayLayout"](dim=[], data_offset=0)
        for domain, q in ((0, [0.3, 0.3]), (7, [0.1, -0.1])):
            msg = ts.types[MULTI_ARRAY](layout=layout, data=np.array(q))
            peer.put(ros2_input_key(domain, "arm7", "position_commands").replace("*", "RIHS01_0"),
                     bytes(ts.serialize_cdr(msg, MULTI_ARRAY)))
        assert wait_for(lambda: stream.accepted == 1)
        time.sleep(0.3)  # the domain-0 message would have arrived by now
        assert (stream.accepted, stream.rejected) == (1, 0)
        got = SetpointTrajectory(2)
        assert stream.take(got) and got.count == 1
        np.testing.assert_array_equal(got.q[0], [0.1, -0.1])
    finally:
        link.close()
