"""Zenoh driver: joint references, status, events and commands on ``rtcore/<robot>/...``.

Keys: ``joint_ref`` (binary, every cycle), ``status`` (JSON, about 10 Hz), ``events`` (JSON, one
per event), ``cmd`` (JSON commands in: a queryable that answers each command once the loop has
applied it; a plain put is still accepted, unanswered), ``info`` (queryable: config, period,
state, endpoints) and the liveliness token ``alive`` (discovery: ``rtcore list``). The ``joint_ref`` payload (docs/wire-format.md) is
little-endian::

    0  4s  magic b"RTJR"      4  u16 version = 1     6  u16 n joints
    8  u64 seq (0, 1, 2 ... one per cycle)           16 i64 sample time, ns since run start
    24 u32 flags (bit 0 safe stop, bit 1 scaled, bit 2 late/overrun)   28 u32 reserved
    32 f64[n] q, then f64[n] qdot, then f64[n] qddot          size 32 + 24 n

Sessions are peer mode with multicast scouting off and explicit endpoints (default: listen on
``tcp/127.0.0.1:7447``); a config can set ``mode``, ``connect`` (routers), and pass any Zenoh
setting (TLS, access control) through ``config:`` or ``config_file:``.

Modules: ``wire`` (the payload, key expressions), ``session`` (settings, opening sessions),
``link`` (``ZenohLink``), ``driver`` (``ZenohDriver``), ``client`` (helpers for users and tests);
the names below are the package's API. Zenoh config files: ``drivers.zenoh.config_file``.
"""
from __future__ import annotations

from drivers.zenoh.client import (JointRefSubscriber, alive_robots, query_command, robot_info, send_command,
                                  subscribe_json, wait_for_robot)
from drivers.zenoh.driver import ZenohDriver
from drivers.zenoh.link import MAX_COMMAND_BYTES, MAX_QUEUED_COMMANDS, ZenohLink, command_reply
from drivers.zenoh.session import DEFAULT_LISTEN, REAL_TIME_QUEUE_BATCHES, ZenohSettings, make_config, open_session
from drivers.zenoh.wire import (HEADER, HEADER_SIZE, MAGIC, VERSION, JointRef, JointRefEncoder, decode_joint_ref,
                                joint_ref_size, key)
from rtcore.contracts.vocabulary import FLAG_LATE, FLAG_SAFE_STOP, FLAG_SCALED

__all__ = ["DEFAULT_LISTEN", "FLAG_LATE", "FLAG_SAFE_STOP", "FLAG_SCALED", "HEADER", "HEADER_SIZE", "MAGIC",
           "MAX_COMMAND_BYTES", "MAX_QUEUED_COMMANDS", "REAL_TIME_QUEUE_BATCHES", "VERSION", "JointRef",
           "JointRefEncoder", "JointRefSubscriber", "ZenohDriver", "ZenohLink", "ZenohSettings", "alive_robots",
           "command_reply", "decode_joint_ref", "joint_ref_size", "key", "make_config", "open_session",
           "query_command", "robot_info", "send_command", "subscribe_json", "wait_for_robot"]
