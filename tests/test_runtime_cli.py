"""The rtcore CLI: check (exit codes, bus load), plot, echo, send, filter-demo."""
from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np
import pytest

from drivers.zenoh import ZenohLink, ZenohSettings
from rtcore.cli import main
from runtime_helpers import free_port, write_config

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.parametrize("name", ["quanser_2r.yaml", "comau_smartsix_filter.yaml", "quanser_2r_can.yaml"])
def test_check_accepts_the_shipped_configs(name, capsys):
    assert main(["check", str(ROOT / "configs" / name)]) == 0
    out = capsys.readouterr().out
    assert out.strip().endswith("OK") and "joint_filter -> limit_guard" in out
    if "can" in name:
        assert "CAN bus load 51.5 % worst case" in out


def test_check_refuses_a_can_bus_above_90_percent(tmp_path, capsys):
    six = "\n".join(f"    - {{name: j{i}, position: [-1, 1], velocity: 1, acceleration: 10, jerk: 100}}" for i in range(6))
    for period, code, verdict in ((0.001, 1, "REFUSE"), (0.002, 0, "WARN"), (0.004, 0, "OK")):
        p = tmp_path / f"six{period}.yaml"
        p.write_text(f"target:\n  name: six\n  joints:\n{six}\nperiod: {period}\n"
                     "pipeline: [{type: joint_filter}]\n"
                     "driver: {type: can, channel: six, telemetry: false}\n")
        assert main(["check", str(p)]) == code
        assert f"  {verdict}: CAN bus load" in capsys.readouterr().out


def test_check_reports_file_key_and_reason(tmp_path, capsys):
    p = write_config(tmp_path, """
period: 0.001
pipeline:
  - {type: joint_filter, params: {bounds_scale: 3}}
""")
    assert main(["check", str(p)]) == 2
    err = capsys.readouterr().err
    assert f"{p}: pipeline[0].params.bounds_scale: must be in (0, 1], got 3" in err


def test_run_and_plot(tmp_path, capsys):
    p = write_config(tmp_path, """
period: 0.001
pipeline: [{type: joint_filter, params: {waypoints: [{q: [0.5, 0.5]}]}}]
""")
    assert main(["run", str(p), "--duration", "0.3", "--record", str(tmp_path / "runs"), "-q"]) == 0
    run_dir = Path(capsys.readouterr().out.strip().splitlines()[-1])
    assert (run_dir / "record.npz").exists() and (run_dir / "summary.json").exists()
    assert main(["plot", str(run_dir)]) == 0
    pngs = capsys.readouterr().out.split()
    assert {Path(x).name for x in pngs} == {"joint_0_theta1.png", "joint_1_theta2.png", "timing.png"}
    for x in pngs:
        assert Path(x).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_echo_prints_decoded_references_and_events(capsys):
    port = free_port()
    link = ZenohLink("echo", 2, ZenohSettings.parse({"listen": [f"tcp/127.0.0.1:{port}"]}), blocking=True)
    link.open()
    link.announce()  # what the runtime does when its loop starts: echo waits for the token
    stop = threading.Event()

    def publish():
        k = 0
        while not stop.is_set():
            link.publish_joint_ref(k, k * 1_000_000, 1 if k % 2 else 0, np.array([0.25, -0.5]), np.zeros(2), np.zeros(2))
            if k % 50 == 0:
                link.publish_event({"type": "safe_stop", "k": k})
            k += 1
            time.sleep(0.001)

    th = threading.Thread(target=publish)
    th.start()
    try:
        assert main(["echo", "echo", "--connect", f"tcp/127.0.0.1:{port}", "--every", "1", "--count", "200",
                     "--duration", "20"]) == 0
    finally:
        stop.set()
        th.join()
        link.close()
    out = capsys.readouterr()
    lines = [ln for ln in out.out.splitlines() if ln.startswith("ref ")]
    assert len(lines) >= 150 and "q [+0.25000, -0.50000]" in lines[-1]
    assert any(ln.startswith('event {"type": "safe_stop"') for ln in out.out.splitlines())
    assert "0 lost" in out.err


def test_filter_demo_runs_the_seed_scenarios(tmp_path, capsys):
    """``rtcore filter-demo`` runs the chapter-1 scenarios (about 5 s) and writes one figure each."""
    from planners.demo import seed_scenarios

    assert main(["filter-demo", "--out", str(tmp_path)]) == 0
    names = {sc.name for sc in seed_scenarios()}
    figures = {p.stem for p in (tmp_path / "filter_demo").glob("*.png")}
    assert names and figures == names
    assert all((tmp_path / "filter_demo" / f"{n}.png").stat().st_size > 10_000 for n in names)
    out = capsys.readouterr().out
    assert out.count("settling samples per reference segment") >= len(names)
