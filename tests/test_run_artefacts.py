"""The end of a run always writes what it can: non-finite numbers are encoded (never a
``ValueError: Out of range float values are not JSON compliant``), and one artefact that cannot be
written (record.npz, timing.npz, summary.json) never loses the others."""
from __future__ import annotations

import json
import math
import pathlib

import pytest

import rtcore.recording as recording
from rtcore.config import load_config
from rtcore.recording import load_record
from rtcore.runtime import Runtime
from runtime_helpers import write_config

BODY = """
period: 0.001
clock: sim
duration: 0.05
pipeline:
  - type: "runtime_blocks:{block}"
driver: {{type: none}}
"""


def strict_json(text: str):
    """JSON as the standard has it: Infinity and NaN are not numbers."""
    def refuse(name):
        raise ValueError(f"not JSON: {name}")
    return json.loads(text, parse_constant=refuse)


def runtime(tmp_path, block="SineBlock") -> Runtime:
    cfg = load_config(write_config(tmp_path, BODY.format(block=block)))
    return Runtime(cfg, record_dir=str(tmp_path / "runs"))


def test_non_finite_numbers_in_events_and_status_are_written_as_strings(tmp_path):
    from rtcore.contracts.json_encoding import number

    res = runtime(tmp_path, "NonFiniteBlock").run()
    assert res.record is not None and res.record.exists()
    rec = load_record(res.record)
    ev = next(e for e in rec["events"] if e["type"] == "sas_cross_check")
    assert ev["disagreement"] == "inf" and ev["spread"] == ["-inf", "nan"] and ev["np"] == "inf"
    assert number(ev["disagreement"]) == math.inf and math.isnan(number(ev["spread"][1]))
    summary = strict_json((res.run_dir / "summary.json").read_text())
    assert summary["blocks"]["nonfinite"] == {"worst": "nan", "best": "inf", "arr": [1.0, "inf"]}
    assert "write_errors" not in summary


def test_dumps_is_plain_json_dumps_without_non_finite_values():
    from rtcore.contracts.json_encoding import dumps

    doc = {"b": [1.0, 2, "x", None], "a": {"c": True}}
    assert dumps(doc, sort_keys=True) == json.dumps(doc, sort_keys=True, allow_nan=False)
    strict_json(dumps({"x": [math.inf, -math.inf, math.nan]}))


def test_a_record_that_cannot_be_written_keeps_timing_summary_and_journal(tmp_path, monkeypatch):
    real = recording.write_npz

    def failing(path, arrays):
        if pathlib.Path(path).name == "record.npz":
            raise OSError(28, "No space left on device")
        return real(path, arrays)

    monkeypatch.setattr(recording, "write_npz", failing)
    res = runtime(tmp_path).run()  # the end of the run does not raise
    run_dir = res.run_dir
    assert res.record is None and not (run_dir / "record.npz").exists()
    summary = strict_json((run_dir / "summary.json").read_text())
    assert "No space left" in summary["write_errors"]["record.npz"]
    assert (run_dir / "timing.npz").exists()
    rec = load_record(run_dir)  # the journal stayed: the record is read from it
    assert rec["meta"].get("journal") and len(rec["seq"]) == res.summary["cycles"]


def test_a_summary_that_cannot_be_written_keeps_the_record(tmp_path, monkeypatch):
    real = pathlib.Path.write_text

    def failing(self, *a, **kw):
        if self.name.startswith("summary.json"):
            raise OSError(5, "Input/output error")
        return real(self, *a, **kw)

    monkeypatch.setattr(pathlib.Path, "write_text", failing)
    res = runtime(tmp_path).run()
    assert res.record is not None and res.record.exists()
    assert (res.run_dir / "timing.npz").exists()
    assert "Input/output error" in res.summary["write_errors"]["summary.json"]
    assert len(load_record(res.record)["seq"]) == res.summary["cycles"]


@pytest.mark.parametrize("obj", [{"x": float("nan")}, [float("inf")], {"deep": [{"y": -float("inf")}]}])
def test_event_log_publishes_non_finite_events(obj):
    """The Zenoh events/status payloads use the same encoding."""
    from drivers.zenoh.link import ZenohLink
    from drivers.zenoh.session import ZenohSettings

    sent = []

    class Pub:
        def put(self, payload):
            sent.append(payload)

    link = ZenohLink("r", 2, ZenohSettings())
    link._pub_events = link._pub_status = Pub()
    link.publish_event({"type": "x", "v": obj})
    link.publish_status({"v": obj})
    for payload in sent:
        strict_json(payload)
