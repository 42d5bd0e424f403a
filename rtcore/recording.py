"""Run records: ``runs/<stamp>/record.npz`` and ``summary.json``.

One cycle is recorded by copying the pipeline's signal bank (all signals are views into it) into a
preallocated ring, so recording never allocates in the loop. ``record.npz`` holds only
deterministic content for a simulation run (references, measured state, flags, limits, events
with sample indices; no wall-clock timestamps, fixed zip member dates), so two runs of the same
config are byte-identical. Wall-clock timing of a simulation run goes to ``timing.npz``; for a
real-time run the per-cycle lateness and compute time are part of the record.
"""
from __future__ import annotations

import io
import json
import os
import time
import zipfile
from pathlib import Path

import numpy as np
from numba import njit

_ZIP_DATE = (1980, 1, 1, 0, 0, 0)


@njit(cache=True)
def record_row(ring, row, bank):
    """ring[row, :] = bank without a temporary view (hot path)."""
    for j in range(bank.shape[0]):
        ring[row, j] = bank[j]


def write_npz(path: str | Path, arrays: dict[str, np.ndarray]) -> None:
    """``np.savez_compressed`` with fixed member dates and key order: same arrays, same bytes."""
    path = Path(path)
    tmp = path.with_suffix(path.suffix + ".tmp")
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(arrays):
            buf = io.BytesIO()
            np.lib.format.write_array(buf, np.ascontiguousarray(arrays[name]), allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=_ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, buf.getvalue(), compresslevel=6)
    os.replace(tmp, path)


def json_bytes(obj) -> np.ndarray:
    return np.frombuffer(json.dumps(obj, sort_keys=True, allow_nan=False).encode(), dtype=np.uint8).copy()


def load_json_array(arr: np.ndarray):
    return json.loads(bytes(arr.astype(np.uint8)).decode())


def new_run_dir(root: str | Path) -> Path:
    """``<root>/<YYYYmmdd-HHMMSS>`` (with -2, -3 ... if taken)."""
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    for i in range(1, 1000):
        d = root / (stamp if i == 1 else f"{stamp}-{i}")
        try:
            d.mkdir()
            return d
        except FileExistsError:
            continue
    raise RuntimeError(f"cannot create a run directory under {root}")


class Recorder:
    """Preallocated ring of the signal bank and the published flags, one row per cycle."""

    def __init__(self, layout: list[tuple[str, int, int]], bank: np.ndarray, capacity: int):
        self.layout = layout
        self.bank = bank
        self.capacity = max(1, int(capacity))
        self.ring = np.zeros((self.capacity, bank.shape[0]), dtype=np.float64)
        self.flags = np.zeros(self.capacity, dtype=np.uint32)
        self.count = 0

    def record(self, k: int, flags: int) -> None:
        row = k % self.capacity
        record_row(self.ring, row, self.bank)
        self.flags[row] = flags
        self.count = k + 1

    def ordered_rows(self) -> np.ndarray:
        m = min(self.count, self.capacity)
        end = self.count % self.capacity
        return (np.arange(m) + (end - m)) % self.capacity

    def arrays(self, period_ns: int) -> dict[str, np.ndarray]:
        idx = self.ordered_rows()
        m = len(idx)
        first = self.count - m
        seq = np.arange(first, self.count, dtype=np.uint64)
        out: dict[str, np.ndarray] = {
            "seq": seq,
            "t": seq.astype(np.float64) * (period_ns * 1e-9),
            "t_ns": seq.astype(np.int64) * np.int64(period_ns),
            "flags": self.flags[idx].copy(),
        }
        rows = self.ring[idx]
        for name, off, length in self.layout:
            # the wire flags are "flags"; the pipeline's own flags signal is kept beside them
            out["pipeline_flags" if name == "flags" else name] = rows[:, off:off + length].copy()
        return out


def target_arrays(target) -> dict[str, np.ndarray]:
    return {
        "joint_names": np.array(target.joint_names),
        "limit_position": np.stack([target.position_min, target.position_max], axis=1),
        "limit_velocity": np.stack([target.velocity_min, target.velocity_max], axis=1),
        "limit_acceleration": np.stack([target.acceleration_min, target.acceleration_max], axis=1),
        "limit_jerk": np.stack([target.jerk_min, target.jerk_max], axis=1),
    }


def write_run(run_dir: Path, recorder: Recorder | None, target, period_ns: int, meta: dict,
              events: list[dict], timing: dict[str, np.ndarray], timing_in_record: bool,
              summary: dict) -> Path:
    """Write record.npz (+ timing.npz for simulation runs) and summary.json; return the record path."""
    run_dir.mkdir(parents=True, exist_ok=True)
    record_path = run_dir / "record.npz"
    if recorder is not None:
        arrays = recorder.arrays(period_ns)
        arrays.update(target_arrays(target))
        arrays["events_json"] = json_bytes(events)
        arrays["meta_json"] = json_bytes(meta)
        if timing_in_record:
            arrays.update(timing)
        else:
            write_npz(run_dir / "timing.npz", timing)
        write_npz(record_path, arrays)
        summary["record"] = str(record_path)
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=2, sort_keys=True, allow_nan=False) + "\n")
    return record_path


def load_record(path: str | Path) -> dict:
    """Arrays of a record (and of timing.npz next to it), with ``events`` and ``meta`` decoded."""
    path = Path(path)
    if path.is_dir():
        path = path / "record.npz"
    with np.load(path, allow_pickle=False) as z:
        out = {k: z[k] for k in z.files}
    timing = path.with_name("timing.npz")
    if "compute_ns" not in out and timing.exists():
        with np.load(timing, allow_pickle=False) as z:
            out.update({k: z[k] for k in z.files})
    out["events"] = load_json_array(out.pop("events_json"))
    out["meta"] = load_json_array(out.pop("meta_json"))
    return out
