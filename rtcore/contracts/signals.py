"""The signal bank: every signal of a pipeline is a view of one float64 array (rtcore.pipeline).

A kernel that reads or writes several signals takes the bank and a table of slots ([offset,
length] per signal) instead of one array per signal: numba unboxes every array argument on every
call, about 40 ns each here, which for the joint TSS block's 12 signals was a fifth of its cycle
(benchmarks/tss_bench.py).
"""
from __future__ import annotations

import numpy as np

from rtcore.contracts.kernels import kernel


def lay_out(sizes: dict[str, int]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The bank and its signals, in the order of ``sizes`` (the pipeline's layout; for a block
    bound outside a pipeline, as the tests bind one)."""
    bank = np.zeros(sum(int(n) for n in sizes.values()), dtype=np.float64)
    signals, off = {}, 0
    for name, n in sizes.items():
        signals[name] = bank[off:off + int(n)]
        off += int(n)
    return bank, signals


def slots(signals: dict[str, np.ndarray], names) -> tuple[np.ndarray, np.ndarray]:
    """(bank, slots) for ``names``: slots[i] = [offset, length] of signals[names[i]] in the bank.
    ValueError when the signals are not views of one bank."""
    names = tuple(names)
    if not names:
        raise ValueError("slots of no signal")
    bank = signals[names[0]].base
    if not (isinstance(bank, np.ndarray) and bank.dtype == np.float64 and bank.ndim == 1
            and bank.flags.c_contiguous):
        raise ValueError(f"signal {names[0]!r} is not a view of a float64 signal bank (rtcore.contracts.signals.lay_out)")
    start = bank.ctypes.data
    out = np.zeros((len(names), 2), dtype=np.int64)
    for i, name in enumerate(names):
        v = signals[name]
        if v.base is not bank or v.dtype != np.float64 or v.ndim != 1 or not v.flags.c_contiguous:
            raise ValueError(f"signal {name!r} is not a contiguous view of the bank of {names[0]!r}")
        out[i] = ((v.ctypes.data - start) // 8, v.size)
    return bank, out


@kernel(inline=True)
def slot(bank, table, i):
    """The signal of slot i (a view: no copy)."""
    o = table[i, 0]
    return bank[o:o + table[i, 1]]
