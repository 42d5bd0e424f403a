"""Run records: ``runs/<stamp>/record.npz`` and ``summary.json``.

One cycle is recorded by copying the pipeline's signal bank (all signals are views into it) into a
preallocated ring, so recording never allocates in the loop. ``record.npz`` holds only
deterministic content for a simulation run (references, measured state, flags, limits, events
with sample indices; no wall-clock timestamps, fixed zip member dates), so two runs of the same
config are byte-identical. Wall-clock timing of a simulation run goes to ``timing.npz``; for a
real-time run the per-cycle lateness and compute time are part of the record.

While the run goes on, a :class:`JournalWriter` thread appends the ring's new rows to
``journal-NNNNN.rtj`` and the new events to ``events.jsonl`` every half second (flushed and
fsynced), so a killed process loses at most that much; ``load_record`` reads a journal when no
``record.npz`` was written. A journal segment is a header (``RTJOURNAL`` + version byte, u32
length, JSON: period, signal layout, limits, meta) and then little-endian float64 rows
``[seq, flags, bank...]``; a segment holds one ring's worth of rows and only the last two
segments are kept, so the disk use is bounded like the ring. At a normal end ``record.npz`` is
written from the ring (same bytes as before) and the journal is removed.
"""
from __future__ import annotations

import io
import json
import queue
import os
import struct
import threading
import time
import zipfile
from pathlib import Path

import numpy as np

from rtcore.contracts.kernels import kernel

from rtcore.contracts.json_encoding import dumps

_ZIP_DATE = (1980, 1, 1, 0, 0, 0)


@kernel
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
    return np.frombuffer(dumps(obj, sort_keys=True).encode(), dtype=np.uint8).copy()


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


def _write_text(path: Path, text: str) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def _error(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"


def write_run(run_dir: Path, recorder: Recorder | None, target, period_ns: int, meta: dict,
              events: list[dict], timing: dict[str, np.ndarray], timing_in_record: bool,
              summary: dict) -> Path | None:
    """Write record.npz (+ timing.npz for simulation runs) and summary.json; return the record path
    (None if it could not be written).

    Each artefact is written on its own: one that fails (a full disk, a value no encoder takes) is
    named in ``summary["write_errors"]`` and never keeps the others from being written (timing.npz
    is written apart when record.npz, which would hold it, fails)."""
    run_dir.mkdir(parents=True, exist_ok=True)
    errors: dict[str, str] = dict(summary.get("write_errors") or {})
    record_path: Path | None = None
    if recorder is not None:
        path = run_dir / "record.npz"
        try:
            arrays = recorder.arrays(period_ns)
            arrays.update(target_arrays(target))
            arrays["events_json"] = json_bytes(events)
            arrays["meta_json"] = json_bytes(meta)
            if timing_in_record:
                arrays.update(timing)
            write_npz(path, arrays)
            record_path = path
            summary["record"] = str(path)
        except Exception as exc:  # noqa: BLE001 - the other artefacts are still written
            errors["record.npz"] = _error(exc)
        if not timing_in_record or record_path is None:
            try:
                write_npz(run_dir / "timing.npz", timing)
            except Exception as exc:  # noqa: BLE001
                errors["timing.npz"] = _error(exc)
    if errors:
        summary["write_errors"] = errors
    try:
        _write_text(run_dir / "summary.json", dumps(summary, indent=2, sort_keys=True) + "\n")
    except Exception as exc:  # noqa: BLE001 - reported to the caller through the summary it holds
        errors["summary.json"] = _error(exc)
        summary["write_errors"] = errors
    return record_path


JOURNAL_MAGIC = b"RTJOURNAL\x01"
JOURNAL_FLUSH_S = 0.5
_U32 = struct.Struct("<I")


def journal_header(layout, width: int, period_ns: int, target, meta: dict) -> bytes:
    head = {"period_ns": int(period_ns), "width": int(width), "layout": [list(x) for x in layout], "meta": meta,
            "target": {k: v.tolist() for k, v in target_arrays(target).items()}}
    body = dumps(head, sort_keys=True).encode()
    return JOURNAL_MAGIC + _U32.pack(len(body)) + body


class JournalWriter:
    """Background thread: appends the recorder's new rows and the new events every half second.

    The loop only fills the ring (row k is complete before ``recorder.count`` becomes k + 1); this
    thread copies rows [written, count) out of it, so it never blocks the loop. ``on_flush(row)``
    gets the newest bank row after each flush (the runtime persists the last reference with it).
    """

    def __init__(self, run_dir: Path | None, recorder: Recorder, header: bytes, events,
                 on_flush=None, interval: float = JOURNAL_FLUSH_S):
        self.run_dir = run_dir
        self.recorder = recorder
        self.header = header
        # the loop hands events over through a queue (its own event list is a bounded ring that
        # it keeps appending to while this thread writes)
        self.events: queue.SimpleQueue = queue.SimpleQueue()
        for ev in list(events):
            self.events.put(ev)
        self.on_flush = on_flush
        self.interval = interval
        self.written = 0
        self.events_written = 0
        self.segment_rows = recorder.capacity
        self._segment = -1
        self._file = None
        self._events_file = None
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._run, name="rtcore-journal", daemon=True)
        self.error: str | None = None

    def add_event(self, event: dict) -> None:
        """Queue one event for the journal (the loop's side: one put)."""
        self.events.put(event)

    def start(self) -> None:
        if self.run_dir is not None:
            self._events_file = open(self.run_dir / "events.jsonl", "ab")
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(self.interval):
            self.flush()

    def _open_segment(self, index: int) -> None:
        if self._file is not None:
            self._file.close()
        self._segment = index
        self._file = open(self.run_dir / f"journal-{index:05d}.rtj", "wb")
        self._file.write(self.header)
        old = self.run_dir / f"journal-{index - 2:05d}.rtj"
        if index >= 2 and old.exists():
            old.unlink()  # older than a ring's worth of rows: the record would not keep them either

    def flush(self) -> None:
        with self._lock:
            try:
                self._flush()
            except Exception as exc:  # noqa: BLE001 - a full disk must not stop the loop
                self.error = f"{type(exc).__name__}: {exc}"

    def _flush(self) -> None:
        rec = self.recorder
        count = rec.count
        start = max(self.written, count - rec.capacity + 1)  # rows already overwritten are gone
        if count > start and self.run_dir is not None:
            while start < count:
                seg = start // self.segment_rows
                if seg != self._segment:
                    self._open_segment(seg)
                end = min(count, (seg + 1) * self.segment_rows)
                seq = np.arange(start, end)
                idx = seq % rec.capacity
                rows = np.empty((end - start, rec.ring.shape[1] + 2), dtype="<f8")
                rows[:, 0] = seq
                rows[:, 1] = rec.flags[idx]
                rows[:, 2:] = rec.ring[idx]
                self._file.write(rows.tobytes())
                start = end
            self._file.flush()
            os.fsync(self._file.fileno())
        new = []
        while True:
            try:
                new.append(self.events.get_nowait())
            except queue.Empty:
                break
        if self._events_file is not None and new:
            self._events_file.write(b"".join(dumps(e, sort_keys=True).encode() + b"\n"
                                             for e in new))
            self._events_file.flush()
            os.fsync(self._events_file.fileno())
            self.events_written += len(new)
        self.written = count
        if self.on_flush is not None and count > 0:
            self.on_flush(rec.ring[(count - 1) % rec.capacity].copy(), count - 1)

    def close(self, remove: bool = False) -> None:
        """Stop the thread after a last flush; ``remove``: delete the journal (record.npz written)."""
        if not self._stop.is_set():
            self._stop.set()
            if self._thread.is_alive():
                self._thread.join()
            self.flush()
        for f in (self._file, self._events_file):
            if f is not None:
                f.close()
        self._file = self._events_file = None
        if remove and self.run_dir is not None:
            for p in self.run_dir.glob("journal-*.rtj"):
                p.unlink()
            (self.run_dir / "events.jsonl").unlink(missing_ok=True)


def load_journal(run_dir: str | Path) -> dict:
    """A record's arrays from the journal of a run that did not end normally (kill -9, crash).

    A partial last row (the kill cut a write) is dropped; at a gap in ``seq`` (the writer fell
    behind the ring, or a repeated or backward seq) the rows before the last gap are dropped: like
    record.npz, the record is the newest contiguous run of rows. A partial last event line is
    dropped too."""
    run_dir = Path(run_dir)
    segments = sorted(run_dir.glob("journal-*.rtj"))
    if not segments:
        raise FileNotFoundError(f"{run_dir}: neither record.npz nor a journal (journal-*.rtj)")
    head = None
    chunks = []
    for seg in segments:
        data = seg.read_bytes()
        if not data.startswith(JOURNAL_MAGIC) or len(data) < len(JOURNAL_MAGIC) + 4:
            raise ValueError(f"{seg}: not an rtcore journal")
        (n,) = _U32.unpack_from(data, len(JOURNAL_MAGIC))
        body_at = len(JOURNAL_MAGIC) + 4
        head = json.loads(data[body_at:body_at + n])
        row_bytes = 8 * (head["width"] + 2)
        payload = data[body_at + n:]
        whole = len(payload) // row_bytes
        chunks.append(np.frombuffer(payload[:whole * row_bytes], dtype="<f8").reshape(whole, head["width"] + 2))
    rows = np.concatenate(chunks) if chunks else np.zeros((0, head["width"] + 2))
    seq = rows[:, 0].astype(np.int64)
    if len(seq):
        gaps = np.nonzero(np.diff(seq) != 1)[0]
        if len(gaps):  # keep the newest contiguous run
            rows, seq = rows[gaps[-1] + 1:], seq[gaps[-1] + 1:]
    period_ns = int(head["period_ns"])
    out: dict = {"seq": seq.astype(np.uint64), "t": seq.astype(np.float64) * (period_ns * 1e-9),
                 "t_ns": seq * np.int64(period_ns), "flags": rows[:, 1].astype(np.uint32)}
    for name, off, length in head["layout"]:
        out["pipeline_flags" if name == "flags" else name] = rows[:, 2 + off:2 + off + length].copy()
    for k, v in head["target"].items():
        out[k] = np.array(v)
    events = []
    ev_path = run_dir / "events.jsonl"
    if ev_path.exists():
        for line in ev_path.read_bytes().split(b"\n"):
            try:
                events.append(json.loads(line))
            except ValueError:
                pass  # an empty or partial last line
    out["events"] = events
    out["meta"] = dict(head["meta"], journal=True)
    return out


def load_record(path: str | Path) -> dict:
    """Arrays of a record (and of timing.npz next to it), with ``events`` and ``meta`` decoded.

    A run directory without ``record.npz`` (the process was killed) is read from its journal."""
    path = Path(path)
    if path.is_dir():
        if not (path / "record.npz").exists() and any(path.glob("journal-*.rtj")):
            return load_journal(path)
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
