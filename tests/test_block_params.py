"""A bad param of a block or plant is a ConfigError naming ``<key>.params.<param key>``, down to the
entry that is wrong; a bug in a block's from_config is its own exception, never a config error."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from rtcore.config import ConfigError, load_config, load_config_text
from rtcore.runtime import build_pipeline

ROOT = Path(__file__).resolve().parent.parent


def _set(raw: dict, path: tuple, value) -> None:
    for k in path[:-1]:
        raw = raw[k]
    raw[path[-1]] = value


CASES = [  # config, where the bad value goes, the value, the key the error names
    ("quanser_2r.yaml", ("pipeline", 0, "params", "bounds_scale"), 2.0, "pipeline[0].params.bounds_scale"),
    ("quanser_2r.yaml", ("pipeline", 0, "params", "waypoints", 1, "q"), [0.1], "pipeline[0].params.waypoints[1].q"),
    ("quanser_2r_tss.yaml", ("pipeline", 0, "params", "time_law"), {"kind": "bump", "move_time": 5.0},
     "pipeline[0].params.time_law.move_time"),
    ("quanser_2r_tss.yaml", ("pipeline", 0, "params", "thresholds", "S_bar"), "high",
     "pipeline[0].params.thresholds.S_bar"),
    ("quanser_2r_tss.yaml", ("pipeline", 0, "params", "algorithm_2"), "printed",
     "pipeline[0].params.algorithm_2"),
    ("quanser_2r_tss.yaml", ("plant", "params", "encoder_counts"), 0, "plant.params.encoder_counts"),
    ("comau_smartsix_tss.yaml", ("pipeline", 0, "params", "path", "segments", 0, "line", "end"), [0.0, 0.0],
     "pipeline[0].params.path.segments[0].line.end"),
    ("comau_smartsix_tss.yaml", ("pipeline", 0, "params", "constraints"),
     [{"type": "joint_torque", "params": {"limit": [1.0, 2.0]}}], "pipeline[0].params.constraints[0].params.limit"),
    ("comau_smartsix_tss.yaml", ("pipeline", 0, "params", "singularity"), {"joint": 9},
     "pipeline[0].params.singularity.joint"),
    ("comau_smartsix_sas.yaml", ("pipeline", 0, "params", "longitudinal_limits"),
     {"velocity": -0.4, "acceleration": 15.0, "jerk": 1000.0}, "pipeline[0].params.longitudinal_limits.velocity"),
    ("comau_smartsix_sas.yaml", ("pipeline", 0, "params", "hybrid"), {"share": "most"},
     "pipeline[0].params.hybrid.share"),
    ("comau_smartsix_tss.yaml", ("plant", "params", "torque_limit"), [-1.0] * 6, "plant.params.torque_limit[0]"),
]


@pytest.mark.parametrize("config, where, value, key", CASES, ids=[c[3] for c in CASES])
def test_a_bad_param_names_its_key_path(config, where, value, key):
    path = ROOT / "configs" / config
    raw = yaml.safe_load(path.read_text())
    if where[0] == "plant" and raw.get("plant") is None:
        pytest.skip(f"{config} has no plant")
    _set(raw, where, value)
    with pytest.raises(ConfigError) as ei:
        build_pipeline(load_config_text(yaml.safe_dump(raw), str(path)))
    assert ei.value.key == key, str(ei.value)
    assert ei.value.source == str(path)


@pytest.mark.parametrize("bug, exc", [("type", TypeError), ("key", KeyError)])
def test_a_bug_in_from_config_is_a_traceback_not_a_config_error(tmp_path, bug, exc):
    from runtime_helpers import write_config

    cfg = load_config(write_config(tmp_path, f"""
period: 0.001
pipeline:
  - {{type: "runtime_blocks:BuggyBlock", params: {{bug: {bug}}}}}
"""))
    with pytest.raises(exc) as ei:
        build_pipeline(cfg)
    assert not isinstance(ei.value, ConfigError)


def test_constraints_reading_the_accumulated_bounds_apply_after_the_intervals():
    """The junction cap brakes with the deceleration the other constraints leave (raw S-): given
    before the joint limits, it must still see them -- the engine applies it after them."""
    from planners.paths.joint import make_path
    from planners.time_laws.cyclic import CyclicRampTimeLaw
    from planners.tss.constraints import ConstraintContext, build_constraint, junctions, ordered, reads_bounds
    from planners.tss.engine import TrajectoryScaler
    from planners.tss.joint_tss import JointLimits, JointTSS

    n = 2
    one = np.ones(n)
    tss = JointTSS(make_path("path1"), CyclicRampTimeLaw(), 1e-3,
                   JointLimits(-6 * one, 6 * one, -70 * one, 70 * one, -3000 * one, 3000 * one,
                               -5 * one, 5 * one, -35 * one, 35 * one), None, None)
    junc = build_constraint(junctions, {"table": [[0.5, 0.05]]}, ConstraintContext(n, 1e-3, "joint"))
    assert reads_bounds(junc) and not any(reads_bounds(c) for c in tss.constraints)
    first = [junc, *tss.constraints]
    assert ordered(first)[-1] is junc
    bounds = {}
    for name, cons in (("junction given first", first), ("junction given last", [*tss.constraints, junc]),
                       ("no junction", list(tss.constraints))):
        eng = TrajectoryScaler(1e-3, n, "jerk", tss.law_record, tss.path_record, tss.sample, cons)
        bounds[name] = eng.evaluate_bounds(0.45, 0.5, 0.0)
    np.testing.assert_array_equal(bounds["junction given first"], bounds["junction given last"])
    # premise: the cap binds, and only with the joint limits' deceleration (the engine's initial
    # bounds are unbounded: a cap applied before them would not bind)
    assert bounds["junction given last"][1] < bounds["no junction"][1]
