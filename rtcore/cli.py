"""rtcore command-line interface: run, check, echo, send, plot, filter-demo."""
from __future__ import annotations

import argparse
import importlib.util
import json
import logging
import signal
import sys
import threading
import time


def _load(path: str | None):
    from rtcore.config import default_config_path, load_config

    return load_config(path if path else default_config_path())


def cmd_run(args) -> int:
    from drivers.base import DriverError
    from rtcore.config import ConfigError
    from rtcore.runtime import Runtime

    try:
        cfg = _load(args.config)
        rt = Runtime(cfg, driver=args.driver, realtime=args.realtime, duration=args.duration,
                     record_dir=args.record, record=False if args.no_record else None,
                     progress=not args.quiet)
    except ConfigError as exc:
        print(f"rtcore: config error: {exc}", file=sys.stderr)
        return 2

    def on_signal(signum, frame):
        rt.request_exit(signal.Signals(signum).name)

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    mode = "sim" if rt.virtual else ("sim, paced" if cfg.clock == "sim" else "realtime")
    dur = f"{rt.duration:g} s" if rt.duration is not None else "until SIGINT/SIGTERM"
    print(f"rtcore: {cfg.source}: {cfg.target.name}, {cfg.target.n} joints, period {cfg.period * 1e3:g} ms, "
          f"{mode}, driver {rt.driver_type}, {dur}", file=sys.stderr, flush=True)
    try:
        result = rt.run(on_start=lambda: print("rtcore: loop running", file=sys.stderr, flush=True))
    except DriverError as exc:
        print(f"rtcore: driver error: {exc}", file=sys.stderr)
        return 1
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    st = result.summary["stats"]
    print(f"rtcore: {result.summary['cycles']} cycles ({result.summary['sample_time_s']:.3f} s sample time) in "
          f"{result.summary['wall_s']:.2f} s wall; exit: {result.exit_reason}; final state "
          f"{result.summary['final_state']}; lateness p99 {st['lateness']['p99_us']:.1f} us, compute p99 "
          f"{st['compute']['p99_us']:.1f} us, overruns {st['overruns']}", file=sys.stderr)
    g = result.summary.get("guard") or {}
    print(f"rtcore: limit guard: {g.get('violations', 0)} references refused, {g.get('stops', 0)} safe stops"
          f" ({g.get('reason')})", file=sys.stderr)
    for name, st_block in (result.summary.get("blocks") or {}).items():
        if st_block:
            print(f"rtcore: {name} {json.dumps(st_block, sort_keys=True)}", file=sys.stderr)
    if result.summary["events"]:
        print(f"rtcore: events {json.dumps(result.summary['events'], sort_keys=True)}", file=sys.stderr)
    if result.record is not None:
        print(f"rtcore: record {result.record}", file=sys.stderr)
        print(str(result.run_dir))
    return 0


def cmd_check(args) -> int:
    from rtcore.config import ConfigError, validate_driver_params
    from rtcore.limit_guard import LimitGuard
    from rtcore.runtime import build_pipeline

    try:
        cfg = _load(args.config)
        pipeline = build_pipeline(cfg)
        LimitGuard(cfg.target, cfg.period, cfg.guard_tolerance)
        validate_driver_params(cfg, cfg.driver_type)
    except ConfigError as exc:
        print(f"rtcore check: {exc}", file=sys.stderr)
        return 2
    t = cfg.target
    print(f"{cfg.source}: target {t.name} ({t.n} joints: {', '.join(t.joint_names)}), period {cfg.period * 1e3:g} ms, "
          f"clock {cfg.clock}, driver {cfg.driver_type}")
    print(f"  pipeline: {' -> '.join(b.name for b in pipeline.blocks)} -> limit_guard"
          + (f"; plant: {pipeline.plant.name}" if pipeline.plant is not None else ""))
    print(f"  signals: {', '.join(f'{s}[{n}]' for s, _, n in pipeline.layout)}")
    status = 0
    can_params = cfg.params_for_driver("can") if (cfg.driver_type == "can" or "can" in cfg.sections) else None
    if can_params is not None:
        from drivers.can import CanSettings, check_bus_load

        key = "driver" if cfg.driver_type == "can" else "can"
        settings = CanSettings.parse(can_params, t, cfg.source, key)
        verdict, msg = check_bus_load(t.n, cfg.period, settings.bitrate)
        print(f"  {verdict.upper()}: {msg}")
        if verdict == "refuse":
            status = 1
    print("OK" if status == 0 else "REFUSED")
    return status


def _fmt_vec(v) -> str:
    return "[" + ", ".join(f"{x:+.5f}" for x in v) + "]"


def cmd_echo(args) -> int:
    from drivers.zenoh import JointRefSubscriber, open_session, subscribe_json

    session = open_session(connect=args.connect, listen=args.listen)
    lock = threading.Lock()
    count = [0]
    done = threading.Event()

    def out(line: str) -> None:
        with lock:
            print(line, flush=True)

    def on_ref(ref):
        count[0] += 1
        if (ref.seq % args.every) == 0:
            fl = "".join(c for c, b in (("S", ref.safe_stop), ("s", ref.scaled), ("L", ref.late)) if b) or "-"
            out(f"ref seq {ref.seq} t {ref.t_ns / 1e9:.3f} s flags {fl} q {_fmt_vec(ref.q)} "
                f"qd {_fmt_vec(ref.qd)} qdd {_fmt_vec(ref.qdd)}")
        if args.count and count[0] >= args.count:
            done.set()

    subs = []
    if not args.no_refs:
        subs.append(JointRefSubscriber(session, args.robot, callback=on_ref))
    subs.append(subscribe_json(session, args.robot, "events", lambda ev: out(f"event {json.dumps(ev)}")))
    if args.status:
        subs.append(subscribe_json(session, args.robot, "status", lambda st: out(f"status {json.dumps(st)}")))
    print(f"rtcore echo: rtcore/{args.robot}/* via {', '.join(args.connect) or 'listen ' + ', '.join(args.listen)}"
          f" (Ctrl-C to stop)", file=sys.stderr, flush=True)
    try:
        done.wait(args.duration if args.duration else None)
    except KeyboardInterrupt:
        pass
    finally:
        lost = subs[0].lost if not args.no_refs else 0
        for s in subs:
            (s.close if hasattr(s, "close") else s.undeclare)()
        session.close()
    if not args.no_refs:
        print(f"rtcore echo: {count[0]} references, {lost} lost (seq gaps)", file=sys.stderr)
    return 0


def cmd_send(args) -> int:
    from drivers.zenoh import open_session, send_command

    try:
        json.loads(args.command)
    except ValueError as exc:
        print(f"rtcore send: not JSON: {exc}", file=sys.stderr)
        return 2
    session = open_session(connect=args.connect, listen=[])
    time.sleep(args.wait)  # let the session reach the daemon before the put
    send_command(session, args.robot, args.command)
    time.sleep(0.1)
    session.close()
    return 0


def cmd_plot(args) -> int:
    from rtcore.plot import plot_record

    for path in plot_record(args.record, args.out):
        print(path)
    return 0


def cmd_filter_demo(args) -> int:
    if importlib.util.find_spec("planners.demo") is None:
        print("rtcore filter-demo: planners.demo is not available in this checkout", file=sys.stderr)
        return 1
    from planners.demo import main as demo_main

    return demo_main(args.out)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="rtcore", description=__doc__)
    parser.add_argument("-v", "--verbose", action="store_true", help="log events and set-up details")
    sub = parser.add_subparsers(dest="cmd", required=True)

    p = sub.add_parser("run", help="run a config (default: the embedded configs/quanser_2r.yaml)")
    p.add_argument("config", nargs="?", help="YAML config (default: embedded quanser_2r)")
    p.add_argument("--duration", type=float, help="seconds of sample time (default: config, else until a signal)")
    p.add_argument("--realtime", action="store_true", help="pace a sim clock to wall time")
    p.add_argument("--driver", choices=("zenoh", "can", "none"), help="override the config's driver")
    p.add_argument("--record", metavar="DIR", help="runs directory (a <stamp>/ run is created in it)")
    p.add_argument("--no-record", action="store_true", help="write no record")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress lines")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("check", help="validate a config without running it (includes CAN bus load)")
    p.add_argument("config")
    p.set_defaults(func=cmd_check)

    p = sub.add_parser("echo", help="print a robot's references and events (Zenoh)")
    p.add_argument("robot")
    p.add_argument("--connect", nargs="*", default=["tcp/127.0.0.1:7447"], help="endpoints to connect to")
    p.add_argument("--listen", nargs="*", default=[], help="endpoints to listen on")
    p.add_argument("--every", type=int, default=100, help="print every Nth reference (by seq)")
    p.add_argument("--count", type=int, default=0, help="stop after N references")
    p.add_argument("--duration", type=float, default=0.0, help="stop after S seconds")
    p.add_argument("--status", action="store_true", help="also print status messages")
    p.add_argument("--no-refs", action="store_true", help="events (and status) only")
    p.set_defaults(func=cmd_echo)

    p = sub.add_parser("send", help="send one JSON command to rtcore/<robot>/cmd")
    p.add_argument("robot")
    p.add_argument("command", help='e.g. \'{"type": "speed", "factor": 0.5}\'')
    p.add_argument("--connect", nargs="*", default=["tcp/127.0.0.1:7447"])
    p.add_argument("--wait", type=float, default=0.5, help="seconds to wait for the connection")
    p.set_defaults(func=cmd_send)

    p = sub.add_parser("plot", help="PNG figures of a record (references vs bounds, timing)")
    p.add_argument("record", help="record.npz or its run directory")
    p.add_argument("--out", help="output directory (default: next to the record)")
    p.set_defaults(func=cmd_plot)

    p = sub.add_parser("filter-demo", help="the jerk filter demo (planners.demo)")
    p.add_argument("--out", default="runs", help="output directory")
    p.set_defaults(func=cmd_filter_demo)

    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
