"""Adding a constraint to the scaling engine: one module (tests/speed_cap_constraint.py) and one
config entry. The published references honour it at every sample, checked by finite
differences of the published positions (independent of the engine)."""
from __future__ import annotations

import numpy as np
import pytest

from rtcore.config import load_config
from rtcore.runtime import Runtime
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

def _run(path, extra, tmp_path, seconds=2.0):
    import dataclasses
    cfg = load_config(ROOT / "configs" / path)
    spec = cfg.pipeline[0]
    params = {**spec.params, "constraints": extra} if extra else dict(spec.params)
    cfg = dataclasses.replace(cfg, pipeline=[dataclasses.replace(spec, params=params)], clock="sim")
    rt = Runtime(cfg, driver="none", duration=seconds, record_dir=str(tmp_path), record=True)
    res = rt.run()
    rec = np.load(res.record)
    return cfg, rec["q_ref"], cfg.period


def test_a_constraint_from_a_config_entry_holds_at_every_sample(tmp_path):
    cfg, q_free, T = _run("quanser_2r_tss.yaml", None, tmp_path / "free")
    vlim = np.asarray(cfg.target.velocity_max)
    # a cap at 60 % of the fastest joint speed the free run reaches, so that it binds
    fraction = 0.6 * float(np.max(np.abs(np.diff(q_free, axis=0)) / T / vlim))
    cap = {"type": "speed_cap_constraint:speed_cap", "params": {"fraction": fraction}}
    _, q, _ = _run("quanser_2r_tss.yaml", [cap], tmp_path / "cap")
    fd = np.abs(np.diff(q, axis=0)) / T
    # finite differences of a jerk-limited motion exceed the sampled speed by at most T a / 2
    slack = T * np.asarray(cfg.target.acceleration_max) / 2 + 1e-9
    assert np.all(fd <= fraction * vlim + slack), f"max FD speed / cap: {np.max(fd / (fraction * vlim)):.4f}"
    # premise: without the constraint the same run exceeds the cap (by 1 / 0.6)
    assert np.max(np.abs(np.diff(q_free, axis=0)) / T / (fraction * vlim)) > 1.5


def test_a_bad_constraint_entry_is_refused_with_its_key():
    from planners.tss.constraints import ConstraintContext, build_constraints

    ctx = ConstraintContext(2, 1e-3, "joint")
    with pytest.raises(ValueError, match=r"constraints\[0\]\.type"):
        build_constraints([{"type": "no_such_module:x"}], ctx)
    with pytest.raises(ValueError, match=r"constraints\[0\]\.params\.fraction: must be in"):
        build_constraints([{"type": "speed_cap_constraint:speed_cap", "params": {"fraction": 2}}],
                          ConstraintContext(2, 1e-3, "joint", target=None))


def test_the_same_constraint_module_serves_the_cartesian_tss(tmp_path):
    """The Comau line passes 1.8 cm from the wrist singularity: there R+ of a velocity-level
    constraint falls faster than the filter may brake (the reason for eqs. 3.48-3.49 and
    Algorithm 1), so the cap is a bound on the planned s-dot, not a guarantee at every sample;
    what is checked is that the entry reaches the engine and slows the run where it binds."""
    cfg, q_free, T = _run("comau_smartsix_tss.yaml", None, tmp_path / "free")
    vlim = np.asarray(cfg.target.velocity_max)
    peak = float(np.max(np.abs(np.diff(q_free, axis=0)) / T / vlim))
    cap = {"type": "speed_cap_constraint:speed_cap", "params": {"fraction": 0.5 * peak}}
    _, q, _ = _run("comau_smartsix_tss.yaml", [cap], tmp_path / "cap")
    capped = float(np.max(np.abs(np.diff(q, axis=0)) / T / vlim))
    assert capped < 0.6 * peak, (capped, peak)
