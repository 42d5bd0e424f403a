"""Memory and period of a daemon under a flood of commands over Zenoh.

Starts ``rtcore run`` (configs/quanser_2r.yaml's target and pipeline, Zenoh on a free loopback
port, sim clock paced to wall time, a record in a temporary directory) in a subprocess, floods
``rtcore/<robot>/cmd`` from a real Zenoh publisher here at ``--rate`` commands/s, samples the
daemon's RSS every second, and prints the RSS curve, its growth after the warm-up, what the daemon
reported (events, drops), whether the loop kept its period (sample index against wall time,
overruns) and the percentiles of the wake-up lateness over the flood (from the record's
``lateness_ns``), and checks that the console's last lines agree with summary.json.

``--mix invalid`` (the function's default): malformed JSON, unknown types with ever new names,
bounds beyond the limits, 20 KiB payloads. ``--mix full`` (the command line's default) adds valid
``speed`` commands (one in five) and a 10 MB payload every ``--big-every`` commands.

    python benchmarks/command_flood.py                          # 10 minutes at 10^4 commands/s
    python benchmarks/command_flood.py --minutes 0.5            # a short run, with percentiles
    python benchmarks/command_flood.py --minutes 0.2 --mix invalid --rate 5000   # the tests' load

Goals: RSS growth < 20 MB over the 10-minute flood; lateness p99 <= one period (1 ms).
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from drivers.zenoh import open_session, subscribe_json  # noqa: E402

WARM_UP_S = 5.0


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def rss_mb(pid: int) -> float:
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


BIG_PAYLOAD = b"x" * 10_000_000  # made once: the sender must not be the bottleneck


def full_payloads(i: int, big_every: int) -> bytes:
    """Valid speed commands (one in five), the invalid kinds, and a 10 MB payload now and then."""
    if big_every and i % big_every == big_every - 1:
        return BIG_PAYLOAD
    if i % 5 == 4:
        return b'{"type": "speed", "factor": %s}' % (b"0.5" if i % 2 else b"1.0")
    return invalid_payloads(i - i // 5)


def invalid_payloads(i: int) -> bytes:
    kind = i % 5
    if kind == 0:
        return b'{"type": "speed", "factor": '  # malformed
    if kind == 1:
        return json.dumps({"type": f"warp{i}"}).encode()  # a new reason every time
    if kind == 2:
        return b'{"type": "bounds", "velocity": 1000}'
    if kind == 3:
        return b'{"type": "target", "q": [9, 9]}'
    return b"x" * 20_000  # beyond the 16 KiB limit


def _wait_for_status(proc: subprocess.Popen, statuses: list, timeout: float) -> None:
    """Until the daemon's first status arrives; raises if it exits or stays silent."""
    t_end = time.monotonic() + timeout
    while not statuses and time.monotonic() < t_end:
        if proc.poll() is not None:
            raise RuntimeError("daemon exited early (see its stderr)")
        time.sleep(0.05)
    if not statuses:
        raise RuntimeError(f"no status from the daemon within {timeout:g} s")


def _print_summary(out: dict, curve: list[tuple[float, float]], base: float, elapsed: float) -> None:
    print(f"flood: {out['sent']} commands in {elapsed:.1f} s ({out['rate']:.0f}/s) at a 1 kHz daemon")
    print("RSS curve (s, MB):", " ".join(f"{t:.0f}:{r:.1f}" for t, r in curve[::max(1, len(curve) // 40)]))
    print(f"RSS after {WARM_UP_S:.0f} s warm-up {base:.1f} MB, at the end {curve[-1][1]:.1f} MB: growth "
          f"{out['growth_mb']:+.2f} MB (max {out['max_growth_mb']:+.2f} MB; goal < 20 MB)")
    print(f"daemon events received: {out['events']} ({out['rejection_events']} rejection events standing for "
          f"{out['rejections_reported']} rejections, {out['drop_events']} drop events; {out['dropped']} dropped)")
    print(f"loop: {out['cycles']} cycles in {out['wall_s']:.1f} s wall ({out['cycles'] / out['wall_s']:.0f}/s), "
          f"overruns {out['overruns']}")
    lat = out.get("lateness") or {}
    if lat:
        print(f"wake-up lateness over the flood ({lat['n']} cycles): p50 {lat['p50_us']:.0f} us, p99 "
              f"{lat['p99_us']:.0f} us, p99.9 {lat['p99.9_us']:.0f} us, max {lat['max_us']:.0f} us "
              f"(goal: p99 <= 1000 us)")
    comp = out.get("compute") or {}
    if comp:
        print(f"compute per cycle over the flood: p50 {comp['p50_us']:.0f} us, p99 {comp['p99_us']:.0f} us, "
              f"p99.9 {comp['p99.9_us']:.0f} us, max {comp['max_us']:.0f} us")
    print(f"summary.json (accepted, rejected) {out.get('summary_exact')}, safe stops {out.get('summary_safe_stops')}; "
          f"console 'Commands:' line {out.get('console_commands')}: "
          f"{'agree' if out.get('console_agrees') else 'DISAGREE'}")


def percentiles_us(values_ns) -> dict:
    import numpy as np

    v = np.asarray(values_ns, dtype=np.float64) / 1e3
    if not len(v):
        return {}
    return {"p50_us": float(np.percentile(v, 50)), "p99_us": float(np.percentile(v, 99)),
            "p99.9_us": float(np.percentile(v, 99.9)), "max_us": float(v.max()), "n": int(len(v))}


def _console_counts(stderr: str) -> tuple[int, int] | None:
    import re

    m = re.search(r"Commands: (\d+) accepted, (\d+) rejected", stderr)
    return (int(m.group(1)), int(m.group(2))) if m else None


def flood(minutes: float, rate: float, robot: str = "flood", verbose: bool = True, mix: str = "invalid",
          big_every: int = 2000, priority: int | None = None) -> dict:
    port = _free_port()
    raw = yaml.safe_load((ROOT / "configs" / "quanser_2r.yaml").read_text())
    raw["target"]["name"] = robot
    raw["driver"] = {"type": "zenoh", "listen": [f"tcp/127.0.0.1:{port}"]}
    raw["scheduler"] = {"overrun": {"max_consecutive": 0}}  # report overruns, do not stop on them
    if priority is not None:  # a controller PC's set-up: the loop thread under SCHED_FIFO
        raw["clock"] = "realtime"
        raw["scheduler"]["priority"] = priority
    raw.pop("duration", None)
    with tempfile.TemporaryDirectory() as tmp:
        cfg = Path(tmp) / "flood.yaml"
        cfg.write_text(yaml.safe_dump(raw))
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        duration = minutes * 60.0 + WARM_UP_S + 30.0
        runs = Path(tmp) / "runs"
        err_path = Path(tmp) / "daemon.err"  # a file, not a pipe: a full pipe would stall the console
        with open(err_path, "w") as err_file:
            proc = subprocess.Popen([sys.executable, "-m", "rtcore.cli", "run", str(cfg), "--realtime", "--duration",
                                     str(duration), "--record", str(runs)], stdout=subprocess.PIPE,
                                    stderr=err_file, text=True, env=env, cwd=tmp)
        payload_of = (lambda i: full_payloads(i, big_every)) if mix == "full" else invalid_payloads
        session = open_session(connect=[f"tcp/127.0.0.1:{port}"])
        events: list[dict] = []
        statuses: list[dict] = []
        subscribe_json(session, robot, "events", events.append)
        subscribe_json(session, robot, "status", lambda s: statuses.append(s) if len(statuses) < 2 else
                       statuses.__setitem__(1, s))
        try:
            _wait_for_status(proc, statuses, 300.0)  # a cold numba cache takes minutes
            first = dict(statuses[0])
            t0 = time.monotonic()
            curve: list[tuple[float, float]] = [(0.0, rss_mb(proc.pid))]
            sent = 0
            key = f"rtcore/{robot}/cmd"
            batch = max(1, int(rate / 1000))  # puts per millisecond
            next_sample = 1.0
            total_s = WARM_UP_S + minutes * 60.0
            while True:
                now = time.monotonic() - t0
                if now >= total_s:
                    break
                target_sent = int(now * rate)
                while sent < target_sent:
                    for _ in range(batch):
                        session.put(key, payload_of(sent))
                        sent += 1
                if now >= next_sample:
                    curve.append((now, rss_mb(proc.pid)))
                    next_sample += 1.0
                time.sleep(0.0005)
            elapsed = time.monotonic() - t0
            time.sleep(1.5)  # the last aggregated events and a status
            last = dict(statuses[-1])
        finally:
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
            try:
                proc.communicate(timeout=60)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.communicate()
            err = err_path.read_text()
            session.close()
        summary, lateness, compute = {}, {}, {}
        for d in (p for p in runs.glob("*") if (p / "summary.json").exists()):
            import numpy as np

            summary = json.loads((d / "summary.json").read_text())
            with np.load(d / "record.npz") as z:
                late, comp = z["lateness_ns"], z["compute_ns"]
            window = slice(int(first["k"]), int(last["k"]))  # the flood's cycles
            lateness, compute = percentiles_us(late[window]), percentiles_us(comp[window])
    base = next((r for t, r in curve if t >= WARM_UP_S), curve[-1][1])
    growth = curve[-1][1] - base
    cycles = int(last["k"]) - int(first["k"])
    out = {
        "sent": sent, "rate": sent / elapsed, "curve": curve, "rss_after_warmup_mb": base,
        "rss_end_mb": curve[-1][1], "growth_mb": growth, "max_growth_mb": max(r for _, r in curve) - base,
        "events": len(events), "rejection_events": sum(e.get("type") == "command_rejected" for e in events),
        "rejections_reported": sum(e.get("count", 1) for e in events if e.get("type") == "command_rejected"),
        "drop_events": sum(e.get("type") == "commands_dropped" for e in events),
        "dropped": last.get("commands_dropped", 0), "cycles": cycles, "wall_s": elapsed + 1.5,
        "overruns": last.get("stats", {}).get("overruns"), "daemon_stderr": err[-800:],
        "lateness": lateness, "compute": compute, "summary_commands": summary.get("commands"),
        "summary_safe_stops": (summary.get("safe_stops") or {}).get("count"), "console_commands": _console_counts(err),
    }
    # the exact counts summary.json holds (its counters; older daemons have no "commands" entry)
    out["summary_exact"] = ((summary.get("events") or {}).get("command_accepted", 0),
                            sum((summary.get("rejections") or {}).values()))
    out["console_agrees"] = out["console_commands"] == out["summary_exact"]
    if verbose:
        _print_summary(out, curve, base, elapsed)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--rate", type=float, default=10000.0, help="commands per second")
    ap.add_argument("--mix", choices=("full", "invalid"), default="full",
                    help="full: valid, invalid and 10 MB payloads; invalid: invalid ones only")
    ap.add_argument("--big-every", type=int, default=2000, help="one 10 MB payload every N commands (full mix)")
    ap.add_argument("--priority", type=int, default=None,
                    help="run the daemon's loop under SCHED_FIFO at this priority (clock: realtime)")
    args = ap.parse_args(argv)
    out = flood(args.minutes, args.rate, mix=args.mix, big_every=args.big_every, priority=args.priority)
    return 0 if out["growth_mb"] < 20.0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
