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
