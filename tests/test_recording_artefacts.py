"""What a run leaves on disk (rtcore.recording), checked file by file: the journal's events, its
target, its rotation and removal, the newest contiguous rows after several gaps, what the
journal hands to ``on_flush``, summary.json, and run directories started within one second.
Written against the surviving mutants of a mutation run of rtcore/recording.py (docs/mutation.md).
"""
from __future__ import annotations

import json

import numpy as np

from rtcore.config import load_config_text
from rtcore.recording import (JournalWriter, Recorder, journal_header, load_journal, new_run_dir, target_arrays,
                              write_run)
from runtime_helpers import QUANSER_TARGET

TARGET = load_config_text(QUANSER_TARGET.format(name="j") + "period: 0.001\npipeline: [{type: joint_filter}]\n", "j").target
LAYOUT = [("q_ref", 0, 2), ("flags", 2, 1)]


def _writer(tmp_path, capacity=4, events=(), on_flush=None):
    bank = np.zeros(3)
    rec = Recorder(LAYOUT, bank, capacity)
    w = JournalWriter(tmp_path, rec, journal_header(LAYOUT, 3, 1_000_000, TARGET, {"robot": "j"}), list(events),
                      on_flush=on_flush)
    w._events_file = open(tmp_path / "events.jsonl", "ab")
    return w, rec, bank


def _record(rec, bank, ks):
    for k in ks:
        bank[:] = (k, 10.0 * k, k % 3)
        rec.record(k, 100 + k)


def test_the_journal_keeps_every_event_one_json_line_each(tmp_path):
    w, rec, bank = _writer(tmp_path, events=[{"type": "started", "k": 0}])
    _record(rec, bank, range(3))
    w.add_event({"type": "command_accepted", "k": 1, "id": "a"})
    w.flush()
    w.add_event({"type": "safe_stop", "k": 2, "reason": "x"})
    w.flush()
    assert w.error is None and w.events_written == 3
    lines = (tmp_path / "events.jsonl").read_bytes().split(b"\n")
    assert lines[-1] == b"" and [json.loads(x)["type"] for x in lines[:-1]] == ["started", "command_accepted",
                                                                                  "safe_stop"]
    assert [e["type"] for e in load_journal(tmp_path)["events"]] == ["started", "command_accepted", "safe_stop"]


def test_the_journal_holds_the_target(tmp_path):
    w, rec, bank = _writer(tmp_path)
    _record(rec, bank, range(2))
    w.flush()
    got = load_journal(tmp_path)
    for k, v in target_arrays(TARGET).items():
        np.testing.assert_array_equal(got[k], v)


def test_on_flush_gets_the_newest_row_and_its_index(tmp_path):
    seen = []
    w, rec, bank = _writer(tmp_path, capacity=4, on_flush=lambda row, k: seen.append((row.copy(), k)))
    _record(rec, bank, range(11))  # the ring wrapped twice: row 10 is at ring row 2
    w.flush()
    assert w.error is None
    row, k = seen[-1]
    assert k == 10 and np.array_equal(row, [10.0, 100.0, 1.0])


def test_segments_older_than_a_ring_are_deleted_and_close_removes_the_journal(tmp_path):
    w, rec, bank = _writer(tmp_path, capacity=4)
    for start in range(0, 12, 2):  # 12 rows, segments of 4: journal-00000 .. 00002
        _record(rec, bank, range(start, start + 2))
        w.flush()
    names = sorted(p.name for p in tmp_path.glob("journal-*.rtj"))
    assert names == ["journal-00001.rtj", "journal-00002.rtj"]
    np.testing.assert_array_equal(load_journal(tmp_path)["seq"], np.arange(4, 12, dtype=np.uint64))
    w._stop.set()  # no thread was started: close flushes and removes
    w.close(remove=True)
    assert not list(tmp_path.glob("journal-*.rtj")) and not (tmp_path / "events.jsonl").exists()


def test_after_several_gaps_only_the_newest_contiguous_rows_are_kept(tmp_path):
    """A segment written by hand with seq 0 1 2 5 6 9 10 (two gaps): rows 9 and 10 are the record."""
    seq = [0, 1, 2, 5, 6, 9, 10]
    rows = np.array([[k, 100 + k, k, 10.0 * k, k % 3] for k in seq], dtype="<f8")
    header = journal_header(LAYOUT, 3, 1_000_000, TARGET, {"robot": "j"})
    (tmp_path / "journal-00000.rtj").write_bytes(header + rows.tobytes())
    got = load_journal(tmp_path)
    np.testing.assert_array_equal(got["seq"], np.array([9, 10], dtype=np.uint64))
    np.testing.assert_array_equal(got["q_ref"], [[9.0, 90.0], [10.0, 100.0]])
    np.testing.assert_array_equal(got["flags"], [109, 110])


def test_summary_json_is_written_whole(tmp_path):
    summary = {"exit": "duration", "cycles": 3}
    bank = np.zeros(3)
    rec = Recorder(LAYOUT, bank, 4)
    _record(rec, bank, range(3))
    path = write_run(tmp_path, rec, TARGET, 1_000_000, {"robot": "j"}, [], {}, True, summary)
    text = (tmp_path / "summary.json").read_text()
    assert path == tmp_path / "record.npz" and text.endswith("}\n")
    assert json.loads(text) == summary and "write_errors" not in summary
    assert not list(tmp_path.glob("*.tmp"))


def test_run_directories_started_within_one_second_are_numbered(tmp_path, monkeypatch):
    import rtcore.recording as recording

    monkeypatch.setattr(recording.time, "strftime", lambda fmt: "20261224-120000")
    dirs = [new_run_dir(tmp_path / "runs") for _ in range(3)]
    assert [d.name for d in dirs] == ["20261224-120000", "20261224-120000-2", "20261224-120000-3"]
    assert all(d.is_dir() and d.parent == tmp_path / "runs" for d in dirs)


def test_a_wrapped_ring_gives_its_rows_in_cycle_order(tmp_path):
    bank = np.zeros(3)
    rec = Recorder(LAYOUT, bank, 4)
    _record(rec, bank, range(7))  # rows 3..6 kept, stored at ring rows 3, 0, 1, 2
    a = rec.arrays(1_000_000)
    np.testing.assert_array_equal(a["seq"], np.arange(3, 7, dtype=np.uint64))
    np.testing.assert_array_equal(a["q_ref"][:, 0], [3, 4, 5, 6])
    np.testing.assert_array_equal(a["flags"], [103, 104, 105, 106])


def test_a_record_never_unpickles(tmp_path):
    """timing.npz beside a record is read without pickle: an object array in it is refused."""
    from rtcore.recording import load_record

    bank = np.zeros(3)
    rec = Recorder(LAYOUT, bank, 4)
    _record(rec, bank, range(3))
    write_run(tmp_path, rec, TARGET, 1_000_000, {"robot": "j"}, [], {"lateness_ns": np.zeros(3, np.int64)}, False,
              {"exit": "duration"})
    assert "lateness_ns" in load_record(tmp_path)
    np.savez(tmp_path / "timing.npz", compute_ns=np.array([{"x": 1}], dtype=object))
    try:
        load_record(tmp_path)
    except ValueError as exc:
        assert "pickle" in str(exc).lower()
    else:
        raise AssertionError("a pickled array in timing.npz was loaded")


def test_journals_of_any_header_length_load(tmp_path):
    """The rows start right after the header, whatever its length (16 lengths in a row)."""
    for pad in range(16):
        d = tmp_path / f"p{pad}"
        d.mkdir()
        bank = np.zeros(3)
        rec = Recorder(LAYOUT, bank, 4)
        w = JournalWriter(d, rec, journal_header(LAYOUT, 3, 1_000_000, TARGET, {"robot": "j", "pad": "x" * pad}), [])
        _record(rec, bank, range(3))
        w.flush()
        got = load_journal(d)
        np.testing.assert_array_equal(got["seq"], np.arange(3, dtype=np.uint64))
        np.testing.assert_array_equal(got["q_ref"], [[0, 0], [1, 10], [2, 20]])


def test_a_long_journal_keeps_whole_segments(tmp_path):
    """Past 256 segments (Python's small-int cache) a segment is still opened once: the rows of
    the two newest segments are all there after a flush per row."""
    w, rec, bank = _writer(tmp_path, capacity=2)
    for k in range(600):  # 300 segments of 2 rows
        _record(rec, bank, [k])
        w.flush()
    assert w.error is None
    np.testing.assert_array_equal(load_journal(tmp_path)["seq"], np.arange(596, 600, dtype=np.uint64))


def test_the_journal_thread_flushes_on_its_interval_not_continuously(tmp_path):
    w, rec, bank = _writer(tmp_path)
    calls = []
    flush = w.flush
    w.flush = lambda: (calls.append(1), flush())
    import time

    t0 = time.monotonic()
    w.start()
    time.sleep(0.3)
    w.close()
    elapsed = time.monotonic() - t0
    assert len(calls) <= 2 + elapsed / 0.5  # one at close, one per 0.5 s interval (a busy loop: hundreds)


def test_a_one_row_ring_keeps_the_newest_row():
    bank = np.zeros(3)
    rec = Recorder(LAYOUT, bank, 1)
    _record(rec, bank, range(3))
    a = rec.arrays(1_000_000)
    assert rec.ring.shape[0] == 1
    np.testing.assert_array_equal(a["seq"], np.array([2], dtype=np.uint64))
    np.testing.assert_array_equal(a["q_ref"], [[2.0, 20.0]])


def test_each_signal_gets_its_own_columns():
    layout = [("q_ref", 0, 3), ("qd_ref", 3, 3), ("flags", 6, 1)]
    bank = np.zeros(7)
    rec = Recorder(layout, bank, 4)
    bank[:] = [1, 2, 3, 4, 5, 6, 7]
    rec.record(0, 9)
    a = rec.arrays(1_000_000)
    np.testing.assert_array_equal(a["q_ref"], [[1, 2, 3]])
    np.testing.assert_array_equal(a["qd_ref"], [[4, 5, 6]])
    np.testing.assert_array_equal(a["pipeline_flags"], [[7]])
    np.testing.assert_array_equal(a["flags"], [9])
