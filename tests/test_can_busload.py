"""CAN bus load: frame sizes from the CAN 2.0A frame format, verdicts at 60 % / 90 %."""
from __future__ import annotations

import pytest

from drivers.can import bus_load, check_bus_load, frame_bits


def test_frame_bits_match_the_can_frame_format():
    # classic 11-bit frame, 3-bit intermission included: 8 data bytes = 111 bits nominal,
    # 135 with worst-case stuffing (24 stuff bits over the 98 stuffable bits)
    assert frame_bits(8, worst_case_stuffing=False) == 111
    assert frame_bits(8) == 135
    assert frame_bits(0, worst_case_stuffing=False) == 47
    assert frame_bits(0) == 55


def test_csp_cycle_frames_and_load():
    b = bus_load(6, 0.001, 1_000_000)
    assert b["frames_per_cycle"] == 13  # 6 RPDO + SYNC + 6 TPDO
    assert b["bits_per_cycle"] == 12 * frame_bits(6) + frame_bits(0)
    assert b["load"] == pytest.approx(b["bits_per_cycle"] / 1000.0)


@pytest.mark.parametrize("n, period, bitrate, verdict", [
    (6, 0.001, 1_000_000, "refuse"),  # 6-axis arm at 1 kHz: over the limit
    (6, 0.002, 1_000_000, "warn"),
    (6, 0.004, 1_000_000, "ok"),
    (2, 0.001, 1_000_000, "ok"),
    (2, 0.001, 500_000, "refuse"),
    (3, 0.002, 500_000, "warn"),
    (1, 0.001, 500_000, "ok"),
])
def test_verdicts(n, period, bitrate, verdict):
    got, msg = check_bus_load(n, period, bitrate)
    assert got == verdict, msg
    load = bus_load(n, period, bitrate)["load"]
    assert (load > 0.9) == (verdict == "refuse") and (0.6 < load <= 0.9) == (verdict == "warn")
