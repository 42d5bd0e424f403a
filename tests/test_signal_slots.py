"""The signal bank's slots (rtcore.contracts.signals): a kernel writing through a slot writes the
signal the pipeline's other blocks read, and signals that are not views of one bank are refused."""
from __future__ import annotations

import numpy as np
import pytest

from rtcore.contracts.kernels import kernel
from rtcore.contracts.signals import lay_out, slot, slots


@kernel
def _write_through(bank, table, value):
    for i in range(table.shape[0]):
        s = slot(bank, table, i)
        for j in range(s.shape[0]):
            s[j] = value + 10.0 * i + j


def test_a_slot_is_the_signal_itself():
    bank, sig = lay_out({"a": 2, "b": 3, "c": 1, "d": 4})
    b, table = slots(sig, ("d", "b"))        # not in layout order: the table says where each is
    assert b is bank
    assert table.tolist() == [[6, 4], [2, 3]]
    _write_through(b, table, 100.0)
    assert sig["d"].tolist() == [100.0, 101.0, 102.0, 103.0]
    assert sig["b"].tolist() == [110.0, 111.0, 112.0]
    assert sig["a"].tolist() == [0.0, 0.0] and sig["c"].tolist() == [0.0]


def test_signals_of_no_bank_are_refused():
    with pytest.raises(ValueError, match="'x' is not a view"):
        slots({"x": np.zeros(3)}, ("x",))
    _, one = lay_out({"a": 2})
    _, other = lay_out({"b": 2})
    with pytest.raises(ValueError, match="'b' is not a contiguous view of the bank of 'a'"):
        slots({"a": one["a"], "b": other["b"]}, ("a", "b"))
    with pytest.raises(ValueError, match="no signal"):
        slots(one, ())


def test_the_pipeline_lays_its_signals_out_in_one_bank():
    from pathlib import Path

    from rtcore.config import load_config
    from rtcore.runtime import build_pipeline

    cfg = load_config(Path(__file__).resolve().parent.parent / "configs" / "quanser_2r_tss.yaml")
    pipe = build_pipeline(cfg)
    bank, table = slots(pipe.signals, tuple(pipe.signals))
    assert bank is pipe.bank and int(table[:, 1].sum()) == bank.size
