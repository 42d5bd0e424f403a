"""Config loading and validation: every error names the file, the key path and the reason."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rtcore.config import ConfigError, default_config_path, load_config, load_config_text
from runtime_helpers import loadable_config, write_config

ROOT = Path(__file__).resolve().parent.parent
PIPE = """
period: 0.001
pipeline:
  - {type: joint_filter}
"""


def test_valid_config_builds_target_arrays(tmp_path):
    cfg = load_config(write_config(tmp_path, PIPE))
    t = cfg.target
    assert t.name == "testbot" and t.joint_names == ("theta1", "theta2")
    np.testing.assert_array_equal(t.velocity_min, [-6.0, -4.0])
    np.testing.assert_array_equal(t.velocity_max, [6.0, 6.0])
    np.testing.assert_array_equal(t.jerk_min, [-3000.0, -2000.0])
    np.testing.assert_array_equal(t.initial, [0.0, 0.0])
    assert cfg.period_ns == 1_000_000 and cfg.clock == "sim" and cfg.driver_type == "none"
    with pytest.raises(ValueError):
        t.position_min[0] = 3.0  # limits are read-only


def _error(tmp_path, body, target=None) -> ConfigError:
    text = body if target is None else target
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as ei:
        load_config(path)
    err = ei.value
    assert err.source == str(path)
    assert str(err).startswith(f"{path}: ")
    return err


BASE_TARGET = """
target:
  name: r
  joints:
    - {name: a, position: [-1, 1], velocity: 1, acceleration: 10, jerk: 100}
"""


@pytest.mark.parametrize("body, key, words", [
    (BASE_TARGET.replace("name: r", "name: 'r/x'") + PIPE, "target.name", "Zenoh"),
    (BASE_TARGET.replace("velocity: 1,", "velocity: [0.5, 1],") + PIPE, "target.joints[0].velocity", "min <= 0"),
    (BASE_TARGET.replace("acceleration: 10", "acceleration: [-1, 0]") + PIPE, "target.joints[0].acceleration",
     "min < 0 < max"),
    (BASE_TARGET.replace("jerk: 100", "jerk: -5") + PIPE, "target.joints[0].jerk", "> 0"),
    (BASE_TARGET.replace("position: [-1, 1]", "position: [1, -1]") + PIPE, "target.joints[0].position", "min must be < max"),
    (BASE_TARGET.replace("jerk: 100}", "jerk: 100, initial: 2}") + PIPE, "target.joints[0].initial", "outside"),
    (BASE_TARGET.replace("jerk: 100}", "jerk: 100, colour: red}") + PIPE, "target.joints[0].colour", "unknown key"),
    (BASE_TARGET + PIPE.replace("0.001", "-1"), "period", "> 0"),
    (BASE_TARGET + PIPE.replace("0.001", ".nan"), "period", "finite"),
    (BASE_TARGET + PIPE + "clock: wall\n", "clock", "sim, realtime"),
    (BASE_TARGET + PIPE.replace('joint_filter', '"no colon"'), "pipeline[0].type", "module:Class"),
    (BASE_TARGET + "period: 0.001\npipeline: []\n", "pipeline", "non-empty"),
    (BASE_TARGET + PIPE + "scheduler: {margin: 0.002}\n", "scheduler.margin", "must not exceed the period"),
    (BASE_TARGET + PIPE + "scheduler: {margin: 0.001, priority: 80}\n", "scheduler.margin", "throttled"),
    (BASE_TARGET + PIPE + "scheduler: {overrun: {policy: skip}}\n", "scheduler.overrun.policy", "late, safe_stop"),
    (BASE_TARGET + PIPE + "driver: {type: ethercat}\n", "driver.type", "zenoh, can, none"),
    (BASE_TARGET + PIPE + "driver: {type: zenoh, listen: [7447]}\n", "driver.listen", "endpoints"),
    (BASE_TARGET + PIPE + "driver: {type: zenoh, config: {transport: {nonsense: 1}}}\n", "driver.config",
     "transport/nonsense"),
    (BASE_TARGET + PIPE + "driver: {type: can, joints: [{node_id: 0}]}\n", "driver.joints[0].node_id", "[1, 127]"),
    (BASE_TARGET + PIPE + "driver: {type: can, interface: udp_multicast}\n", "driver.interface", "not allowed"),
    (BASE_TARGET + PIPE + "can: {bitrate: 5}\n", "can.bitrate", "bit rate"),
    (BASE_TARGET + PIPE + "commands: [{at: 1.0}]\n", "commands[0].cmd", "missing"),
    (BASE_TARGET + PIPE + "plant: 3\n", "plant", "mapping"),
    (BASE_TARGET + PIPE + "colour: red\n", "colour", "unknown key"),
    (PIPE, "target", "missing"),
])
def test_errors_name_key_and_reason(tmp_path, body, key, words):
    err = _error(tmp_path, body)
    assert err.key == key, str(err)
    assert words in err.reason, str(err)


def test_yaml_syntax_error_names_line(tmp_path):
    err = _error(tmp_path, "target: {name: x\nperiod: [\n")
    assert "line" in err.key and "invalid YAML" in err.reason


def test_unreadable_file():
    with pytest.raises(ConfigError) as ei:
        load_config("/nonexistent/rtcore.yaml")
    assert "cannot read" in ei.value.reason


def test_scalar_and_pair_limits_and_scripted_commands():
    cfg = load_config_text(BASE_TARGET + PIPE + """
commands:
  - {at: 0.5, cmd: {type: speed, factor: 0.5}}
  - {at: 0.1, cmd: {type: stop}}
""", "inline")
    assert [c.k for c in cfg.commands] == [100, 500]  # sorted by sample index
    assert cfg.commands[0].payload == b'{"type": "stop"}'


def test_driver_params_from_top_level_section():
    cfg = load_config_text(BASE_TARGET + PIPE + "driver: {type: zenoh, listen: ['tcp/127.0.0.1:9999']}\n"
                           "can: {channel: bench}\n", "inline")
    assert cfg.params_for_driver("zenoh") == {"listen": ["tcp/127.0.0.1:9999"]}
    assert cfg.params_for_driver("can") == {"channel": "bench"}
    assert cfg.params_for_driver("none") == {}


@pytest.mark.parametrize("path", sorted((ROOT / "configs").glob("*.yaml")), ids=lambda p: p.name)
def test_shipped_configs_validate(path, tmp_path):
    path = loadable_config(path, tmp_path)
    cfg = load_config(path)
    assert cfg.target.n >= 1


def test_embedded_default_is_the_quanser_config():
    assert default_config_path() == ROOT / "configs" / "quanser_2r_tss.yaml"
    packaged = ROOT / "rtcore" / "default.yaml"
    assert packaged.read_text() == (ROOT / "configs" / "quanser_2r_tss.yaml").read_text(), (
        "rtcore/default.yaml is the packaged copy of configs/quanser_2r_tss.yaml: copy it again")
    assert load_config(packaged).target.name == "quanser_2r"


def test_a_type_outside_the_allow_list_is_refused_at_load():
    with pytest.raises(ConfigError) as ei:
        load_config_text(BASE_TARGET + "period: 0.001\npipeline:\n  - {type: 'nonexistent_pkg.blocks:X'}\n", "inline.yaml")
    assert ei.value.key == "pipeline[0].type" and "module 'nonexistent_pkg.blocks' is not allowed" in ei.value.reason
    with pytest.raises(ConfigError, match=r"unknown block kind 'joint_tsss'.*kinds: joint_filter, joint_tss"):
        load_config_text(BASE_TARGET + "period: 0.001\npipeline:\n  - {type: joint_tsss}\n", "inline.yaml")


@pytest.mark.parametrize("type_path, words", [
    ("rtcore.nonexistent:X", "cannot import module 'rtcore.nonexistent'"),
    ("rtcore.config:NoSuchBlock", "has no attribute 'NoSuchBlock'"),
    ("rtcore.config:ConfigError", "has no from_config"),
])
def test_block_type_errors_name_the_key(type_path, words):
    from rtcore.runtime import build_pipeline

    cfg = load_config_text(BASE_TARGET + f"period: 0.001\npipeline:\n  - {{type: '{type_path}'}}\n", "inline.yaml")
    with pytest.raises(ConfigError) as ei:
        build_pipeline(cfg)
    assert ei.value.key == "pipeline[0].type" and words in ei.value.reason


def test_type_outside_the_project_is_refused_without_importing(tmp_path):
    """``rtcore check`` of a config naming another installed module: refused with file, key and
    reason, and the module is never imported (a module with import-time side effects)."""
    import subprocess
    import sys

    mod = tmp_path / "sidefx_mod.py"
    flag = tmp_path / "imported.flag"
    mod.write_text(f"open({str(flag)!r}, 'w').write('x')\nclass B:\n    @classmethod\n"
                   "    def from_config(cls, p, t, T):\n        return cls()\n")
    cfg = tmp_path / "c.yaml"
    cfg.write_text(BASE_TARGET + "period: 0.001\npipeline:\n  - {type: 'sidefx_mod:B'}\n")
    env = {"PYTHONPATH": f"{ROOT}:{tmp_path}", "PATH": "/usr/bin:/bin",
           "NUMBA_CACHE_DIR": __import__("os").environ.get("NUMBA_CACHE_DIR", "/tmp/numba")}
    out = subprocess.run([sys.executable, "-m", "rtcore.cli", "check", str(cfg)], capture_output=True, text=True,
                         env=env, timeout=120)
    assert out.returncode != 0
    assert str(cfg) in out.stderr and "pipeline[0].type" in out.stderr and "not allowed" in out.stderr
    assert not flag.exists()
    # listed in allowed_modules, the same module is imported and built
    cfg.write_text(BASE_TARGET + "period: 0.001\nallowed_modules: [sidefx_mod]\npipeline:\n  - {type: 'sidefx_mod:B'}\n")
    from rtcore.config import module_allowed

    assert module_allowed("sidefx_mod", load_config(cfg).pipeline[0].allowed)
    assert not module_allowed("sidefx_mod_evil", load_config(cfg).pipeline[0].allowed)


@pytest.mark.parametrize("value, key", [("runtime_blocks", "allowed_modules"), ([3], "allowed_modules[0]"),
                                        (["bad name"], "allowed_modules[0]")])
def test_allowed_modules_is_validated(value, key):
    with pytest.raises(ConfigError) as ei:
        load_config_text(BASE_TARGET + f"period: 0.001\nallowed_modules: {value!r}\npipeline:\n"
                         "  - {type: joint_filter}\n", "inline.yaml")
    assert ei.value.key == key


def _tss_config_with_constraints(tmp_path, constraints, allowed_modules=None) -> Path:
    import yaml

    raw = yaml.safe_load((ROOT / "configs" / "quanser_2r_tss.yaml").read_text())
    raw["pipeline"][0]["params"]["constraints"] = constraints
    if allowed_modules is not None:
        raw["allowed_modules"] = allowed_modules
    path = tmp_path / "tss.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


def test_constraint_type_outside_the_project_is_refused_at_load_without_importing(tmp_path, monkeypatch):
    """A TSS block's ``constraints: [{type: ...}]`` obeys the same allow-list as ``type:``: refused
    at load with file, key and reason, the module never imported (its import writes a flag);
    listed in allowed_modules, the same module is imported when the block is built."""
    import sys

    from rtcore.runtime import build_pipeline

    flag = tmp_path / "imported.flag"
    (tmp_path / "sidefx_constraint.py").write_text(
        f"open({str(flag)!r}, 'w').write('x')\nfrom speed_cap_constraint import speed_cap\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    entry = {"type": "sidefx_constraint:speed_cap", "params": {"fraction": 0.5}}
    path = _tss_config_with_constraints(tmp_path, [entry])
    with pytest.raises(ConfigError) as ei:
        load_config(path)
    assert ei.value.source == str(path) and ei.value.key == "pipeline[0].params.constraints[0].type"
    assert "'sidefx_constraint' is not allowed" in ei.value.reason
    assert not flag.exists() and "sidefx_constraint" not in sys.modules
    # a malformed type path is refused at load too, with the entry's key
    with pytest.raises(ConfigError) as ei:
        load_config(_tss_config_with_constraints(tmp_path, [{"type": "no colon"}]))
    assert ei.value.key == "pipeline[0].params.constraints[0].type" and "module:factory" in ei.value.reason

    cfg = load_config(_tss_config_with_constraints(tmp_path, [entry], ["sidefx_constraint"]))
    kinds = [rec.dtype.names[0] for rec in build_pipeline(cfg).blocks[0].tss.constraints]
    assert flag.exists() and "speed_cap" in kinds
    sys.modules.pop("sidefx_constraint", None)


def test_project_and_allowed_constraint_modules_load(tmp_path):
    """The project's own constraint factories need no allow-list; a test module listed in
    allowed_modules (tests/speed_cap_constraint.py) loads and is built into the block."""
    from rtcore.runtime import build_pipeline

    torque = {"type": "planners.tss.constraints.joint_torque:joint_torque", "params": {"limit": [1.0, 1.0]}}
    cfg = load_config(_tss_config_with_constraints(tmp_path, [torque]))
    assert cfg.pipeline[0].params["constraints"] == [torque]
    cap = {"type": "speed_cap_constraint:speed_cap", "params": {"fraction": 0.5}}
    with pytest.raises(ConfigError, match=r"constraints\[0\]\.type.*not allowed"):
        load_config(_tss_config_with_constraints(tmp_path, [cap]))
    cfg = load_config(_tss_config_with_constraints(tmp_path, [cap], ["speed_cap_constraint"]))
    kinds = [rec.dtype.names[0] for rec in build_pipeline(cfg).blocks[0].tss.constraints]
    assert "speed_cap" in kinds


@pytest.mark.parametrize("limit, reason", [("[-1, 0]", "need min < 0 < max, got [-1.0, 0.0]"),
                                           ("-5", "must be > 0, got -5.0"),
                                           ("[-1, 2, 3]", "expected a number or [min, max], got a list of 3")])
def test_a_bad_limit_reads_the_same_in_the_target_and_in_a_planners_params(tmp_path, limit, reason):
    """One parser (rtcore.contracts.limits): a target's jerk limit and a planner's Cartesian limit refuse
    the same value with the same reason; the target's error names the file and the key."""
    import yaml

    from planners.tss.limits import limit_pairs

    err = _error(tmp_path, BASE_TARGET.replace("jerk: 100", f"jerk: {limit}") + PIPE)
    assert err.key == "target.joints[0].jerk" and err.reason == reason
    with pytest.raises(ValueError) as ei:
        limit_pairs([yaml.safe_load(limit)] * 6, 6, "cartesian_limits.jerk")
    assert str(ei.value) == f"cartesian_limits.jerk[0]: {reason}"
