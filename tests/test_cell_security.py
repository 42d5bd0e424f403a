"""A cell's router with per-robot access control (configs/zenoh/cell_router.json5, the shipped
template): two shipped configs' daemons on it over mutual TLS, each with its robot's certificate,
and the documented clients, each through the CLI. The operator of one robot commands it and no
other; a viewer reads every robot and commands none; a daemon's certificate commands no other
robot; sessions without a certificate of the cell's CA, or with a common name the router does not
know, get nothing."""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from rtcore.recording import load_record
from runtime_helpers import free_port
from test_security import _client_file, _rtcore, wait_for

ROOT = Path(__file__).resolve().parent.parent
ZENOH_DIR = ROOT / "configs" / "zenoh"
CELL_FILES = ("cell_router.json5", "cell_robot_comau_smartsix.json5", "cell_robot_quanser_2r.json5",
              "cell_operator_comau_smartsix.json5", "cell_viewer.json5")
ROBOTS = {"comau_smartsix": "comau_smartsix_filter.yaml", "quanser_2r": "quanser_2r.yaml"}


def test_per_robot_access_control_on_the_cell_router(tmp_path):
    import importlib.util

    zdir = tmp_path / "zenoh"
    zdir.mkdir()
    for f in CELL_FILES:
        shutil.copy(ZENOH_DIR / f, zdir / f)
    if shutil.which("openssl") is None:
        pytest.skip("the openssl command-line tool is needed to make the test certificates")
    spec = importlib.util.spec_from_file_location("make_test_certs", ZENOH_DIR / "make_test_certs.py")
    mk = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mk)
    mk.make_test_certs(zdir / "certs", identities=mk.IDENTITIES + ("intruder",))
    foreign = mk.make_test_certs(tmp_path / "foreign", identities=("operator-comau_smartsix",))
    certs, ca = zdir / "certs", zdir / "certs" / "ca.pem"
    clients = {
        "operator": zdir / "cell_operator_comau_smartsix.json5",
        "viewer": zdir / "cell_viewer.json5",
        # the quanser daemon's own certificate, used to command the other robot
        "robot_cert": zdir / "cell_robot_quanser_2r.json5",
        "anonymous": _client_file(tmp_path, "anonymous", None, None, ca),
        "foreign_ca": _client_file(tmp_path, "foreign_ca", foreign / "operator-comau_smartsix.pem",
                                   foreign / "operator-comau_smartsix.key", ca),
        "wrong_cn": _client_file(tmp_path, "wrong_cn", certs / "intruder.pem", certs / "intruder.key", ca),
    }
    endpoint = f"tls/127.0.0.1:{free_port()}"
    env = dict(os.environ, PYTHONPATH=f"{ROOT}:{ROOT / 'tests'}")
    procs: dict[str, subprocess.Popen] = {}
    logs = {name: tmp_path / f"{name}.log" for name in ("router", *ROBOTS)}
    try:
        with open(logs["router"], "w") as err:
            procs["router"] = subprocess.Popen([sys.executable, "-m", "rtcore.cli", "router", "--zenoh-config",
                                                str(zdir / "cell_router.json5"), "--listen", endpoint],
                                               stdout=subprocess.DEVNULL, stderr=err, env=env)
        for robot, config in ROBOTS.items():
            with open(logs[robot], "w") as err:
                procs[robot] = subprocess.Popen(
                    [sys.executable, "-m", "rtcore.cli", "run", str(ROOT / "configs" / config), "--realtime",
                     "--duration", "600", "--record", str(tmp_path / robot), "--zenoh-config",
                     str(zdir / f"cell_robot_{robot}.json5"), "--connect", endpoint],
                    stdout=subprocess.DEVNULL, stderr=err, env=env, cwd=tmp_path)
        for robot in ROBOTS:  # the start's own wait: a cold cache compiles kernels
            assert wait_for(lambda: "loop running" in logs[robot].read_text() or procs[robot].poll() is not None,
                            600), logs[robot].read_text()[-2000:]
            assert procs[robot].poll() is None, logs[robot].read_text()[-3000:]
        assert wait_for(lambda: logs["router"].read_text().count("alive") >= 2, 30), logs["router"].read_text()

        def client(who: str, verb: str, robot: str) -> tuple[tuple[str, str, str], subprocess.CompletedProcess]:
            net = ["--zenoh-config", str(clients[who]), "--connect", endpoint]
            if verb == "list":
                args = ["list", *net, "--json", "--timeout", "5"]
            elif verb == "echo":
                args = ["echo", robot, *net, "--count", "10", "--every", "1", "--duration", "20", "--wait", "10"]
            else:
                args = ["send", robot, json.dumps({"type": "speed", "factor": 0.5, "id": f"{who}-{robot}"}), *net,
                        "--timeout", "3"]
            return (who, verb, robot), _rtcore(*args, env=env)

        jobs = [(who, "list", "-") for who in clients]
        jobs += [(who, verb, robot) for who in clients for verb in ("echo", "send") for robot in ROBOTS]
        with ThreadPoolExecutor(max_workers=4) as pool:
            results = dict(pool.map(lambda j: client(*j), jobs))
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p in procs.values():
            try:
                p.wait(timeout=60)
            except subprocess.TimeoutExpired:
                p.kill()

    def show(key):
        r = results[key]
        return f"{key}: rc {r.returncode}\n{r.stdout[-1500:]}\n{r.stderr[-1500:]}"

    def listed(who):
        return {json.loads(line)["robot"] for line in results[(who, "list", "-")].stdout.splitlines() if line.strip()}

    # reading: the operator and the viewer see and echo every robot of the cell
    for who in ("operator", "viewer"):
        assert listed(who) == set(ROBOTS), show((who, "list", "-"))
        for robot in ROBOTS:
            assert results[(who, "echo", robot)].returncode == 0, show((who, "echo", robot))
            assert "ref seq" in results[(who, "echo", robot)].stdout, show((who, "echo", robot))
    # commanding: the operator of comau_smartsix commands it, and nothing else commands anything
    assert results[("operator", "send", "comau_smartsix")].returncode == 0, show(("operator", "send", "comau_smartsix"))
    assert "accepted" in results[("operator", "send", "comau_smartsix")].stdout
    denied = [(who, robot) for who in clients for robot in ROBOTS if (who, robot) != ("operator", "comau_smartsix")]
    for who, robot in denied:
        r = results[(who, "send", robot)]
        assert r.returncode == 3 and "accepted" not in r.stdout, show((who, "send", robot))
    # a daemon's certificate reads nothing of the others; strangers get nothing at all
    for who in ("robot_cert", "anonymous", "foreign_ca", "wrong_cn"):
        assert listed(who) <= ({"quanser_2r"} if who == "robot_cert" else set()), show((who, "list", "-"))
        for robot in ROBOTS:
            if (who, robot) != ("robot_cert", "quanser_2r"):
                assert "ref seq" not in results[(who, "echo", robot)].stdout, show((who, "echo", robot))
    # the daemons ran on and recorded exactly the one command that was allowed through
    for robot in ROBOTS:
        assert procs[robot].returncode == 0, logs[robot].read_text()[-3000:]
        rec = load_record(next((tmp_path / robot).glob("*/record.npz")))
        ids = {e.get("id"): e["type"] for e in rec["events"] if e["type"].startswith("command_")}
        assert ids == ({"operator-comau_smartsix": "command_accepted"} if robot == "comau_smartsix" else {}), (robot, ids)
    router_log = logs["router"].read_text()
    assert "robot comau_smartsix alive" in router_log and "robot quanser_2r alive" in router_log

