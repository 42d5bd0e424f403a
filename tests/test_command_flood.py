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
