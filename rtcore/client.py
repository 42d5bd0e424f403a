"""The CLI's Zenoh client commands: ``rtcore list``, ``echo``, ``send``.

Each opens its own Zenoh session (multicast scouting off; the endpoints of ``--connect`` /
``--listen``, else those of ``--zenoh-config``, else the default loopback one), talks to the
daemons by the key expressions of docs/wire-format.md and closes it. Exit code 3: no daemon.
"""
from __future__ import annotations

import json
import sys
import threading

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
EXIT_NO_DAEMON = 3


def client_endpoints(args) -> tuple[list[str], list[str]]:
    """(listen, connect) of a client command: the options, else the --zenoh-config file's, else
    connect to the default endpoint (an empty list leaves the key to the file)."""
    connect = args.connect if args.connect is not None else ([] if args.zenoh_config else [DEFAULT_ENDPOINT])
    return list(args.listen or []), list(connect)


class BadZenohConfig(Exception):
    """The --zenoh-config file (with the endpoint options) cannot be used: exit code 2."""


def _session(args):
    from drivers.zenoh import open_session
    from drivers.zenoh.config_file import ZenohConfigError

    listen, connect = client_endpoints(args)
    try:
        return open_session(listen=listen, connect=connect, config_file=args.zenoh_config)
    except ZenohConfigError as exc:
        raise BadZenohConfig(str(exc)) from exc


def refusing_bad_configs(fn):
    """A client command that answers a bad --zenoh-config (or endpoint option) with exit code 2."""
    import functools

    @functools.wraps(fn)
    def wrapper(args) -> int:
        try:
            return fn(args)
        except BadZenohConfig as exc:
            print(f"rtcore {args.cmd}: {exc}", file=sys.stderr)
            return 2
    return wrapper


def _via(args) -> str:
    parts = []
    _, connect = client_endpoints(args)
    if connect:
        parts.append("connect " + ", ".join(connect))
    if args.listen:
        parts.append("listen " + ", ".join(args.listen))
    if args.zenoh_config:
        parts.append(f"config {args.zenoh_config}")
    return "; ".join(parts) or "no endpoints"


def _not_running(prog: str, robot: str, robots: list[str], args) -> int:
    known = ", ".join(robots) if robots else "none"
    print(f"rtcore {prog}: no robot {robot!r} is running ({_via(args)}); running: {known}", file=sys.stderr)
    return EXIT_NO_DAEMON


@refusing_bad_configs
def cmd_list(args) -> int:
    from drivers.zenoh import alive_robots, robot_info

    session = _session(args)
    try:
        robots = []
        import time

        end = time.monotonic() + args.timeout
        while not robots and time.monotonic() < end:  # the session may still be connecting
            robots = alive_robots(session, timeout=min(0.5, args.timeout))
        if not robots:
            print(f"rtcore list: no rtcore daemon answered within {args.timeout:g} s ({_via(args)})", file=sys.stderr)
            return EXIT_NO_DAEMON
        infos = {robot: robot_info(session, robot, timeout=args.timeout) or {} for robot in robots}
        if args.json:
            for robot, info in infos.items():
                print(json.dumps({"robot": robot, **info}, sort_keys=True))
            return 0
        rows = [("ROBOT", "STATE", "T [s]", "PERIOD", "PIPELINE", "LATE", "ENDPOINTS", "DRIVER", "CONFIG")]
        for robot, info in infos.items():
            rows.append((robot, str(info.get("state", "?")) + (f" (exiting: {info['exiting']})"
                                                                if info.get("exiting") else ""),
                         f"{info['t']:.3f}" if isinstance(info.get("t"), (int, float)) else "?",
                         f"{info['period'] * 1e3:g} ms" if info.get("period") else "?",
                         "+".join(info.get("pipeline") or []) or "?", str(info.get("late", "?")),
                         ", ".join(info.get("endpoints") or []) or "-",
                         str(info.get("driver", "?")), str(info.get("config", "?"))))
        widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
        for r in rows:
            print("  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip())
        return 0
    finally:
        session.close()


def _fmt_vec(v) -> str:
    return "[" + ", ".join(f"{x:+.5f}" for x in v) + "]"


def status_line(st: dict) -> str:
    """``echo --status``: one compact line per status message."""
    from rtcore.console import speed_and_psi

    stats = st.get("stats") or {}
    speed, psi = speed_and_psi(st)
    cols = [f"t {st.get('t', 0.0):.3f}", f"state {st.get('state')}"]
    if speed is not None:
        cols.append(f"speed {speed:.2f}")
    if psi is not None:
        cols.append(f"psi {psi:.3f}")
    cols.append(f"overruns {stats.get('overruns', 0)}")
    for which in ("lateness", "compute"):
        p = stats.get(which) or {}
        cols.append(f"{which} p99 {p.get('p99_us', 0.0):.0f} us")
    g = st.get("guard") or {}
    cols.append(f"refused {g.get('violations', 0)}")
    cols.append(f"cmds dropped {st.get('commands_dropped', 0)}")
    if st.get("fault"):
        cols.append(f"fault {st['fault']}")
    return "status " + " | ".join(cols)


@refusing_bad_configs
def cmd_echo(args) -> int:
    import zenoh

    from drivers.zenoh import JointRefSubscriber, robot_info, subscribe_json, wait_for_robot

    session = _session(args)
    try:
        found, robots = wait_for_robot(session, args.robot, args.wait)
        if not found:
            return _not_running("echo", args.robot, robots, args)
        info = robot_info(session, args.robot) or {}
        lock = threading.Lock()
        count = [0]
        done = threading.Event()
        gone = [False]
        out_stream = sys.stdout

        def out(line: str, stream=None) -> None:
            with lock:
                print(line, file=stream or out_stream, flush=True)

        if args.csv:
            names = info.get("joints") or []
            cols = ["seq", "t", "flags"] + [f"{p}_{n}" for p in ("q", "qd", "qdd") for n in names]
            out(",".join(cols))

        def on_ref(ref):
            if args.count and count[0] >= args.count:
                return
            count[0] += 1
            if (ref.seq % args.every) == 0:
                if args.csv:
                    vals = [f"{x:.17g}" for x in (*ref.q, *ref.qd, *ref.qdd)]
                    out(",".join([str(ref.seq), f"{ref.t_ns / 1e9:.9f}", str(ref.flags), *vals]))
                else:
                    fl = "".join(c for c, b in (("S", ref.safe_stop), ("s", ref.scaled), ("L", ref.late)) if b) or "-"
                    out(f"ref seq {ref.seq} t {ref.t_ns / 1e9:.3f} s flags {fl} q {_fmt_vec(ref.q)} "
                        f"qd {_fmt_vec(ref.qd)} qdd {_fmt_vec(ref.qdd)}")
            if args.count and count[0] >= args.count:
                done.set()

        def on_alive(sample):
            if sample.kind == zenoh.SampleKind.DELETE:
                gone[0] = True
                done.set()

        print(f"rtcore echo: {args.robot} ({info.get('config', '?')}, period "
              f"{(info.get('period') or 0) * 1e3:g} ms, state {info.get('state', '?')}) via {_via(args)}"
              f" (Ctrl-C to stop)", file=sys.stderr, flush=True)
        subs = []
        if not args.no_refs:
            subs.append(JointRefSubscriber(session, args.robot, callback=on_ref))
        ev_stream = sys.stderr if args.csv else None
        subs.append(subscribe_json(session, args.robot, "events",
                                   lambda ev: out(f"event {json.dumps(ev)}", ev_stream)))
        if args.status:
            subs.append(subscribe_json(session, args.robot, "status", lambda st: out(status_line(st), ev_stream)))
        subs.append(session.liveliness().declare_subscriber(f"rtcore/{args.robot}/alive", on_alive))
        try:
            done.wait(args.duration if args.duration else None)
        except KeyboardInterrupt:
            pass
        finally:
            lost = subs[0].lost if not args.no_refs else 0
            for s in subs:
                (s.close if hasattr(s, "close") else s.undeclare)()
        if gone[0]:
            print(f"rtcore echo: {args.robot} stopped (its liveliness token went away)", file=sys.stderr)
        if not args.no_refs:
            print(f"rtcore echo: {count[0]} references, {lost} lost (seq gaps)", file=sys.stderr)
        return 0
    finally:
        session.close()


def _not_a_command(text: str) -> str | None:
    """Why ``text`` cannot be a command, checked before any session is opened (exit code 2)."""
    try:
        obj = json.loads(text)
    except ValueError as exc:
        return f"not JSON: {exc}"
    if not isinstance(obj, dict):
        kind = {list: "an array", str: "a string", bool: "a boolean", type(None): "null"}.get(type(obj), "a number")
        return f"a command is a JSON object like '{{\"type\": \"stop\"}}', got {kind}"
    cid = obj.get("id")
    if isinstance(cid, int) and not isinstance(cid, bool) and abs(cid) >= 2**53:
        return (f"id {cid} is beyond 2^53: it would not survive a JSON round trip (a double); "
                "use a smaller integer or a string")
    return None


@refusing_bad_configs
def cmd_send(args) -> int:
    from drivers.zenoh import query_command, wait_for_robot

    reason = _not_a_command(args.command)
    if reason is not None:
        print(f"rtcore send: {reason}", file=sys.stderr)
        return 2
    session = _session(args)
    try:
        found, robots = wait_for_robot(session, args.robot, args.timeout)
        if not found:
            return _not_running("send", args.robot, robots, args)
        answer = query_command(session, args.robot, args.command, timeout=args.timeout)
    finally:
        session.close()
    if answer is None:
        print(f"rtcore send: {args.robot} did not answer within {args.timeout:g} s", file=sys.stderr)
        return EXIT_NO_DAEMON
    what = answer.get("command") or "command"
    ident = f" (id {answer['id']!r})" if answer.get("id") is not None else ""
    where = f"event {answer.get('event_seq')} at t {answer.get('t', 0.0):.3f} s"
    if answer.get("accepted"):
        print(f"{args.robot}: {what}{ident} accepted; {where}")
        return 0
    print(f"{args.robot}: {what}{ident} REJECTED: {answer.get('reason')}; {where}")
    return 1
