"""rtcore: real-time trajectory planning daemon and its tools.

Commands: run (the daemon), list (running robots), echo (references, events, status), send (one
command, answered), check (validate a config), plot (figures of a record), export (MCAP / CSV of a
record), filter-demo. Exit codes: 0 ok, 1 failed or command rejected, 2 bad input, 3 no daemon.
"""
from __future__ import annotations

import argparse
import importlib.util
import logging
import signal
import subprocess
import sys
from drivers import BACKENDS
from rtcore.client import DEFAULT_ENDPOINT, cmd_echo, cmd_list, cmd_send



def _version() -> str:
    try:
        from importlib.metadata import version

        return version("rtcore")
    except Exception:  # noqa: BLE001 - running from a plain checkout
        from rtcore import __version__

        return __version__


def _load(path: str | None):
    from rtcore.config import default_config_path, load_config

    return load_config(path if path else default_config_path())


def _fraction(text: str) -> float:
    x = _positive_float(text)
    if x > 1.0:
        raise argparse.ArgumentTypeError(f"must be in (0, 1] (a fraction of the joint limits), got {text}")
    return x


def _positive_float(text: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not x > 0 or x != x or x == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return x


def _positive_int(text: str) -> int:
    try:
        x = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if x < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {text}")
    return x


# -------------------------------------------------------------------------------------------
# run


def cmd_run(args) -> int:
    from rtcore.contracts.errors import DriverError
    from rtcore.config import ConfigError
    from rtcore.console import Console, summary_lines
    from rtcore.runtime import Runtime

    overrides: dict = {}
    if args.listen is not None:
        overrides["listen"] = args.listen
    if args.connect is not None:
        overrides["connect"] = args.connect
    if args.zenoh_config is not None:
        overrides["config_file"] = args.zenoh_config
    from rtcore import compile_progress

    compiling = None if args.quiet else compile_progress.install()
    try:
        cfg = _load(args.config)
        for msg in cfg.deprecations:
            print(f"rtcore: {msg}", file=sys.stderr)
        if args.program is not None:
            from rtcore.program_file import with_program

            cfg = with_program(cfg, args.program)
        if args.clock is not None:
            import dataclasses

            cfg = dataclasses.replace(cfg, clock=args.clock)
        rt = Runtime(cfg, driver=args.driver, realtime=args.realtime, duration=args.duration,
                     record_dir=args.record, record=False if args.no_record else None,
                     progress=not args.quiet and not (args.realtime or cfg.clock == "realtime"),
                     zenoh_overrides=overrides, approach=args.approach,
                     foxglove=args.foxglove)
    except ConfigError as exc:
        compile_progress.uninstall(compiling)
        print(f"rtcore: config error: {exc}", file=sys.stderr)
        return 2
    console = None
    if not args.quiet:
        console = Console(rt, heartbeat_s=1.0 if rt.paced else None, verbose=args.verbose)

    def on_signal(signum, frame):
        rt.request_exit(signal.Signals(signum).name)

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    mode = "sim" if rt.virtual else ("sim, paced" if cfg.clock == "sim" else "realtime")
    dur = f"{rt.duration:g} s" if rt.duration is not None else "until SIGINT/SIGTERM"
    if not args.quiet:
        print(f"rtcore: {cfg.source}: {cfg.target.name}, {cfg.target.n} joints, period {cfg.period * 1e3:g} ms, "
              f"{mode}, driver {rt.driver_type}, {dur}", file=sys.stderr, flush=True)

    def on_start():
        if compiling is not None:
            compiling.done()
            compile_progress.uninstall(compiling)
        if console is not None:
            console.start()
            where = f" on {', '.join(rt.link.locators())}" if rt.link is not None else ""
            print(f"rtcore: loop running{where}; Ctrl-C stops safely", file=sys.stderr, flush=True)
        if rt.live is not None:
            model = "" if rt.live.urdf is not None else " (no URDF for this target: no 3D model)"
            print(f"rtcore: live view for Foxglove on {rt.live.url()}{model}", file=sys.stderr, flush=True)

    try:
        result = rt.run(on_start=on_start)
    except DriverError as exc:
        print(f"rtcore: driver error: {exc}", file=sys.stderr)
        return 1
    finally:
        compile_progress.uninstall(compiling)
        if console is not None:
            console.stop()
        for s, h in old.items():
            signal.signal(s, h)
    if result.record is not None and args.record_format == "mcap":
        from rtcore.mcap_record import export_mcap

        mcap_path = export_mcap(result.record, result.record.with_suffix(".mcap"))
        if not args.quiet:
            print(f"rtcore: MCAP record {mcap_path}", file=sys.stderr)
    if not args.quiet:
        for line in summary_lines(result.summary, rt.events):
            print(f"rtcore: {line}", file=sys.stderr)
        if result.record is not None:
            print(f"rtcore: record {result.record}", file=sys.stderr)
    errors = result.summary.get("write_errors") or {}
    for what, why in errors.items():
        print(f"rtcore: could not write {what}: {why}", file=sys.stderr)
    if result.run_dir is not None:
        print(str(result.run_dir))
    return 1 if errors else 0


# -------------------------------------------------------------------------------------------
# check


def cmd_check(args) -> int:
    if args.kinds:
        from rtcore.contracts.registry import kinds_text

        print(kinds_text())
        return 0
    if args.config is None:
        print("rtcore check: give a config (or --kinds)", file=sys.stderr)
        return 2
    from rtcore import compile_progress
    from rtcore.contracts.kernels import interpret_from_now

    # the config is built as `run` builds it, with the kernels interpreted: nothing compiles
    if not args.compiled and interpret_from_now():
        try:
            return _check(args)
        except Exception as exc:  # noqa: BLE001 - Python arithmetic is stricter than numba's
            print(f"rtcore check: the interpreted build failed ({type(exc).__name__}: {exc}); "
                  "checking again with compiled kernels (--compiled)", file=sys.stderr)
            cmd = [sys.executable, "-c", "import sys; from rtcore.cli import main; sys.exit(main(sys.argv[1:]))",
                   "check", "--compiled", args.config]
            return subprocess.run(cmd, check=False).returncode
    with compile_progress.reporting():
        return _check(args)


def _check(args) -> int:
    from rtcore.config import ConfigError, validate_driver_params
    from rtcore.limit_guard import LimitGuard
    from rtcore.runtime import build_pipeline

    try:
        cfg = _load(args.config)
        for msg in cfg.deprecations:
            print(f"rtcore check: {msg}", file=sys.stderr)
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
    zparams = cfg.params_for_driver("zenoh") if cfg.driver_type == "zenoh" else None
    if zparams and zparams.get("ros2") not in (None, False):
        from drivers.zenoh.ros2 import Ros2Settings, topic_key, type_hash

        r2 = Ros2Settings.parse(zparams["ros2"], cfg.source, "driver.ros2")
        topics = [f"/{t.name}/joint_states"] + ([f"/{t.name}/joint_states_measured"]
                                                if r2.measured and pipeline.plant is not None else [])
        print(f"  ros2 (rmw_zenoh, {r2.distro}, domain {r2.domain}, node /{t.name}/{r2.node}, every "
              f"{r2.every} cycles): {', '.join(topics)}")
        print(f"    key {topic_key(r2.domain, topics[0], type_hash(r2.distro))}")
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


# -------------------------------------------------------------------------------------------
# warm


def cmd_warm(args) -> int:
    from rtcore.warm import warm

    return warm(args.configs or None, quiet=args.quiet, force=args.force)


# -------------------------------------------------------------------------------------------
# records


def cmd_plot(args) -> int:
    from rtcore.plot import plot_record

    for path in plot_record(args.record, args.out):
        print(path)
    return 0


def cmd_export(args) -> int:
    from pathlib import Path

    if not (args.mcap or args.csv):
        print("rtcore export: choose --mcap and/or --csv", file=sys.stderr)
        return 2
    record = Path(args.record)
    if record.is_dir():
        record = record / "record.npz"
    if args.mcap:
        from rtcore.mcap_record import export_mcap

        print(export_mcap(record, Path(args.out or record.parent) / (record.stem + ".mcap")))
    if args.csv:
        from rtcore.mcap_record import export_csv

        print(export_csv(record, Path(args.out or record.parent) / (record.stem + ".csv")))
    return 0


def cmd_filter_demo(args) -> int:
    if importlib.util.find_spec("planners.demo") is None:
        print("rtcore filter-demo: planners.demo is not available in this checkout", file=sys.stderr)
        return 1
    from planners.demo import main as demo_main

    return demo_main(args.out)


# -------------------------------------------------------------------------------------------
# parser


class _Formatter(argparse.RawDescriptionHelpFormatter):
    """Appends ``(default: X)`` to every option with a non-empty default not already named."""

    def _get_help_string(self, action):
        text = action.help or ""
        if "default" in text or action.default in (None, False, argparse.SUPPRESS) or not action.option_strings:
            return text
        d = action.default
        shown = " ".join(d) if isinstance(d, list) else d
        return f"{text} (default: {shown})"


def _verbose_parent() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(add_help=False)
    p.add_argument("-v", "--verbose", action="store_true", default=argparse.SUPPRESS,
                   help="log set-up details, events as JSON, tracebacks on errors (default: off)")
    return p


def _net_parent(client: bool) -> argparse.ArgumentParser:
    """Zenoh endpoint options: a client's (list/echo/send) or overrides of the daemon's (run)."""
    p = argparse.ArgumentParser(add_help=False)
    if client:
        p.add_argument("--connect", nargs="*", metavar="ENDPOINT",
                       help=f"Zenoh endpoints to connect to (default: {DEFAULT_ENDPOINT}, or those of "
                            "the --zenoh-config file)")
        p.add_argument("--listen", nargs="*", metavar="ENDPOINT", default=[],
                       help="Zenoh endpoints to listen on (default: none)")
    else:
        p.add_argument("--listen", nargs="*", metavar="ENDPOINT",
                       help="override the driver's Zenoh listen endpoints (default: the config's, "
                            f"else {DEFAULT_ENDPOINT})")
        p.add_argument("--connect", nargs="*", metavar="ENDPOINT",
                       help="override the driver's Zenoh connect endpoints; without --listen the daemon "
                            "joins them as a client of a cell's router, listening nowhere "
                            "(default: the config's, else none)")
    p.add_argument("--zenoh-config", metavar="FILE",
                   help="a Zenoh JSON5 config file (TLS, access control ...); rtcore still turns multicast "
                        "scouting off unless the file sets it (default: none)")
    return p


def _run_arguments(p: argparse.ArgumentParser, default_config: str) -> None:
    p.add_argument("config", nargs="?", help=f"YAML config (default: the embedded configs/{default_config})")
    p.add_argument("--program", metavar="FILE", help="a program file (a YAML list of move_l, move_c, move_j) for "
                   "the config's Cartesian block, replacing its own program (default: none)")
    p.add_argument("--duration", type=_positive_float, metavar="S",
                   help="seconds of sample time, > 0 (default: the config's; else 10 s for an unpaced "
                        "simulation and until SIGINT/SIGTERM otherwise)")
    p.add_argument("--realtime", action="store_true", help="pace a sim clock to wall time (default: off)")
    p.add_argument("--clock", choices=("sim", "realtime"),
                   help="run the config on this clock whatever its file says: sim (unpaced lockstep, unless "
                        "--realtime) or realtime (absolute deadlines) (default: the config's clock)")
    p.add_argument("--driver", choices=tuple(BACKENDS), help="override the config's driver "
                   "(default: the config's)")
    p.add_argument("--record", metavar="DIR", help="runs directory; a <stamp>/ run is created in it "
                   "(default: the config's record.dir, else runs)")
    p.add_argument("--no-record", action="store_true", help="write no record (default: write one)")
    p.add_argument("--foxglove", nargs="?", const=8765, type=int, metavar="PORT",
                   help="serve a live view to Foxglove on ws://127.0.0.1:PORT (default: off; PORT 8765 if not "
                        "given): the arm in 3D, joint references and measurements, planner signals, events, status")
    p.add_argument("--approach", nargs="?", const=0.2, type=_fraction, metavar="SCALE",
                   help="when the robot is farther than restart.tolerance from the initial position, move it "
                        "there first with the jerk filter at SCALE of the joint limits (0.2 when given without a "
                        "value; default: the config's restart.approach, else refuse such a start)")
    p.add_argument("--record-format", choices=("npz", "mcap"), default="npz",
                   help="npz, or mcap: record.npz plus record.mcap (ROS 2 JointState, TSS signals, events; "
                        "for Foxglove / PlotJuggler)")
    p.add_argument("-q", "--quiet", action="store_true",
                   help="print nothing but errors and the run directory (default: heartbeat, events, summary)")
    p.set_defaults(func=cmd_run)


def _check_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", nargs="?", help="YAML config")
    p.add_argument("--kinds", action="store_true",
                   help="list the block, plant, emulator, driver and constraint kinds a config may name "
                        "(default: check the config)")
    p.add_argument("--compiled", action="store_true",
                   help="build the config with compiled kernels, as `run` does (default: interpreted, "
                        "so a check never waits for the compiler)")
    p.set_defaults(func=cmd_check)


def _warm_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("configs", nargs="*", help="YAML configs (default: every shipped config)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress lines (default: print them)")
    p.add_argument("--force", action="store_true", help="warm again even if the cache is marked warm (default: off)")
    p.set_defaults(func=cmd_warm)


def _list_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--timeout", type=_positive_float, default=1.0, metavar="S", help="seconds to wait for answers")
    p.add_argument("--json", action="store_true", help="one JSON object per robot, one per line, for scripts (default: a table)")
    p.set_defaults(func=cmd_list)


def _echo_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("robot", help="robot name (target.name of its config; see rtcore list)")
    p.add_argument("--every", type=_positive_int, default=100, metavar="N", help="print every Nth reference (by seq)")
    p.add_argument("--count", type=int, default=0, metavar="N", help="stop after N references (default: 0 = never)")
    p.add_argument("--duration", type=_positive_float, metavar="S", help="stop after S seconds (default: never)")
    p.add_argument("--wait", type=_positive_float, default=3.0, metavar="S",
                   help="seconds to wait for the robot to appear before giving up (exit 3)")
    p.add_argument("--status", action="store_true", help="also print one line per status message (default: off)")
    p.add_argument("--csv", action="store_true",
                   help="references as CSV on stdout (header with the joint names; events/status to stderr) "
                        "(default: off)")
    p.add_argument("--no-refs", action="store_true", help="events (and status) only (default: off)")
    p.set_defaults(func=cmd_echo)


def _send_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("robot", help="robot name (see rtcore list)")
    p.add_argument("command", help='e.g. \'{"type": "speed", "factor": 0.5}\'')
    p.add_argument("--timeout", type=_positive_float, default=3.0, metavar="S",
                   help="seconds to wait for the robot and its answer")
    p.set_defaults(func=cmd_send)


def _plot_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("record", help="record.npz or its run directory")
    p.add_argument("--out", metavar="DIR", help="output directory (default: next to the record)")
    p.set_defaults(func=cmd_plot)


def _export_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("record", help="record.npz or its run directory")
    p.add_argument("--mcap", action="store_true", help="write <record>.mcap (default: off)")
    p.add_argument("--csv", action="store_true", help="write <record>.csv, one row per cycle (default: off)")
    p.add_argument("--out", metavar="DIR", help="output directory (default: next to the record)")
    p.set_defaults(func=cmd_export)


def cmd_layout(args) -> int:
    from pathlib import Path

    from rtcore.config import ConfigError
    from rtcore.contracts.kernels import interpret_from_now
    from rtcore.live_view import layout, planner_signals, robot_urdf
    from rtcore.runtime import build_pipeline

    interpret_from_now()  # the signals of the built pipeline, without compiling
    try:
        cfg = _load(args.config)
        pipeline = build_pipeline(cfg)
    except ConfigError as exc:
        print(f"rtcore layout: {exc}", file=sys.stderr)
        return 2
    text = layout(cfg.target, robot_urdf(cfg, cfg.target), planner_signals(pipeline.layout))
    if args.out:
        Path(args.out).write_text(text + "\n")
        print(args.out)
    else:
        print(text)
    return 0


def cmd_router(args) -> int:
    from drivers.zenoh.router import serve_until_signal

    return serve_until_signal(args.listen or (), args.zenoh_config)


def _router_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--listen", action="append", metavar="ENDPOINT",
                   help="an endpoint to listen on, repeatable (default tcp/127.0.0.1:7447)")
    p.add_argument("--zenoh-config", metavar="FILE", help="a Zenoh JSON5 config file, the one zenohd would take (default: none)")
    p.set_defaults(func=cmd_router)


def _layout_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", help="the config whose live view the layout shows")
    p.add_argument("--out", "-o", metavar="FILE", help="write the layout here (default: standard output)")
    p.set_defaults(func=cmd_layout)


def _filter_demo_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", default="runs", metavar="DIR", help="output directory")
    p.set_defaults(func=cmd_filter_demo)


def build_parser() -> argparse.ArgumentParser:
    from rtcore.config import DEFAULT_CONFIG

    verbose = _verbose_parent()
    parser = argparse.ArgumentParser(prog="rtcore", description=__doc__, formatter_class=_Formatter,
                                     parents=[verbose])
    parser.set_defaults(verbose=False)
    parser.add_argument("--version", action="version", version=f"rtcore {_version()}")
    sub = parser.add_subparsers(dest="cmd", metavar="COMMAND")

    def add(name: str, help_text: str, parents=()):
        return sub.add_parser(name, help=help_text, description=help_text, formatter_class=_Formatter,
                              parents=[verbose, *parents])

    _run_arguments(add("run", f"run a config (default: the embedded configs/{DEFAULT_CONFIG})",
                       [_net_parent(client=False)]), DEFAULT_CONFIG)
    _check_arguments(add("check", "validate a config without running it (includes CAN bus load)"))
    _warm_arguments(add("warm", "compile (and cache) the planner kernels of the shipped configs, or of the "
                                "configs given, so the first run starts at once"))
    _list_arguments(add("list", "list the running robots (Zenoh liveliness): state, period, pipeline, endpoints, "
                                "late cycles, config",
                        [_net_parent(client=True)]))
    _echo_arguments(add("echo", "print a robot's references and events (Zenoh)", [_net_parent(client=True)]))
    _send_arguments(add("send", "send one JSON command to rtcore/<robot>/cmd and print the answer "
                                "(exit 0 accepted, 1 rejected, 3 no daemon answered)", [_net_parent(client=True)]))
    _plot_arguments(add("plot", "PNG figures of a record (references vs bounds, TSS, timing)"))
    _export_arguments(add("export", "write a record as MCAP (ROS 2 JointState, TSS signals, events) and/or CSV"))
    _router_arguments(add("router", "a Zenoh router for a cell of robots: daemons, operator stations and ROS 2 "
                                    "machines connect to it (docs/cell.md); prints who connects and leaves"))
    _layout_arguments(add("layout", "a Foxglove layout for a config's live view (rtcore run --foxglove): "
                                    "import it in Foxglove (Layouts > Import from file)"))
    _filter_demo_arguments(add("filter-demo", "the jerk filter demo (planners.demo)"))
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.cmd is None:
        parser.print_help()
        return 0
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        return args.func(args)
    except KeyboardInterrupt:
        return 130
    except Exception as exc:  # noqa: BLE001 - a one-line error for users; -v shows the traceback
        if args.verbose:
            raise
        print(f"rtcore {args.cmd}: error: {_one_line(exc)}", file=sys.stderr)
        return 1


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    msg = text[0] if text else ""
    if isinstance(exc, FileNotFoundError) and exc.filename:
        msg = f"no such file: {exc.filename}"
    return f"{type(exc).__name__}: {msg}" if msg else type(exc).__name__


if __name__ == "__main__":
    sys.exit(main())
