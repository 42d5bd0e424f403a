"""A cell on loopback: `rtcore router`, daemons in client mode through it, `rtcore list --json`
over the router, a daemon with a taken name refused (naming the first one's endpoints), an
operator command reaching one robot only, and the router killed and restarted: each daemon goes
on, reports the loss and the return, and is listed again."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from drivers.zenoh import alive_robots, send_command, subscribe_json
from runtime_helpers import free_port, write_config
from test_zenoh_e2e import start_daemon, wait_for

ROOT = Path(__file__).resolve().parent.parent
ENV = dict(os.environ, PYTHONPATH=f"{ROOT}:{ROOT / 'tests'}")

BODY = """
period: 0.002
pipeline: [{{type: joint_filter, params: {{waypoints: [{{q: [0.5, -0.5], dwell: 0.2}}, {{q: [-0.5, 0.5], dwell: 0.2}}]}}}}]
driver: {{type: zenoh, mode: client, connect: ["tcp/127.0.0.1:{router}"]}}
scheduler: {{overrun: {{max_consecutive: 0}}}}
"""


def router(port: int) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "rtcore.cli", "router", "--listen", f"tcp/127.0.0.1:{port}"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)


def listed(port: int) -> dict[str, dict]:
    out = subprocess.run([sys.executable, "-m", "rtcore.cli", "list", "--connect", f"tcp/127.0.0.1:{port}",
                          "--json", "--timeout", "1"], capture_output=True, text=True, env=ENV)
    if out.returncode != 0:
        return {}
    return {d["robot"]: d for d in (json.loads(line) for line in out.stdout.splitlines() if line.strip())}


def test_a_cell_of_daemons_on_a_router(tmp_path, zenoh_peer):
    port = free_port()
    rtr = router(port)
    daemons = {}
    try:
        time.sleep(1.0)
        for name in ("cell_a", "cell_b"):
            cfg = write_config(tmp_path, BODY.format(router=port), f"{name}.yaml", robot=name)
            (tmp_path / name).mkdir()
            daemons[name] = start_daemon(cfg, tmp_path / name, "--realtime", "--duration", "600")
        # the start's own wait (a cold cache compiles kernels), then the list's
        assert wait_for(lambda: set(listed(port)) == {"cell_a", "cell_b"}, 600), listed(port)
        info = listed(port)
        assert info["cell_a"]["endpoints"] == [f"via tcp/127.0.0.1:{port}"] and info["cell_a"]["mode"] == "client"
        assert info["cell_a"]["pipeline"] == ["joint_filter"] and "late" in info["cell_a"]
        # a second daemon named cell_a is refused, naming where the first runs
        dup = write_config(tmp_path, BODY.format(router=port), "dup.yaml", robot="cell_a")
        (tmp_path / "dup").mkdir()
        proc = start_daemon(dup, tmp_path / "dup", "--realtime", "--duration", "5", quiet=False)
        _, err = proc.communicate(timeout=120)
        assert proc.returncode != 0 and "robot name 'cell_a' is taken" in err and f"via tcp/127.0.0.1:{port}" in err
        # an operator's command through the router reaches cell_b only
        op = zenoh_peer(connect=port)
        events = {n: [] for n in daemons}
        for n in daemons:
            subscribe_json(op, n, "events", events[n].append)
        time.sleep(0.5)
        send_command(op, "cell_b", {"type": "speed", "factor": 0.5, "id": "op"})
        assert wait_for(lambda: any(e.get("id") == "op" for e in events["cell_b"]), 5)
        assert not any(e.get("id") == "op" for e in events["cell_a"])
        # the router goes away and comes back: every daemon goes on, reports both, is listed again
        rtr.send_signal(signal.SIGKILL)
        rtr.wait(timeout=10)
        time.sleep(1.5)
        assert all(p.poll() is None for p in daemons.values())
        rtr = router(port)
        t_back = time.monotonic()
        assert wait_for(lambda: set(alive_robots(op, timeout=0.3)) >= {"cell_a", "cell_b"}, 20)
        relisted = time.monotonic() - t_back   # the operator's session reconnects too
        assert set(listed(port)) == {"cell_a", "cell_b"}
        for name, p in daemons.items():
            p.send_signal(signal.SIGINT)
            _, err = p.communicate(timeout=60)
            assert p.returncode == 0, err[-800:]
            summary = json.loads(next((tmp_path / name / "runs").glob("*/summary.json")).read_text())
            counts = summary["events"]
            assert counts.get("link_lost", 0) >= 1 and counts.get("link_restored", 0) >= 1, (name, counts)
        print(f"relisted after {relisted:.2f} s")
        assert relisted < 4.0   # the router's own start is part of it
    finally:
        for p in [rtr, *daemons.values()]:
            if p.poll() is None:
                p.kill()
