"""A short flood of invalid commands over real Zenoh at a paced daemon (benchmarks/command_flood.py
runs the 10-minute version): memory stays flat, every rejection is accounted for in aggregated
events or as a reported drop, and the loop keeps its sample rate."""
from __future__ import annotations

from benchmarks.command_flood import flood


def test_short_flood_keeps_memory_flat_and_the_period():
    out = flood(minutes=5 / 60, rate=5000.0, robot="floodtest", verbose=False)
    assert out["sent"] >= 20_000
    # after the warm-up the daemon's RSS is flat (the old main grew by ~6 MB/s under this load)
    assert out["max_growth_mb"] < 8.0, out["curve"]
    # aggregated: far fewer events than rejections, and together with the reported drops they
    # account for (almost) every command sent (the last few may be in flight at the end)
    assert out["rejection_events"] < out["sent"] / 20
    assert out["rejections_reported"] + out["dropped"] >= 0.97 * out["sent"], out
    assert out["dropped"] == 0 or out["drop_events"] >= 1
    # the paced loop kept its sample grid against wall time (a lagging loop would fall behind)
    assert out["cycles"] >= 0.9 * 1000 * out["wall_s"] - 2000, out


def test_summary_counts_are_exact_and_the_console_agrees_after_the_ring_overflowed(tmp_path):
    """More events than the 10 000-event ring holds: the first safe stop and the exact command
    counts still reach summary.json, and the console's last lines say the same."""
    import json

    from rtcore.config import load_config
    from rtcore.console import summary_lines
    from rtcore.event_log import EVENT_RING
    from rtcore.runtime import Runtime
    from runtime_helpers import write_config

    n_speed, n_bad = 12_000, 300
    cmds = [{"at": 0.01, "cmd": {"type": "stop", "id": "first-stop"}}, {"at": 1.0, "cmd": {"type": "resume"}}]
    cmds += [{"at": round(1.1 + 0.001 * (i // 12), 3), "cmd": {"type": "speed", "factor": 0.5 + 0.5 * (i % 2)}}
             for i in range(n_speed)]
    cmds += [{"at": round(1.2 + 0.001 * i, 3), "cmd": {"type": "speed", "factor": 5}} for i in range(n_bad)]
    body = ("period: 0.001\nclock: sim\nduration: 2.5\ndriver: {type: none}\n"
            "pipeline:\n  - type: \"planners.filters.block:JointFilterBlock\"\n"
            "    params: {loop: true, waypoints: [{q: [0.3, -0.3], dwell: 0.1}, {q: [-0.3, 0.3], dwell: 0.1}]}\n"
            f"commands: {json.dumps(cmds)}\n")
    rt = Runtime(load_config(write_config(tmp_path, body)), record_dir=str(tmp_path / "runs"))
    res = rt.run()
    assert res.summary["events"]["command_accepted"] == n_speed + 2 > EVENT_RING  # the ring overflowed
    assert not any(e.get("id") == "first-stop" for e in rt.events)  # ... past the first stop
    saved = json.loads((res.run_dir / "summary.json").read_text())
    lines = summary_lines(saved, rt.events)
    assert "There was 1 safe stop: t 0.010 s: stop command." in lines, lines
    assert any(ln.startswith(f"Commands: {n_speed + 2} accepted, {n_bad} rejected") for ln in lines), lines
    def said(ls):
        return [ln for ln in ls if "safe stop" in ln or ln.startswith("Commands:")]
    assert said(summary_lines(res.summary, rt.events)) == said(lines)  # the console says what summary.json holds
    assert saved["commands"] == {"accepted": n_speed + 2, "rejected": n_bad, "dropped": 0}
    assert saved["safe_stops"]["count"] == 1 and saved["safe_stops"]["first"][0]["reason"] == "stop command"
