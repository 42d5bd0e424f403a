"""What a run keeps: the signal ring, the journal while it runs, the record and summary at the end.

The ring is sized to the run plus its final stop (at most ``record.keep_seconds``). The last
published reference a restart starts from is persisted apart, every cycle (rtcore.restart).
"""
from __future__ import annotations

import hashlib
import logging
import math
from pathlib import Path

import numpy as np

from rtcore.recording import JournalWriter, Recorder, journal_header, new_run_dir, write_run
from rtcore.restart import state_path
from rtcore.stop_supervisor import EXIT_STOP_PREFIX

log = logging.getLogger("rtcore.runtime")


def max_stop_time(target) -> float:
    """Upper bound of the time to brake every joint from its velocity limit (for sizing)."""
    t = target
    vmax = np.maximum(-t.velocity_min, t.velocity_max)
    dec = np.minimum(-t.acceleration_min, t.acceleration_max)
    jerk = np.minimum(-t.jerk_min, t.jerk_max)
    return float(np.max(vmax / dec + 2.0 * np.maximum(-t.acceleration_min, t.acceleration_max) / jerk)) * 2 + 1.0


class RunRecord:
    """The ring, the journal, the persisted reference and the final artefacts of one run."""

    def __init__(self, rt, enabled: bool, root: str, keep_ring: bool = False):
        cfg = rt.cfg
        self.rt = rt
        self.enabled = enabled
        self.root = root
        stop_margin = int(math.ceil(max_stop_time(rt.target) / rt.period)) + 10
        keep = int(cfg.record_keep_seconds / rt.period)
        self.capacity = keep if rt.n_cycles is None else min(keep, rt.n_cycles + stop_margin)
        self.keep = keep
        self.state_file = state_path(cfg.restart, root, rt.target.name)
        # the live view reads the ring too (keep_ring): kept then even when nothing is written
        self.ring = Recorder(rt.pipeline.layout, rt.pipeline.bank, self.capacity) if enabled or keep_ring else None
        self.run_dir: Path | None = None
        self.journal: JournalWriter | None = None

    def meta(self) -> dict:
        rt, cfg = self.rt, self.rt.cfg
        try:
            text = Path(cfg.source).read_bytes()
        except OSError:
            text = cfg.source.encode()
        return {"robot": rt.target.name, "joints": list(rt.target.joint_names), "period": rt.period,
                "clock": cfg.clock, "paced": rt.paced, "seed": cfg.seed, "driver": rt.driver_type,
                "config_sha256": hashlib.sha256(text).hexdigest(), "signals": [s for s, _, _ in rt.pipeline.layout],
                **({"wall_start_ns": rt.wall_start_ns} if rt.paced and rt.wall_start_ns is not None else {})}

    def open(self) -> None:
        """The run directory and the journal (before the first cycle)."""
        if self.ring is None:
            return
        rt = self.rt
        if self.enabled:
            self.run_dir = new_run_dir(self.root)
        header = journal_header(rt.pipeline.layout, rt.pipeline.bank.shape[0], rt.period_ns, rt.target, self.meta())
        self.journal = JournalWriter(self.run_dir, self.ring, header, rt.events.events)
        rt.events.journal = self.journal

    def start(self) -> None:
        if self.journal is not None:
            self.journal.start()

    def abort(self) -> None:
        """The run failed: the journal stays, readable like a killed run's."""
        if self.journal is not None:
            self.journal.close()

    def finish(self, exit_reason: str, summary: dict, timing: dict) -> tuple[Path | None, Path | None]:
        """Close the journal, write the record and summary.

        Each artefact is written independently (``write_run``); the journal is removed only once
        record.npz holds it all, so a record that cannot be written leaves the journal, which
        ``load_record`` reads instead. What failed is in ``summary["write_errors"]``."""
        rt = self.rt
        errors: dict[str, str] = {}
        if self.journal is not None:
            self.journal.close()
            if self.journal.error is not None:
                errors["journal"] = self.journal.error
        if errors:
            summary["write_errors"] = errors
        if not self.enabled:
            return None, None
        run_dir = self.run_dir or new_run_dir(self.root)
        record = write_run(run_dir, self.ring, rt.target, rt.period_ns, self.meta(), list(rt.events.events), timing,
                           timing_in_record=not rt.virtual, summary=summary)
        if self.journal is not None and record is not None:
            self.journal.close(remove=True)  # record.npz holds it all now
        return run_dir, record


def _reported(status) -> dict:
    """A status for the summary: a block's failing ``status()`` is reported, never ends the run."""
    try:
        return status()
    except Exception as exc:  # noqa: BLE001 - the record and summary are still written
        log.warning("status failed at the end of the run: %s", exc)
        return {"error": f"{type(exc).__name__}: {exc}"}



def run_summary(rt, exit_reason: str, started: str, wall: float, rt_results: dict) -> dict:
    """``summary.json`` of a run: counts from counters (never from the bounded event ring), the
    stops kept apart, so the console's last lines, derived from it, agree with the file."""
    cfg = rt.cfg
    cycles = rt.k + 1
    summary = {
        "config": cfg.source, "robot": rt.target.name, "period": rt.period, "clock": cfg.clock,
        "paced": rt.paced, "driver": rt.driver_type, "started": started, "wall_s": wall,
        "cycles": cycles, "sample_time_s": cycles * rt.period,
        "cycles_per_s": cycles / wall if wall > 0 else None, "exit": exit_reason,
        "final_state": rt.state_name(), "fault": rt.supervisor.fault, "stats": rt.stats.summary(),
        "events": dict(rt.events.counts), "rt_setup": rt_results, "guard": rt.guard.status(),
        "blocks": _reported(rt.pipeline.status), "start": rt.start_source, "warm_up_s": rt.warm_up_s,
        "rejections": rt.rejections.totals(), "commands_dropped": rt.commands.dropped,
        "events_kept": len(rt.events.events),
        # events the link could not send (more than MAX_PENDING_EVENTS behind a stalled network)
        "events_dropped_by_link": rt.link.events_dropped if rt.link is not None else 0,
    }
    stops = [e for e in rt.events.apart.get("safe_stop", [])
             if not str(e.get("reason", "")).startswith(EXIT_STOP_PREFIX)]
    summary["commands"] = {"accepted": rt.events.counts.get("command_accepted", 0),
                           "rejected": rt.rejections.total(), "dropped": rt.commands.dropped}
    summary["safe_stops"] = {"count": rt.events.counts.get("safe_stop", 0) - rt.events.exit_stops, "first": stops}
    return summary
