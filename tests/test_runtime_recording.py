"""Record files: deterministic npz bytes, ring order, round trip."""
from __future__ import annotations

import hashlib

import numpy as np

from rtcore.recording import Recorder, load_record, write_npz, write_run
from rtcore.config import load_config_text
from runtime_helpers import QUANSER_TARGET


def test_npz_bytes_depend_only_on_content(tmp_path):
    arrays = {"b": np.arange(10.0), "a": np.eye(3), "names": np.array(["x", "yy"])}
    write_npz(tmp_path / "1.npz", arrays)
    import time
    time.sleep(1.1)  # a different wall-clock second must not change the bytes
    write_npz(tmp_path / "2.npz", dict(reversed(list(arrays.items()))))
    h = [hashlib.sha256((tmp_path / f"{i}.npz").read_bytes()).hexdigest() for i in (1, 2)]
    assert h[0] == h[1]
    with np.load(tmp_path / "1.npz") as z:
        np.testing.assert_array_equal(z["a"], np.eye(3))
        assert list(z["names"]) == ["x", "yy"]


def test_recorder_ring_keeps_the_last_samples_in_order(tmp_path):
    bank = np.zeros(3)
    layout = [("q_ref", 0, 2), ("flags", 2, 1)]
    rec = Recorder(layout, bank, capacity=5)
    for k in range(12):
        bank[:] = (k, -k, 0.5 * k)
        rec.record(k, flags=k % 4)
    arr = rec.arrays(period_ns=2_000_000)
    np.testing.assert_array_equal(arr["seq"], np.arange(7, 12))
    np.testing.assert_array_equal(arr["q_ref"][:, 0], np.arange(7, 12))
    np.testing.assert_array_equal(arr["flags"], np.arange(7, 12) % 4)
    np.testing.assert_allclose(arr["t"], np.arange(7, 12) * 0.002)
    target = load_config_text(QUANSER_TARGET.format(name="r") + "period: 0.002\npipeline: [{type: joint_filter}]\n").target
    path = write_run(tmp_path, rec, target, 2_000_000, {"period": 0.002, "robot": "r"}, [{"type": "x", "k": 1}],
                     {"compute_ns": np.arange(5)}, timing_in_record=False, summary={})
    loaded = load_record(path)
    assert loaded["events"] == [{"type": "x", "k": 1}] and loaded["meta"]["robot"] == "r"
    np.testing.assert_array_equal(loaded["compute_ns"], np.arange(5))  # from timing.npz
    assert "compute_ns" not in np.load(path).files
    np.testing.assert_array_equal(loaded["limit_velocity"][1], [-4.0, 6.0])
