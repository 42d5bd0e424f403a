"""The OSQP cross-check off the loop: a failed check says so, and it never changes what a lockstep
run records (its results land at a fixed sample offset), so two lockstep runs are the same bytes."""
from __future__ import annotations

import dataclasses
import hashlib
import time
from pathlib import Path

import numpy as np
import yaml

from planners.sas.cross_check import OSQPCrossCheck
from rtcore.config import load_config
from rtcore.recording import json_bytes, load_record
from rtcore.runtime import Runtime

ROOT = Path(__file__).resolve().parent.parent


def test_an_lp_osqp_cannot_solve_is_reported_as_failed():
    # x <= -1 and x >= 1: infeasible, OSQP reports so (no objective: no disagreement to compute)
    cc = OSQPCrossCheck(1, 2, every=1)
    try:
        cc.offer(5, np.array([1.0]), np.array([[1.0], [-1.0]]), np.array([-1.0, -1.0]), 0.0)
        end = time.monotonic() + 60
        while cc.status()["checked"] < 1 and time.monotonic() < end:
            time.sleep(0.02)
        st = cc.status()
        assert st["checked"] == 1 and st["failed"] == 1 and "infeasible" in st["last_failure"], st
        (ev,) = cc.drain()
        assert ev["failed"] is True and ev["disagreement"] is None and ev["objective_osqp"] is None, ev
        json_bytes([ev])  # a strict JSON encoding takes it
    finally:
        cc.close()


def _sas_config(tmp_path: Path) -> Path:
    raw = yaml.safe_load((ROOT / "configs" / "comau_smartsix_sas.yaml").read_text())
    # every check an event (tolerance 0) and often: where a result lands shows in the record
    raw["pipeline"][0]["params"]["cross_check"] = {"solver": "osqp", "every": 10, "tolerance": 0.0}
    raw["clock"] = "sim"
    raw.pop("driver", None)
    path = tmp_path / "sas_xcheck.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


def test_two_lockstep_sas_runs_with_the_cross_check_are_byte_identical(tmp_path):
    cfg = dataclasses.replace(load_config(_sas_config(tmp_path)), clock="sim")
    digests, events = [], []
    for i in range(2):
        rt = Runtime(cfg, driver="none", duration=0.6, record_dir=str(tmp_path / f"runs{i}"), record=True)
        res = rt.run()
        digests.append(hashlib.sha256(res.record.read_bytes()).hexdigest())
        events.append([e for e in load_record(res.record)["events"] if e["type"] == "sas_cross_check"])
    assert len(events[0]) >= 10, events[0]  # the checks did land in the record
    assert [(e["k"], e["sample"]) for e in events[0]] == [(e["k"], e["sample"]) for e in events[1]]
    assert digests[0] == digests[1]
