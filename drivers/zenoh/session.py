"""Zenoh session settings of a config (``zenoh:`` / ``driver:`` / a CAN driver's ``telemetry:``)
and opening sessions: peer mode, multicast scouting off, explicit endpoints, a config file's
settings winning over rtcore's defaults.
"""
from __future__ import annotations

import json
from pathlib import Path
from dataclasses import dataclass, field
from typing import Any

from rtcore.contracts.errors import ConfigError


DEFAULT_LISTEN = ("tcp/127.0.0.1:7447",)
# joint_ref travels at Zenoh's real-time priority. Zenoh's default queue of 2 batches per priority
# (each express message is its own batch) drops under a 1-2 ms scheduling stall of its TX thread;
# 16 absorbs one without blocking the loop. A config's `config:` passthrough can override it.
REAL_TIME_QUEUE_BATCHES = 16


CONNECT_RETRY = {"period_init_ms": 250, "period_max_ms": 1000, "period_increase_factor": 1.5}


@dataclass(frozen=True)
class ZenohSettings:
    mode: str = "peer"
    listen: tuple[str, ...] = DEFAULT_LISTEN
    connect: tuple[str, ...] = ()
    multicast_scouting: bool = False
    congestion_control: str = "auto"  # auto: block in an unpaced simulation, drop otherwise
    express: bool = True
    config: dict = field(default_factory=dict)
    config_file: str | None = None
    telemetry: bool = True  # for a CAN driver: open a Zenoh session for status/events/cmd
    ros2: dict | None = None  # rmw_zenoh JointState publishing (drivers/zenoh/ros2.py parses it)

    @classmethod
    def parse(cls, params: dict, source: str = "<config>", key_path: str = "zenoh") -> "ZenohSettings":

        def fail(k: str, reason: str) -> ConfigError:
            return ConfigError(source, f"{key_path}.{k}", reason)

        allowed = {"mode", "listen", "connect", "multicast_scouting", "congestion_control", "express",
                   "config", "config_file", "telemetry", "ros2"}
        for k in params:
            if k not in allowed:
                raise fail(k, f"unknown key (allowed: {', '.join(sorted(allowed))})")
        mode = params.get("mode", "peer")
        if mode not in ("peer", "client", "router"):
            raise fail("mode", f"must be peer, client or router; got {mode!r}")

        def endpoints(k: str, default: tuple[str, ...]) -> tuple[str, ...]:
            v = params.get(k, list(default))
            if v is None:
                return ()
            if isinstance(v, str):
                v = [v]
            if not isinstance(v, list) or not all(isinstance(e, str) and "/" in e for e in v):
                raise fail(k, f"expected a list of endpoints like 'tcp/127.0.0.1:7447', got {v!r}")
            return tuple(v)

        cc = params.get("congestion_control", "auto")
        if cc not in ("auto", "drop", "block"):
            raise fail("congestion_control", f"must be auto, drop or block; got {cc!r}")
        for b in ("multicast_scouting", "express", "telemetry"):
            if b in params and not isinstance(params[b], bool):
                raise fail(b, f"expected true or false, got {params[b]!r}")
        extra = params.get("config", {}) or {}
        if not isinstance(extra, dict):
            raise fail("config", "expected a mapping of Zenoh settings (passed through to zenoh.Config)")
        cfile = params.get("config_file")
        if cfile is not None and not isinstance(cfile, str):
            raise fail("config_file", f"expected a path, got {cfile!r}")
        if cfile and not Path(cfile).is_absolute() and Path(source).is_file():
            cfile = str(Path(source).resolve().parent / cfile)  # relative to the YAML file
        ros2 = params.get("ros2")
        if ros2 is False:
            ros2 = None
        if ros2 is not None:
            from drivers.zenoh.ros2 import Ros2Settings

            Ros2Settings.parse(ros2, source, f"{key_path}.ros2")  # errors name the key now, not at open
        # with a Zenoh config file, its endpoints stand unless the YAML names some; a file that
        # names none listens where rtcore does by default (loopback, never all interfaces)
        if mode == "client":
            # a client reaches the cell through a router (rtcore router, zenohd) and listens nowhere
            if params.get("listen"):
                raise fail("listen", "a client does not listen: it connects to a router (give connect, or mode: peer)")
            if not params.get("connect") and not cfile:
                raise fail("connect", "a client needs the router's endpoint, e.g. connect: [tcp/127.0.0.1:7447]")
        client = mode == "client" or _file_key(cfile, "mode") == "client"
        listen_default = () if (_file_key(cfile, "listen/endpoints") is not None or client) else DEFAULT_LISTEN
        settings = cls(mode=mode, listen=endpoints("listen", listen_default),
                       connect=endpoints("connect", ()),
                       multicast_scouting=params.get("multicast_scouting", False), congestion_control=cc,
                       express=params.get("express", True), config=dict(extra), config_file=cfile,
                       telemetry=params.get("telemetry", True), ros2=ros2)
        from drivers.zenoh.config_file import ZenohConfigError

        try:
            make_config(settings)
        except ZenohConfigError as exc:
            raise fail("config_file", str(exc)) from exc
        except Exception as exc:  # zenoh raises ZError for bad settings
            raise fail("config", f"rejected by Zenoh: {exc}") from exc
        return settings


def _file_key(cfile: str | None, key: str):
    """What a Zenoh config file sets at ``key`` (None: nothing, or unreadable: the loader says why)."""
    if not cfile:
        return None
    from drivers.zenoh.config_file import ZenohConfigError, has_key, read_json5

    try:
        doc = read_json5(cfile)
    except ZenohConfigError:
        return None
    if not has_key(doc, key):
        return None
    for part in key.split("/"):
        doc = doc[part]
    return doc


def _leaves(prefix: str, value: Any):
    if isinstance(value, dict) and value:
        for k, v in value.items():
            yield from _leaves(f"{prefix}/{k}" if prefix else str(k), v)
    else:
        yield prefix, value


def _file_layers(settings: ZenohSettings) -> tuple[dict, dict]:
    """(defaults, overrides) around a Zenoh config file: where the file is silent, rtcore's
    defaults with the mode asked for (a router's, a client's) and the quick retry; the YAML's
    endpoints over the file's."""
    from drivers.zenoh.config_file import RTCORE_DEFAULTS

    defaults = {**RTCORE_DEFAULTS, "mode": settings.mode, "connect/retry": CONNECT_RETRY}
    overrides = {k: list(v) for k, v in (("listen/endpoints", settings.listen),
                                          ("connect/endpoints", settings.connect)) if v}
    return defaults, overrides


def make_config(settings: ZenohSettings):
    """A ``zenoh.Config``: rtcore's defaults (or a ``config_file``, whose settings win over them,
    drivers.zenoh.config_file), then the passthrough leaves. Multicast scouting stays off unless the
    file turns it on; endpoints named in the YAML are added to the file's."""
    import zenoh

    if settings.config_file:
        # the user's file wins over rtcore's defaults; endpoints named in the YAML are added
        from drivers.zenoh.config_file import load_zenoh_config

        cfg = load_zenoh_config(settings.config_file, *_file_layers(settings))
    else:
        cfg = zenoh.Config()
        cfg.insert_json5("mode", json.dumps(settings.mode))
        cfg.insert_json5("scouting/multicast/enabled", json.dumps(bool(settings.multicast_scouting)))
        cfg.insert_json5("listen/endpoints", json.dumps(list(settings.listen)))
        cfg.insert_json5("connect/endpoints", json.dumps(list(settings.connect)))
        cfg.insert_json5("transport/link/tx/queue/size/real_time", json.dumps(REAL_TIME_QUEUE_BATCHES))
        if settings.connect:
            # a lost router is tried again every 0.25 s at first, never less often than every 1 s
            # (Zenoh's default backs off to 4 s): a cell lists its daemons again within ~2 s
            cfg.insert_json5("connect/retry", json.dumps(CONNECT_RETRY))
    for path, value in _leaves("", settings.config):
        if path:
            try:
                cfg.insert_json5(path, json.dumps(value))
            except Exception as exc:  # zenoh.ZError does not say which key
                raise ValueError(f"Zenoh setting {path!r}: {exc}") from exc
    return cfg


def effective_settings(settings: ZenohSettings) -> ZenohSettings:
    """The settings a session opens with: with a ``config_file``, its mode and endpoints (merged
    with the YAML's as ``make_config`` does), so that what the daemon reports (``rtcore list``) and
    watches (the link) is what Zenoh was given."""
    if not settings.config_file:
        return settings
    import dataclasses

    from drivers.zenoh.config_file import zenoh_config_dict

    doc = zenoh_config_dict(settings.config_file, *_file_layers(settings))

    def endpoints(k: str) -> tuple[str, ...]:
        v = doc.get(k, {}).get("endpoints", []) if isinstance(doc.get(k), dict) else []
        return tuple(v) if isinstance(v, list) else ()  # zenoh also takes a per-mode mapping here
    return dataclasses.replace(settings, mode=str(doc.get("mode", settings.mode)), listen=endpoints("listen"),
                               connect=endpoints("connect"))


def open_session(listen: list[str] | tuple[str, ...] = (), connect: list[str] | tuple[str, ...] = (),
                 mode: str = "peer", config: dict | None = None, config_file: str | None = None):
    """Open a Zenoh session with multicast scouting off and explicit endpoints (user helper).

    With ``config_file`` (a Zenoh JSON5 file), the given endpoints still apply when non-empty."""
    import zenoh

    return zenoh.open(make_config(ZenohSettings(mode=mode, listen=tuple(listen), connect=tuple(connect),
                                                config=dict(config or {}), config_file=config_file)))
