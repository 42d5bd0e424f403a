"""Operating the daemon: commands answered as queries, discovery (liveliness), echo/send/list exit
codes and messages, the console (heartbeat, events, summary), CLI options."""
from __future__ import annotations

import csv
import io
import json
import threading
import time
from pathlib import Path

import pytest

from drivers.zenoh import (MAX_COMMAND_BYTES, MAX_QUEUED_COMMANDS, ZenohLink, ZenohSettings, make_config,
                           open_session, query_command, send_command)
from rtcore.cli import build_parser, main
from rtcore.config import DEFAULT_CONFIG, load_config
from rtcore.console import Console, summary_lines
from rtcore.runtime import Runtime
from runtime_helpers import free_port, write_config

FILTER = """
period: 0.001
pipeline:
  - type: joint_filter
    params: {{waypoints: [{{q: [0.8, -0.6], dwell: 0.2}}, {{q: [-0.7, 0.9], dwell: 0.2}}]}}
driver: {{type: zenoh, listen: ["tcp/127.0.0.1:{port}"]}}
scheduler: {{overrun: {{max_consecutive: 0}}}}  # a loaded test machine must not stop the run
"""


def wait_for(pred, timeout):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.02)
    return pred()


class Daemon:
    """A paced Runtime in a thread of this process (its console writing to a buffer)."""

    def __init__(self, tmp_path: Path, robot: str = "opsbot", console: bool = False):
        self.port = free_port()
        self.endpoint = f"tcp/127.0.0.1:{self.port}"
        cfg = load_config(write_config(tmp_path, FILTER.format(port=self.port), robot=robot))
        self.rt = Runtime(cfg, realtime=True, duration=120.0, record=False, record_dir=str(tmp_path))
        self.out = io.StringIO()
        self.console = Console(self.rt, stream=self.out, heartbeat_s=0.5) if console else None
        self.result = None
        self.started = threading.Event()  # set right before cycle 0: compilation is not in the timeouts

        def run():
            if self.console is not None:
                self.console.start()
            try:
                self.result = self.rt.run(on_start=self.started.set)
            finally:
                if self.console is not None:
                    self.console.stop()

        self.thread = threading.Thread(target=run, daemon=True)

    def __enter__(self):
        self.thread.start()
        assert self.started.wait(600), "the daemon did not start"
        assert wait_for(lambda: self.rt.last_status.get("k", 0) > 50, 60), "loop did not start"
        return self

    def __exit__(self, *exc):
        self.rt.request_exit("test")
        self.thread.join(60)


def test_send_answers_accepted_rejected_unknown_and_absent(tmp_path, capsys):
    with Daemon(tmp_path) as d:
        c = ["--connect", d.endpoint]
        assert main(["send", "opsbot", '{"type": "speed", "factor": 0.5, "id": "slow"}', *c]) == 0
        out = capsys.readouterr().out
        assert "opsbot: speed (id 'slow') accepted; event" in out
        assert main(["send", "opsbot", '{"type": "speed", "factor": 3, "id": 7}', *c]) == 1
        out = capsys.readouterr().out
        assert "REJECTED: speed factor must be in (0, 1]" in out and "(id 7)" in out
        assert main(["send", "opsbot2", '{"type": "stop"}', *c, "--timeout", "0.5"]) == 3
        err = capsys.readouterr().err
        assert "no robot 'opsbot2' is running" in err and "running: opsbot" in err
        assert main(["send", "opsbot", "{not json", *c]) == 2
    absent = f"tcp/127.0.0.1:{free_port()}"
    assert main(["send", "opsbot", '{"type": "stop"}', "--connect", absent, "--timeout", "0.5"]) == 3
    assert "running: none" in capsys.readouterr().err
    # each answer names the event the loop emitted after applying the command
    accepted = [e for e in d.rt.events if e["type"] == "command_accepted" and e.get("id") == "slow"]
    rejected = [e for e in d.rt.events if e["type"] == "command_rejected" and e.get("id") == 7]
    assert len(accepted) == 1 and len(rejected) == 1
    assert accepted[0]["origin"].startswith("zenoh query from ")


def test_reply_carries_the_event_and_the_origin_put_still_works(tmp_path):
    with Daemon(tmp_path) as d:
        s = open_session(connect=[d.endpoint])
        try:
            zid = str(s.zid())
            ans = query_command(s, "opsbot", {"type": "target", "q": [0.1, 0.2], "id": "t1"}, timeout=5)
            send_command(s, "opsbot", {"type": "speed", "factor": 0.7, "id": "old-client"})
            assert wait_for(lambda: any(e.get("id") == "old-client" for e in d.rt.events), 10)
            big = query_command(s, "opsbot", b"x" * (10 * 1024 * 1024), timeout=10)
        finally:
            s.close()
    ev = next(e for e in d.rt.events if e.get("id") == "t1")
    assert ans["accepted"] is True and ans["event_seq"] == ev["seq"] and ans["k"] == ev["k"]
    assert f"zenoh query from {zid}/" in ev["origin"]
    put = next(e for e in d.rt.events if e.get("id") == "old-client")
    assert put["type"] == "command_accepted" and put["origin"] == "zenoh put"
    assert big["accepted"] is False and f"exceeds {MAX_COMMAND_BYTES}" in big["reason"]
    assert d.rt.link is None or d.result.summary["commands_dropped"] == 0


def test_a_full_command_queue_drops_counts_and_answers():
    port = free_port()
    link = ZenohLink("qbot", 2, ZenohSettings.parse({"listen": [f"tcp/127.0.0.1:{port}"]}))
    link.open()
    s = open_session(connect=[f"tcp/127.0.0.1:{port}"])
    try:
        time.sleep(0.3)
        for i in range(MAX_QUEUED_COMMANDS + 5):
            send_command(s, "qbot", {"type": "stop", "id": i})
        assert wait_for(lambda: len(link.commands) + link.dropped_commands == MAX_QUEUED_COMMANDS + 5, 10)
        ans = query_command(s, "qbot", {"type": "stop"}, timeout=3)
    finally:
        s.close()
        link.close()
    assert len([1 for c in link.commands]) == 0  # close() answered and emptied what was queued
    assert link.dropped_commands == 6
    assert ans["accepted"] is False and "queue full" in ans["reason"]


def test_list_and_echo_discover_robots(tmp_path, capsys):
    with Daemon(tmp_path) as d:
        c = ["--connect", d.endpoint]
        assert main(["list", *c]) == 0
        rows = capsys.readouterr().out.splitlines()
        assert rows[0].split()[:4] == ["ROBOT", "STATE", "T", "[s]"]
        row = next(r for r in rows if r.startswith("opsbot"))
        assert "1 ms" in row and str(tmp_path / "cfg.yaml") in row and d.endpoint in row
        t0 = time.monotonic()
        assert main(["echo", "quanser2r", *c, "--wait", "0.5"]) == 3
        assert time.monotonic() - t0 < 10
        err = capsys.readouterr().err
        assert "no robot 'quanser2r' is running" in err and "running: opsbot" in err
        assert main(["echo", "opsbot", *c, "--csv", "--every", "1", "--count", "20", "--duration", "20"]) == 0
        out = capsys.readouterr().out.splitlines()
        assert main(["echo", "opsbot", *c, "--no-refs", "--status", "--duration", "1.0"]) == 0
        status = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("status ")]
    table = list(csv.reader(out))
    assert table[0] == ["seq", "t", "flags", "q_theta1", "q_theta2", "qd_theta1", "qd_theta2",
                        "qdd_theta1", "qdd_theta2"]
    assert len(table) == 21 and all(len(r) == 9 for r in table[1:])
    seqs = [int(r[0]) for r in table[1:]]
    assert seqs == list(range(seqs[0], seqs[0] + 20))
    for r in table[1:]:
        assert float(r[1]) == pytest.approx(int(r[0]) * 1e-3)
        [float(x) for x in r[3:]]
    assert status and all(len(ln) < 200 and "state running" in ln and "{" not in ln for ln in status)
    assert main(["list", "--connect", d.endpoint, "--timeout", "0.5"]) == 3  # the daemon is gone


def test_console_heartbeat_safe_stop_and_resume(tmp_path):
    with Daemon(tmp_path, console=True) as d:
        s = open_session(connect=[d.endpoint])
        try:
            def beats():
                return [ln for ln in d.out.getvalue().splitlines() if ln.startswith("rtcore: t ") and " | " in ln]
            assert wait_for(lambda: len(beats()) >= 2, 20)  # two heartbeats
            assert query_command(s, "opsbot", {"type": "stop"}, timeout=5)["accepted"]
            assert wait_for(lambda: d.rt._state_name() == "stopped", 10)
            assert query_command(s, "opsbot", {"type": "resume"}, timeout=5)["accepted"]
            assert wait_for(lambda: any(e["type"] == "resumed" for e in d.rt.events), 20)
            time.sleep(0.3)  # the printer thread drains every 50 ms
        finally:
            s.close()
    text = d.out.getvalue()
    beats = [ln for ln in text.splitlines() if ln.startswith("rtcore: t ") and "|" in ln]
    assert len(beats) >= 2 and any("running" in b and "overruns" in b for b in beats)
    assert "SAFE STOP on the path, cause: stop command; resume with: rtcore send opsbot '{\"type\": \"resume\"}'" in text
    assert "resumed, rejoining the planned trajectory" in text
    assert "stopping to end the run (test)" in text  # the exit stop is not called a safe stop


def test_summary_is_sentences_and_a_duration_exit_is_no_safe_stop(tmp_path, capsys):
    p = write_config(tmp_path, """
period: 0.001
pipeline: [{type: joint_filter, params: {waypoints: [{q: [0.5, 0.5]}]}}]
""")
    assert main(["run", str(p), "--duration", "0.3", "--record", str(tmp_path / "runs")]) == 0
    err = capsys.readouterr().err
    summary = [ln for ln in err.splitlines() if ln.startswith("rtcore: ")]
    assert any("ended at the end of --duration after 301 cycles" in ln for ln in summary)
    assert "rtcore: There was no safe stop." in summary
    assert any("warm-up cycle" in ln and "not counted" in ln for ln in summary)
    assert not any("{" in ln for ln in summary[1:]), "summary prints dicts"
    lines = summary_lines({"robot": "r", "exit": "SIGINT", "cycles": 10, "stats": {}},
                          [{"type": "safe_stop", "t": 0.1, "reason": "10 consecutive overruns"},
                           {"type": "safe_stop", "t": 0.2, "reason": "exit: SIGINT"}])
    assert "There was 1 safe stop: t 0.100 s: 10 consecutive overruns." in lines
    # events the link could not send are said, not only counted (drivers.zenoh.link.MAX_PENDING_EVENTS)
    lines = summary_lines({"robot": "r", "exit": "SIGINT", "cycles": 10, "stats": {}, "events_dropped_by_link": 7})
    assert any(ln.startswith("7 events were not sent") for ln in lines), lines


def test_cli_help_version_defaults_and_one_line_errors(tmp_path, capsys):
    assert main([]) == 0
    assert "usage: rtcore" in capsys.readouterr().out
    with pytest.raises(SystemExit) as ex:
        main(["--version"])
    assert ex.value.code == 0 and capsys.readouterr().out.startswith("rtcore ")
    for bad in ("-1", "0", "nan"):
        with pytest.raises(SystemExit) as ex:
            main(["run", "--duration", bad])
        assert ex.value.code == 2 and "must be a finite number > 0" in capsys.readouterr().err
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "cmd")
    fmt = parser._get_formatter()
    for name, p in sub.choices.items():
        for action in p._actions:
            if action.dest in ("help",) or not action.option_strings:
                continue
            text = fmt._get_help_string(action)
            assert text and "default" in text, f"rtcore {name} {action.option_strings}: {text!r}"
    assert f"configs/{DEFAULT_CONFIG}" in sub.choices["run"].format_help()
    cfg = write_config(tmp_path, "period: 0.001\npipeline: [{type: joint_filter}]\n")
    assert main(["check", str(cfg), "-v"]) == 0  # -v after the subcommand
    capsys.readouterr()
    assert main(["plot", str(tmp_path / "missing")]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("rtcore plot: error:") and "Traceback" not in err


def test_zenoh_config_file_and_endpoint_overrides(tmp_path):
    f = tmp_path / "z.json5"
    f.write_text('{ // user file\n  listen: { endpoints: ["tcp/127.0.0.1:17001"] },\n}\n')
    cfg = make_config(ZenohSettings.parse({"config_file": str(f)}))
    assert json.loads(cfg.get_json("listen/endpoints")) == ["tcp/127.0.0.1:17001"]
    assert json.loads(cfg.get_json("scouting/multicast/enabled")) is False
    f.write_text('{ scouting: { multicast: { enabled: true } } }')
    cfg = make_config(ZenohSettings.parse({"config_file": str(f)}))
    assert json.loads(cfg.get_json("scouting/multicast/enabled")) is True  # the file's choice
    assert json.loads(cfg.get_json("listen/endpoints")) == ["tcp/127.0.0.1:7447"]
    port = free_port()
    c = load_config(write_config(tmp_path, FILTER.format(port=port)))
    rt = Runtime(c, zenoh_overrides={"listen": ["tcp/127.0.0.1:17002"], "connect": ["tcp/127.0.0.1:17003"]})
    assert rt.link.settings.listen == ("tcp/127.0.0.1:17002",)
    assert rt.link.settings.connect == ("tcp/127.0.0.1:17003",)
    f.write_text('{ listen: { endpoints: ["tcp/127.0.0.1:17004"] } }')
    rt = Runtime(c, zenoh_overrides={"config_file": str(f)})
    assert json.loads(make_config(rt.link.settings).get_json("listen/endpoints")) == ["tcp/127.0.0.1:17004"]


def test_console_sums_overrun_bursts_into_one_line():
    class FakeRuntime:
        target = type("Target", (), {"name": "r"})
        on_event = None
        want_status = False
        last_status: dict = {}

    out = io.StringIO()
    console = Console(FakeRuntime(), stream=out, heartbeat_s=None)
    for i in range(50):
        console.events.put({"type": "overrun_burst", "length": 3 + (i == 7), "start_k": 10 * i, "t": 0.01 * i})
    console.events.put({"type": "safe_stop", "t": 0.6, "reason": "10 consecutive overruns"})
    console._drain(flush=True)
    lines = out.getvalue().splitlines()
    assert len(lines) == 2
    assert lines[0] == ("rtcore: t 0.600 s: SAFE STOP, cause: 10 consecutive overruns; resume with: "
                        "rtcore send r '{\"type\": \"resume\"}'")
    assert "50 overrun bursts, 151 late cycles, longest 4" in lines[1]


def test_user_docs_cite_the_thesis_by_title_and_show_the_transcript():
    root = Path(__file__).resolve().parent.parent
    for doc in [root / "README.md", *sorted((root / "docs").glob("*.md"))]:
        text = doc.read_text()
        # no path of the machine the docs were written on (the shared notes, a worktree)
        assert "../shared" not in text and "/work/" not in text, doc.name
    readme = " ".join((root / "README.md").read_text().split())
    assert "Real-time trajectory planning for systems subject to high order kinematic" in readme
    ops = (root / "docs" / "operations.md").read_text()
    for shown in ("$ rtcore list", "accepted; event", "REJECTED", "[exit 1]", "no robot 'quanser2r' is running",
                  "[exit 3]", "SAFE STOP on the path, cause: stop command", "resumed, rejoining the planned trajectory"):
        assert shown in ops, shown


def test_heartbeat_names_what_is_subscribed():
    from rtcore.console import format_heartbeat

    st = {"t": 2.0, "state": "running", "stats": {"overruns": 3}, "subscribers": True,
          "ros2_subscribed": ["/r/joint_states"], "blocks": {"joint_tss": {"speed": 0.5, "psi": 0.41}}}
    line = format_heartbeat(st)
    assert "speed 0.50" in line and "ψ 0.410" in line and "overruns 3" in line
    assert "subscribers: joint_ref, /r/joint_states" in line
    assert "subscribers: none" in format_heartbeat({"t": 0.0, "state": "running"})


def test_a_zenoh_config_file_keeps_its_endpoints_on_client_commands(tmp_path):
    from rtcore.client import client_endpoints

    f = tmp_path / "tls.json5"
    f.write_text('{ connect: { endpoints: ["tls/127.0.0.1:17447"] } }')
    parser = build_parser()
    args = parser.parse_args(["send", "r", "{}", "--zenoh-config", str(f)])
    listen, connect = client_endpoints(args)
    assert connect == []  # left to the file
    cfg = make_config(ZenohSettings(listen=tuple(listen), connect=tuple(connect), config_file=str(f)))
    assert json.loads(cfg.get_json("connect/endpoints")) == ["tls/127.0.0.1:17447"]
    assert client_endpoints(parser.parse_args(["send", "r", "{}"]))[1] == ["tcp/127.0.0.1:7447"]
    assert client_endpoints(parser.parse_args(["send", "r", "{}", "--zenoh-config", str(f), "--connect",
                                               "tcp/127.0.0.1:1"]))[1] == ["tcp/127.0.0.1:1"]
