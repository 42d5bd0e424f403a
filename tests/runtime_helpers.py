"""Shared helpers of the runtime, Zenoh and CAN tests (not a test module)."""
from __future__ import annotations

import socket
import textwrap
from pathlib import Path

QUANSER_TARGET = """
target:
  name: {name}
  joints:
    - {{name: theta1, position: [-1.5, 1.5], velocity: 6.0, acceleration: 70.0, jerk: 3000.0}}
    - {{name: theta2, position: [-1.5, 1.5], velocity: [-4.0, 6.0], acceleration: [-50.0, 70.0], jerk: [-2000.0, 3000.0]}}
"""


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def write_config(tmp_path: Path, body: str, name: str = "cfg.yaml", robot: str = "testbot") -> Path:
    """A config file: the Quanser-like target, ``body``, and the test blocks' module allowed."""
    body = textwrap.dedent(body)
    allow = "" if "allowed_modules" in body else "allowed_modules: [runtime_blocks]\n"
    text = QUANSER_TARGET.format(name=robot) + allow + body
    path = tmp_path / name
    path.write_text(text)
    return path


def vcan_available(name: str = "vcan0") -> bool:
    return Path(f"/sys/class/net/{name}").exists()


VCAN_SKIP_REASON = ("no SocketCAN vcan0 on this machine (no vcan kernel module); on a controller PC: "
                    "modprobe vcan; ip link add dev vcan0 type vcan; ip link set up vcan0")


def loadable_config(path, tmp_path):
    """A shipped config as a file that loads here: the secure one's Zenoh files name certificates
    that are made, not shipped, so test-only ones are made next to a copy of it (openssl)."""
    import importlib.util
    import shutil
    from pathlib import Path

    import pytest

    path = Path(path)
    if path.name != "quanser_2r_secure.yaml":
        return path
    if shutil.which("openssl") is None:
        pytest.skip("the openssl command-line tool is needed to make the test certificates")
    root = path.resolve().parent.parent
    if not (tmp_path / "zenoh").exists():
        shutil.copytree(root / "configs" / "zenoh", tmp_path / "zenoh", ignore=shutil.ignore_patterns("certs"))
        spec = importlib.util.spec_from_file_location("mk", root / "configs" / "zenoh" / "make_test_certs.py")
        mk = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mk)
        mk.make_test_certs(tmp_path / "zenoh" / "certs")
    return Path(shutil.copy(path, tmp_path / path.name))


def sdk_env() -> dict:
    """The environment of a zenoh-ros2-sdk client process (tests/ros2_*.py): the repository on its
    path, multicast scouting off, a loopback listener."""
    import os

    root = Path(__file__).resolve().parent.parent
    return dict(os.environ, PYTHONPATH=f"{root}:{root / 'tests'}",
                ZENOH_CONFIG_OVERRIDE='scouting/multicast/enabled=false;listen/endpoints=["tcp/127.0.0.1:0"]')


def ros2_topics(port: int, seconds: float) -> dict[str, list[str]]:
    """The ROS 2 graph's topics and their types, as a node connected to ``port`` sees them after
    ``seconds`` (what `ros2 topic list -t` would print)."""
    import json
    import subprocess
    import sys

    script = Path(__file__).resolve().parent / "ros2_sdk_client.py"
    graph = subprocess.run([sys.executable, str(script), str(port), str(seconds)], capture_output=True, text=True,
                           env=sdk_env(), timeout=120)
    assert graph.returncode == 0, graph.stderr[-3000:]
    return {name: types for name, types in json.loads(graph.stdout.strip().splitlines()[-1])["topics"]}
