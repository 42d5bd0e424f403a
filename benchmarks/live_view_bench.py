"""What the live Foxglove view costs the loop: paced runs of one config without ``--foxglove``,
with it and no client, and with a client subscribed to every channel, in the same sitting
(alternating, ``--repeat`` times); prints the loop's compute p50/p99 per case (from each record's
``compute_ns``) and the ratio of each case to the run without the view.

    python benchmarks/live_view_bench.py                                  # comau_smartsix_tss, 8 s
    python benchmarks/live_view_bench.py --config configs/quanser_2r.yaml --seconds 5 --repeat 2

Goal: with no client the view costs nothing measurable (ratio ~1 within the machine's noise).
"""
from __future__ import annotations

import argparse
import asyncio
import json
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _client(port: int, stop: threading.Event, counts: dict) -> None:
    import websockets

    async def run():
        for _ in range(200):   # the daemon's server comes up after its warm-up
            try:
                ws = await websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"],
                                              max_size=None)
                break
            except OSError:
                await asyncio.sleep(0.1)
        else:
            return
        async with ws:
            while not stop.is_set():
                try:
                    msg = await asyncio.wait_for(ws.recv(), 0.2)
                except asyncio.TimeoutError:
                    continue
                if isinstance(msg, str):
                    op = json.loads(msg)
                    if op["op"] == "advertise":
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                            {"id": c["id"], "channelId": c["id"]} for c in op["channels"]]}))
                else:
                    counts["messages"] = counts.get("messages", 0) + 1

    asyncio.run(run())


def one_run(config: Path, seconds: float, case: str) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        port = _free_port()
        args = [sys.executable, "-m", "rtcore.cli", "run", str(config), "--realtime", "--driver", "none",
                "--duration", str(seconds), "--record", str(Path(tmp) / "runs"), "-q"]
        if case != "without":
            args += ["--foxglove", str(port)]
        stop, counts = threading.Event(), {}
        client = threading.Thread(target=_client, args=(port, stop, counts), daemon=True)
        if case == "client":
            client.start()
        out = subprocess.run(args, capture_output=True, text=True, env=dict(os.environ, PYTHONPATH=str(ROOT)))
        stop.set()
        if case == "client":
            client.join(timeout=5)
        if out.returncode != 0:
            raise SystemExit(f"run failed: {out.stderr[-600:]}")
        run_dir = Path(out.stdout.strip().splitlines()[-1])
        with np.load(run_dir / "record.npz") as z:
            compute = z["compute_ns"].astype(np.float64) / 1e3
    return {"p50": float(np.percentile(compute, 50)), "p99": float(np.percentile(compute, 99)),
            "n": len(compute), "messages": counts.get("messages", 0)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(ROOT / "configs" / "comau_smartsix_tss.yaml"))
    ap.add_argument("--seconds", type=float, default=8.0)
    ap.add_argument("--repeat", type=int, default=1)
    args = ap.parse_args(argv)
    cases = ("without", "no client", "client")
    results: dict[str, list[dict]] = {c: [] for c in cases}
    for _ in range(args.repeat):
        for case in cases:
            results[case].append(one_run(Path(args.config), args.seconds, case))
            time.sleep(0.5)
    base = np.median([r["p50"] for r in results["without"]])
    print(f"{Path(args.config).name}, {args.seconds:g} s paced runs x {args.repeat}: loop compute per cycle (us)")
    for case in cases:
        p50 = np.median([r["p50"] for r in results[case]])
        p99 = np.median([r["p99"] for r in results[case]])
        extra = f", {sum(r['messages'] for r in results[case])} messages received" if case == "client" else ""
        print(f"  {case:>10}: p50 {p50:7.1f}  p99 {p99:7.1f}  ratio p50 to 'without' {p50 / base:5.2f}{extra}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
