"""CAN bus load of a CSP cycle (``rtcore check``, ``CanDriver.from_config``): bits per cycle of n
RPDOs (6 data bytes), one SYNC (0 bytes) and n TPDOs (6 bytes), standard 11-bit frames with
worst-case bit stuffing, over the period."""
from __future__ import annotations

from drivers.can.cia402 import PDO_BYTES

BUS_LOAD_REFUSE = 0.90
BUS_LOAD_WARN = 0.60


def frame_bits(data_bytes: int, worst_case_stuffing: bool = True) -> int:
    """Bits on the wire of a classic CAN frame with an 11-bit identifier.

    SOF 1 + id 11 + RTR 1 + IDE 1 + r0 1 + DLC 4 + data 8 d + CRC 15 + CRC delimiter 1 + ACK 2 +
    EOF 7 + intermission 3 = 47 + 8 d. Stuff bits apply to the 34 + 8 d bits from SOF to the CRC;
    the worst case is one per 4 bits after the first: floor((34 + 8 d - 1) / 4).
    """
    bits = 47 + 8 * data_bytes
    if worst_case_stuffing:
        bits += (34 + 8 * data_bytes - 1) // 4
    return bits


def bus_load(n_drives: int, period: float, bitrate: int, worst_case_stuffing: bool = True) -> dict:
    """Bus load of one CSP cycle: n RPDOs + SYNC + n TPDOs per period."""
    frames = 2 * n_drives + 1
    bits = 2 * n_drives * frame_bits(PDO_BYTES, worst_case_stuffing) + frame_bits(0, worst_case_stuffing)
    load = bits / (period * bitrate)
    return {"frames_per_cycle": frames, "bits_per_cycle": bits, "bitrate": bitrate, "period": period,
            "load": load, "worst_case_stuffing": worst_case_stuffing}


def check_bus_load(n_drives: int, period: float, bitrate: int) -> tuple[str, str]:
    """("ok" | "warn" | "refuse", message) for the worst-case load."""
    worst = bus_load(n_drives, period, bitrate, True)
    nominal = bus_load(n_drives, period, bitrate, False)
    msg = (f"CAN bus load {100 * worst['load']:.1f} % worst case ({100 * nominal['load']:.1f} % without "
           f"stuff bits): {worst['frames_per_cycle']} frames, {worst['bits_per_cycle']} bits per "
           f"{period * 1e3:g} ms cycle at {bitrate / 1e3:g} kbit/s")
    if worst["load"] > BUS_LOAD_REFUSE:
        return "refuse", msg + f" > {100 * BUS_LOAD_REFUSE:.0f} %: refused (longer period, higher bitrate or fewer drives per bus)"
    if worst["load"] > BUS_LOAD_WARN:
        return "warn", msg + f" > {100 * BUS_LOAD_WARN:.0f} %: little headroom for SDO, EMCY and retransmissions"
    return "ok", msg
