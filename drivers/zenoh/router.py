"""``rtcore router``: a Zenoh router for a cell of robots (docs/cell.md).

The Zenoh library opened in router mode (multicast scouting off, explicit endpoints, as every
rtcore session), its admin space on so that it can say who is connected. It prints each session
that connects or leaves (client, peer or router, with its link) and each robot whose daemon
comes alive or goes (the ``rtcore/<robot>/alive`` liveliness tokens). For a production cell,
``zenohd`` with the same Zenoh config file does the routing; this command is the same library
and prints what it sees.
"""
from __future__ import annotations

import json
import sys
import threading

DEFAULT_ROUTER_LISTEN = ("tcp/127.0.0.1:7447",)
POLL_S = 0.2


def _sessions(session, zid: str) -> dict[str, str]:
    """zid -> 'client tcp/...' of the sessions connected to this router (admin space)."""
    out: dict[str, str] = {}
    for reply in session.get(f"@/{zid}/router", timeout=1.0):
        if reply.ok is None:
            continue
        info = json.loads(reply.ok.payload.to_string())
        for s in info.get("sessions", []):
            links = ", ".join(link.get("dst", "?") for link in s.get("links", []))
            out[str(s.get("peer"))] = f"{s.get('whatami', '?')} {links}"
    return out


def run_router(listen=(), config_file: str | None = None, stop: threading.Event | None = None,
               out=sys.stderr) -> int:
    from drivers.zenoh.config_file import ZenohConfigError
    from drivers.zenoh.session import ZenohSettings, make_config

    import zenoh

    settings = ZenohSettings(mode="router", listen=tuple(listen) or (() if config_file else DEFAULT_ROUTER_LISTEN),
                             config={"adminspace": {"enabled": True}}, config_file=config_file)
    try:
        session = zenoh.open(make_config(settings))
    except ZenohConfigError as exc:
        print(f"rtcore router: {exc}", file=out)
        return 2
    except Exception as exc:  # zenoh.ZError: the port is taken, a bad endpoint
        print(f"rtcore router: cannot open the router (listen {list(settings.listen)}): {exc}", file=out)
        return 1
    stop = stop or threading.Event()
    zid = str(session.zid())
    print(f"rtcore router {zid} listening on {', '.join(settings.listen) or 'the endpoints of ' + str(config_file)}; "
          "Ctrl-C stops it", file=out, flush=True)

    def on_token(sample) -> None:
        robot = str(sample.key_expr).split("/")[1]
        joined = sample.kind == zenoh.SampleKind.PUT
        print(f"rtcore router: robot {robot} {'alive' if joined else 'gone'}", file=out, flush=True)

    sub = session.liveliness().declare_subscriber("rtcore/*/alive", on_token, history=True)
    known: dict[str, str] = {}
    try:
        while not stop.wait(POLL_S):
            try:
                now = _sessions(session, zid)
            except Exception:  # noqa: BLE001 - a failed look is tried again
                continue
            for z in sorted(set(now) - set(known)):
                print(f"rtcore router: + {now[z]} ({z})", file=out, flush=True)
            for z in sorted(set(known) - set(now)):
                print(f"rtcore router: - {known[z]} ({z}) left", file=out, flush=True)
            known = now
    finally:
        sub.undeclare()
        session.close()
    return 0


def serve_until_signal(listen, config_file) -> int:
    """The CLI's entry: run until SIGINT or SIGTERM."""
    import signal

    stop = threading.Event()
    old = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        return run_router(listen, config_file, stop)
    finally:
        for s, h in old.items():
            signal.signal(s, h)
