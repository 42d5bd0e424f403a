"""A block that stops on its path by itself is a stop the runtime knows: the SAS whose EBE LP has
no solution at the programmed speed (``stop_on_infeasible``) brakes along its path; the
supervisor reports it as a path stop (safe_stop, then stopped) and ``resume`` continues, as
after an operator's stop. Before, the supervisor stayed "running", a ``resume`` was refused as
"not stopped" and only a restart got the block moving again.
"""
from __future__ import annotations

import copy
import dataclasses
from pathlib import Path

import yaml

from planners.sas import SASBlock
from rtcore.config import ScriptedCommand, load_config
from rtcore.runtime import Runtime
from tests.sas_helpers import seed_line

ROOT = Path(__file__).resolve().parent.parent


def _infeasible_sas_config(tmp_path: Path) -> Path:
    """The shipped SAS config as it was before the look-ahead OM (the seed's OM, ``lookahead: 0``,
    λ a quarter of the seed's; the look-ahead OM passes this line) on a line 12 mm from the singular
    point (infeasible at 0.4 m/s), started at that line's start."""
    raw = yaml.safe_load((ROOT / "configs" / "comau_smartsix_sas.yaml").read_text())
    params = raw["pipeline"][0]["params"]
    params.pop("cross_check", None)
    params["sas"].update(lookahead=0.0, lambda1=7.0 / 1800.0, lambda2=1.0 / 9000.0)
    z = float(seed_line(0.012).segments[0].start[2])
    params["path"] = {"segments": [{"line": {"start": [0.65, 0.83, z], "end": [-0.2, 0.83, z]}}],
                      "orientation": params["path"]["orientation"]}
    params["time_law"] = {"type": "step"}
    q0 = SASBlock.from_config(copy.deepcopy(params), None, raw["period"]).sas.q_start
    for joint, q in zip(raw["target"]["joints"], q0):
        joint["initial"] = float(q)
    raw["clock"] = "sim"
    raw.pop("scheduler", None)
    p = tmp_path / "sas_infeasible.yaml"
    p.write_text(yaml.safe_dump(raw))
    return p


def test_the_sas_self_stop_is_a_path_stop_that_resume_continues(tmp_path):
    cfg = load_config(_infeasible_sas_config(tmp_path))
    k_resume = int(round(3.2 / cfg.period))
    cfg = dataclasses.replace(cfg, commands=(ScriptedCommand(k_resume, b'{"type": "resume", "id": "go"}'),))
    rt = Runtime(cfg, driver="none", duration=4.0, record=False, record_dir=str(tmp_path))
    rt.run()
    events = list(rt.events.events)
    kinds = [e["type"] for e in events]
    assert "sas_lp_infeasible" in kinds
    stops = [e for e in events if e["type"] == "safe_stop" and "EBE LP infeasible" in str(e.get("reason"))]
    assert stops and stops[0]["stop_kind"] == "path", kinds
    stopped = [e for e in events if e["type"] == "stopped" and e["k"] > stops[0]["k"]]
    assert stopped and stopped[0]["k"] < k_resume
    answer = next(e for e in events if e.get("id") == "go")
    assert answer["type"] == "command_accepted", answer
    assert any(e["type"] == "resumed" and e["k"] >= k_resume for e in events)
