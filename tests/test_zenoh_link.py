"""Zenoh sessions on loopback: scouting off, explicit endpoints, topics, commands in."""
from __future__ import annotations

import json
import time

import numpy as np
import pytest

from drivers.zenoh import (JointRefSubscriber, ZenohLink, ZenohSettings, make_config, send_command,
                           subscribe_json)
from rtcore.config import ConfigError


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
