"""The journal of a killed run (rtcore.recording.load_journal, through load_record): a gap in seq."""
from __future__ import annotations

import numpy as np

from rtcore.config import load_config_text
from rtcore.recording import JournalWriter, Recorder, journal_header, load_record
from runtime_helpers import QUANSER_TARGET

TARGET = load_config_text(QUANSER_TARGET.format(name="j") + "period: 0.001\npipeline: [{type: joint_filter}]\n", "j").target
LAYOUT = [("q_ref", 0, 2), ("flags", 2, 1)]


def _journal(tmp_path, plan, capacity=4):
    """Record cycles in the groups of ``plan`` (the recorder's bank row k holds k, 10 k, flag k % 3)
    and flush after each group, as the writer thread would; then 'kill' the run (no close)."""
    bank = np.zeros(3)
    rec = Recorder(LAYOUT, bank, capacity)
    w = JournalWriter(tmp_path, rec, journal_header(LAYOUT, 3, 1_000_000, TARGET, {"robot": "j"}), [])
    w._events_file = open(tmp_path / "events.jsonl", "ab")
    for group in plan:
        for k in group:
            bank[:] = (k, 10.0 * k, k % 3)
            rec.record(k, 100 + k)
        w.flush()
    assert w.error is None
    return w


def test_a_gap_in_seq_keeps_the_newest_contiguous_rows(tmp_path):
    """The writer fell behind the ring (rows 3 and 4 overwritten before it could copy them): the
    journal holds rows 0-2 and then 5-7. The record read from it is the newest contiguous run only,
    like record.npz, which holds the ring's newest rows: seq 5, 6, 7 with their own data and times."""
    w = _journal(tmp_path, [range(0, 3), range(3, 8)])
    raw = b"".join(p.read_bytes() for p in sorted(tmp_path.glob("journal-*.rtj")))
    assert len(sorted(tmp_path.glob("journal-*.rtj"))) == 2 and raw  # the gap is on disk
    rec = load_record(tmp_path)
    np.testing.assert_array_equal(rec["seq"], np.array([5, 6, 7], dtype=np.uint64))
    np.testing.assert_array_equal(rec["t_ns"], np.array([5, 6, 7]) * 1_000_000)
    np.testing.assert_allclose(rec["t"], np.array([5, 6, 7]) * 1e-3)
    np.testing.assert_array_equal(rec["q_ref"], [[5, 50], [6, 60], [7, 70]])
    np.testing.assert_array_equal(rec["flags"], [105, 106, 107])
    np.testing.assert_array_equal(rec["pipeline_flags"][:, 0], [5 % 3, 6 % 3, 7 % 3])
    assert rec["meta"]["journal"] is True and rec["meta"]["robot"] == "j"
    w.close()


def test_without_a_gap_every_journaled_row_is_kept(tmp_path):
    w = _journal(tmp_path, [range(0, 3), range(3, 6)])
    rec = load_record(tmp_path)
    np.testing.assert_array_equal(rec["seq"], np.arange(6, dtype=np.uint64))
    np.testing.assert_array_equal(rec["q_ref"][:, 0], np.arange(6))
    w.close()


def test_a_torn_last_row_and_a_gap_together(tmp_path):
    """A partial last row (the kill cut a write) is dropped before the gap is looked for."""
    w = _journal(tmp_path, [range(0, 3), range(3, 8)])
    w.close()
    last = sorted(tmp_path.glob("journal-*.rtj"))[-1]
    with open(last, "ab") as f:
        f.write(np.array([8.0, 108.0, 8.0], dtype="<f8").tobytes())   # 3 of the 5 float64 of row 8
    rec = load_record(tmp_path)
    np.testing.assert_array_equal(rec["seq"], np.array([5, 6, 7], dtype=np.uint64))


def _hand_journal(tmp_path, seqs):
    from rtcore.recording import journal_header

    head = journal_header(LAYOUT, 3, 1_000_000, TARGET, {"robot": "j"})
    rows = np.array([[k, 100 + k, k, 10.0 * k, k % 3] for k in seqs], dtype="<f8")
    (tmp_path / "journal-00000.rtj").write_bytes(head + rows.tobytes())


def test_one_missing_row_is_a_gap_too(tmp_path):
    _hand_journal(tmp_path, [0, 1, 2, 4, 5])
    rec = load_record(tmp_path)
    np.testing.assert_array_equal(rec["seq"], np.array([4, 5], dtype=np.uint64))
    np.testing.assert_array_equal(rec["q_ref"][:, 1], [40, 50])


def test_a_repeated_or_backward_seq_is_a_gap(tmp_path):
    _hand_journal(tmp_path, [0, 1, 2, 2, 3, 1, 2])
    rec = load_record(tmp_path)
    np.testing.assert_array_equal(rec["seq"], np.array([1, 2], dtype=np.uint64))
