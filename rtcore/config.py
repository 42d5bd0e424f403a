"""YAML run configuration: load, validate, and describe the target.

Every validation error names the file, the key path (``pipeline[1].params``) and the reason, so a
user can fix a config without reading the source. Validation is explicit (no schema library) and
happens entirely at load: the loop never meets a malformed setting.
"""
from __future__ import annotations

import importlib
import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from drivers import BACKENDS
from rtcore.errors import ConfigError  # noqa: F401 - the config API raises it (leaf module)
from rtcore.limits import CONTAINS_ZERO, RANGE, STRADDLES_ZERO, limit_pair, number
from rtcore.limits import typename as _typename

CLOCKS = ("sim", "realtime")
OVERRUN_POLICIES = ("late", "safe_stop")
_ROBOT_NAME = re.compile(r"^[A-Za-z0-9_\-]+$")
_TYPE_PATH = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_]\w*$")
#: packages whose modules a config may name in ``type: "module:Class"`` without an allow-list
PROJECT_PACKAGES = ("rtcore", "planners", "drivers", "sim_backends")
#: what a CAN driver with ``emulated_drives`` (default on the virtual bus) runs against
DEFAULT_EMULATOR = "sim_backends.can_drives:EmulatedDriveGroup"
_MODULE_NAME = re.compile(r"^[A-Za-z_]\w*(\.[A-Za-z_]\w*)*$")


@dataclass(frozen=True)
class TargetSpec:
    """The robot: joint names and hard joint limits (SI units), one array entry per joint."""

    name: str
    joint_names: tuple[str, ...]
    position_min: np.ndarray
    position_max: np.ndarray
    velocity_min: np.ndarray
    velocity_max: np.ndarray
    acceleration_min: np.ndarray
    acceleration_max: np.ndarray
    jerk_min: np.ndarray
    jerk_max: np.ndarray
    initial: np.ndarray

    @property
    def n(self) -> int:
        return len(self.joint_names)

    def limits_dict(self) -> dict[str, list[list[float]]]:
        """JSON-able per-joint [min, max] limits (status topic, summary)."""
        pairs = {
            "position": (self.position_min, self.position_max),
            "velocity": (self.velocity_min, self.velocity_max),
            "acceleration": (self.acceleration_min, self.acceleration_max),
            "jerk": (self.jerk_min, self.jerk_max),
        }
        return {k: [[float(lo[i]), float(hi[i])] for i in range(self.n)] for k, (lo, hi) in pairs.items()}


@dataclass(frozen=True)
class TypeSpec:
    """A block or plant named by ``module:Class`` with its params and its key path in the file."""

    type: str
    params: dict[str, Any]
    key: str
    name: str | None = None
    allowed: tuple[str, ...] = PROJECT_PACKAGES  # importable module roots (``allowed_modules``)


@dataclass(frozen=True)
class SchedulerSpec:
    margin: float = 5.0e-4
    priority: int | None = None
    cpu: int | None = None
    lock_memory: bool = True
    freeze_gc: bool = True
    overrun_policy: str = "late"
    max_consecutive_overruns: int = 10


@dataclass(frozen=True)
class ScriptedCommand:
    """A command injected at a fixed sample index (deterministic, same decoder as the network)."""

    k: int
    payload: bytes


@dataclass(frozen=True)
class RunConfig:
    source: str
    target: TargetSpec
    period: float
    clock: str
    seed: int
    duration: float | None
    scheduler: SchedulerSpec
    guard_tolerance: float
    status_rate: float
    record_enabled: bool
    record_dir: str
    record_keep_seconds: float
    commands: tuple[ScriptedCommand, ...]
    pipeline: tuple[TypeSpec, ...]
    plant: TypeSpec | None
    driver_type: str
    driver_params: dict[str, Any]
    sections: dict[str, Any] = field(default_factory=dict)  # raw top-level sections (zenoh:, can:)
    restart: Any = None  # rtcore.restart.RestartSpec (defaults when None)
    #: the simulated hardware a driver may ask for (CAN: emulated CiA 402 drives on the virtual
    #: bus), declared like a plant: ``emulator: {type: "module:Class"}``
    emulator: TypeSpec | None = None

    @property
    def period_ns(self) -> int:
        return int(round(self.period * 1e9))

    def params_for_driver(self, driver_type: str) -> dict[str, Any]:
        """Params for ``driver_type``: the driver section if it is that type, else a top-level
        section of that name (``zenoh:``/``can:``), else empty (driver defaults)."""
        if driver_type == self.driver_type:
            return dict(self.driver_params)
        section = self.sections.get(driver_type)
        return dict(section) if isinstance(section, dict) else {}


# ---------------------------------------------------------------------------------------------
# small typed getters that raise ConfigError with the key path


class _Ctx:
    def __init__(self, source: str):
        self.source = source

    def fail(self, key: str, reason: str) -> ConfigError:
        return ConfigError(self.source, key, reason)

    def mapping(self, value: Any, key: str) -> dict:
        if not isinstance(value, dict):
            raise self.fail(key, f"expected a mapping, got {_typename(value)}")
        for k in value:
            if not isinstance(k, str):
                raise self.fail(key, f"keys must be strings, got {k!r}")
        return value

    def number(self, value: Any, key: str, *, positive: bool = False, nonneg: bool = False) -> float:
        return number(value, key, positive=positive, nonneg=nonneg, fail=self.fail)

    def integer(self, value: Any, key: str, *, lo: int | None = None, hi: int | None = None) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(key, f"expected an integer, got {_typename(value)}")
        if lo is not None and value < lo:
            raise self.fail(key, f"must be >= {lo}, got {value}")
        if hi is not None and value > hi:
            raise self.fail(key, f"must be <= {hi}, got {value}")
        return value

    def boolean(self, value: Any, key: str) -> bool:
        if not isinstance(value, bool):
            raise self.fail(key, f"expected true or false, got {_typename(value)}")
        return value

    def choice(self, value: Any, key: str, choices: tuple[str, ...]) -> str:
        if value not in choices:
            raise self.fail(key, f"must be one of {', '.join(choices)}; got {value!r}")
        return value

    def unknown_keys(self, mapping: dict, allowed: set[str], key: str) -> None:
        extra = sorted(set(mapping) - allowed)
        if extra:
            where = f"{key}.{extra[0]}" if key else extra[0]
            raise self.fail(where, f"unknown key (allowed: {', '.join(sorted(allowed))})")


_LIMIT_SIGN = {"position": RANGE, "velocity": CONTAINS_ZERO, "acceleration": STRADDLES_ZERO,
               "jerk": STRADDLES_ZERO}


def _limit_pair(ctx: _Ctx, value: Any, key: str, *, kind: str) -> tuple[float, float]:
    """A joint's limit of ``kind``: a scalar s (symmetric, [-s, s]) or a [min, max] pair."""
    return limit_pair(value, key, sign=_LIMIT_SIGN[kind], fail=ctx.fail)


def parse_target(ctx: _Ctx, raw: Any, key: str = "target") -> TargetSpec:
    raw = ctx.mapping(raw, key)
    ctx.unknown_keys(raw, {"name", "joints"}, key)
    if "name" not in raw:
        raise ctx.fail(f"{key}.name", "missing (the robot name used in Zenoh keys rtcore/<name>/...)")
    name = raw["name"]
    if not isinstance(name, str) or not _ROBOT_NAME.match(name):
        raise ctx.fail(f"{key}.name", f"must match [A-Za-z0-9_-]+ (it is a Zenoh key chunk), got {name!r}")
    joints = raw.get("joints")
    if not isinstance(joints, list) or not joints:
        raise ctx.fail(f"{key}.joints", f"expected a non-empty list of joints, got {_typename(joints)}")
    if len(joints) > 64:
        raise ctx.fail(f"{key}.joints", f"at most 64 joints, got {len(joints)}")
    names: list[str] = []
    cols: dict[str, list[float]] = {k: [] for k in (
        "pmin", "pmax", "vmin", "vmax", "amin", "amax", "jmin", "jmax", "init")}
    for i, j in enumerate(joints):
        jk = f"{key}.joints[{i}]"
        j = ctx.mapping(j, jk)
        ctx.unknown_keys(j, {"name", "position", "velocity", "acceleration", "jerk", "initial"}, jk)
        for req in ("name", "position", "velocity", "acceleration", "jerk"):
            if req not in j:
                raise ctx.fail(f"{jk}.{req}", "missing")
        jn = j["name"]
        if not isinstance(jn, str) or not jn:
            raise ctx.fail(f"{jk}.name", f"expected a non-empty string, got {jn!r}")
        if jn in names:
            raise ctx.fail(f"{jk}.name", f"duplicate joint name {jn!r}")
        names.append(jn)
        if not isinstance(j["position"], (list, tuple)):
            raise ctx.fail(f"{jk}.position", f"expected [min, max], got {_typename(j['position'])}")
        pmin, pmax = _limit_pair(ctx, j["position"], f"{jk}.position", kind="position")
        vmin, vmax = _limit_pair(ctx, j["velocity"], f"{jk}.velocity", kind="velocity")
        amin, amax = _limit_pair(ctx, j["acceleration"], f"{jk}.acceleration", kind="acceleration")
        jmin, jmax = _limit_pair(ctx, j["jerk"], f"{jk}.jerk", kind="jerk")
        if "initial" in j:
            init = ctx.number(j["initial"], f"{jk}.initial")
            if not pmin <= init <= pmax:
                raise ctx.fail(f"{jk}.initial", f"{init} outside position limits [{pmin}, {pmax}]")
        else:
            init = 0.0 if pmin <= 0.0 <= pmax else 0.5 * (pmin + pmax)
        for col, val in zip(cols, (pmin, pmax, vmin, vmax, amin, amax, jmin, jmax, init)):
            cols[col].append(val)
    arr = {k: np.array(v, dtype=np.float64) for k, v in cols.items()}
    for a in arr.values():
        a.setflags(write=False)
    return TargetSpec(
        name=name, joint_names=tuple(names),
        position_min=arr["pmin"], position_max=arr["pmax"],
        velocity_min=arr["vmin"], velocity_max=arr["vmax"],
        acceleration_min=arr["amin"], acceleration_max=arr["amax"],
        jerk_min=arr["jmin"], jerk_max=arr["jmax"], initial=arr["init"],
    )


def target_from_mapping(raw: Any, source: str = "<target>") -> TargetSpec:
    """A TargetSpec from the `target:` mapping of a config (same checks and errors)."""
    return parse_target(_Ctx(source), raw)


def _type_spec(ctx: _Ctx, raw: Any, key: str, allowed: tuple[str, ...] = PROJECT_PACKAGES) -> TypeSpec:
    raw = ctx.mapping(raw, key)
    ctx.unknown_keys(raw, {"type", "params", "name"}, key)
    t = raw.get("type")
    if not isinstance(t, str) or not _TYPE_PATH.match(t):
        raise ctx.fail(f"{key}.type", f"expected 'module:Class' (dotted module path), got {t!r}")
    params = raw.get("params", {})
    if params is None:
        params = {}
    ctx.mapping(params, f"{key}.params")
    name = raw.get("name")
    if name is not None and (not isinstance(name, str) or not name):
        raise ctx.fail(f"{key}.name", f"expected a non-empty string, got {name!r}")
    spec = TypeSpec(type=t, params=dict(params), key=key, name=name, allowed=allowed)
    _check_constraint_types(ctx, spec)
    return spec


def _check_constraint_types(ctx: _Ctx, spec: TypeSpec) -> None:
    """The entries of a block's ``constraints: [{type: "module:factory", params}]`` (the TSS
    blocks import each factory when they are built) obey the allow-list of ``type:``: checked
    here, at load, so a refused module is never imported. A malformed list or entry is left to the
    block, which reports it without importing anything."""
    entries = spec.params.get("constraints")
    if not isinstance(entries, list):
        return
    for j, entry in enumerate(entries):
        if not isinstance(entry, dict) or "type" not in entry:
            continue
        key = f"{spec.key}.params.constraints[{j}].type"
        t = entry["type"]
        if not isinstance(t, str) or not _TYPE_PATH.match(t):
            raise ctx.fail(key, f"expected 'module:factory' (dotted module path), got {t!r}")
        module_name = t.split(":")[0]
        if not module_allowed(module_name, spec.allowed):
            raise ctx.fail(key, _not_allowed(module_name))


def _not_allowed(module_name: str) -> str:
    return (f"module {module_name!r} is not allowed: types come from the project's packages "
            f"({', '.join(PROJECT_PACKAGES)}) or the modules listed in allowed_modules (not imported)")


def module_allowed(module_name: str, allowed: tuple[str, ...]) -> bool:
    """True if ``module_name`` is one of ``allowed`` or inside one of those packages."""
    return any(module_name == a or module_name.startswith(a + ".") for a in allowed)


def resolve_type(spec: TypeSpec, source: str, factory: str = "from_config",
                 signature: str = "(params, target, period)") -> type:
    """Import ``module:Class``; errors name the key path of the spec. Only modules of the project's
    packages and of the config's ``allowed_modules`` are imported: any other is refused first.
    The class must have the classmethod ``factory`` (blocks and plants: from_config)."""
    module_name, cls_name = spec.type.split(":")
    if not module_allowed(module_name, spec.allowed):
        raise ConfigError(source, f"{spec.key}.type", _not_allowed(module_name))
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ConfigError(source, f"{spec.key}.type", f"cannot import module {module_name!r}: {exc}") from exc
    cls = getattr(module, cls_name, None)
    if cls is None:
        raise ConfigError(source, f"{spec.key}.type", f"module {module_name!r} has no attribute {cls_name!r}")
    if not callable(getattr(cls, factory, None)):
        raise ConfigError(source, f"{spec.key}.type", f"{spec.type} has no {factory}{signature}")
    return cls


def _parse_scheduler(ctx: _Ctx, raw: dict, period: float) -> SchedulerSpec:
    sch_raw = ctx.mapping(raw.get("scheduler", {}) or {}, "scheduler")
    ctx.unknown_keys(sch_raw, {"margin", "priority", "cpu", "lock_memory", "freeze_gc", "overrun"}, "scheduler")
    margin = ctx.number(sch_raw.get("margin", 5.0e-4), "scheduler.margin", nonneg=True)
    if margin > period:
        # margin = period: never sleep, spin the whole period (keeps the core out of idle states)
        raise ctx.fail("scheduler.margin", f"spin margin {margin} must not exceed the period {period}")
    priority = sch_raw.get("priority")
    if priority is not None:
        priority = ctx.integer(priority, "scheduler.priority", lo=0)
    if priority is not None and margin >= period:
        raise ctx.fail("scheduler.margin", "spinning the whole period under SCHED_FIFO is throttled by the "
                       "kernel (sched_rt_runtime_us: the task is stopped ~50 ms every second); use a margin "
                       "shorter than the period, or no priority")
    cpu = sch_raw.get("cpu")
    if cpu is not None:
        cpu = ctx.integer(cpu, "scheduler.cpu", lo=0)
    ov = ctx.mapping(sch_raw.get("overrun", {}) or {}, "scheduler.overrun")
    ctx.unknown_keys(ov, {"policy", "max_consecutive"}, "scheduler.overrun")
    scheduler = SchedulerSpec(
        margin=margin, priority=priority, cpu=cpu,
        lock_memory=ctx.boolean(sch_raw.get("lock_memory", True), "scheduler.lock_memory"),
        freeze_gc=ctx.boolean(sch_raw.get("freeze_gc", True), "scheduler.freeze_gc"),
        overrun_policy=ctx.choice(ov.get("policy", "late"), "scheduler.overrun.policy", OVERRUN_POLICIES),
        max_consecutive_overruns=ctx.integer(ov.get("max_consecutive", 10), "scheduler.overrun.max_consecutive", lo=0),
    )
    return scheduler


def _parse_restart(ctx: _Ctx, raw: dict):
    from rtcore.restart import RestartSpec

    rs = ctx.mapping(raw.get("restart", {}) or {}, "restart")
    ctx.unknown_keys(rs, {"state_file", "tolerance", "joint_state_timeout"}, "restart")
    state_file = rs.get("state_file")
    if state_file is not None and (not isinstance(state_file, str) or not state_file):
        raise ctx.fail("restart.state_file", f"expected a file path, got {state_file!r}")
    restart = RestartSpec(state_file=state_file,
                          tolerance=ctx.number(rs.get("tolerance", 0.02), "restart.tolerance", nonneg=True),
                          joint_state_timeout=ctx.number(rs.get("joint_state_timeout", 0.3),
                                                         "restart.joint_state_timeout", nonneg=True))
    return restart


def _parse_commands(ctx: _Ctx, raw: dict, period: float) -> list:
    cmds_raw = raw.get("commands", []) or []
    if not isinstance(cmds_raw, list):
        raise ctx.fail("commands", f"expected a list of {{at, cmd}}, got {_typename(cmds_raw)}")
    commands = []
    for i, c in enumerate(cmds_raw):
        ck = f"commands[{i}]"
        c = ctx.mapping(c, ck)
        ctx.unknown_keys(c, {"at", "cmd"}, ck)
        at = ctx.number(c.get("at"), f"{ck}.at", nonneg=True)
        if "cmd" not in c:
            raise ctx.fail(f"{ck}.cmd", "missing")
        try:
            payload = json.dumps(c["cmd"], allow_nan=False).encode()
        except (TypeError, ValueError) as exc:
            raise ctx.fail(f"{ck}.cmd", f"not JSON-encodable: {exc}") from exc
        commands.append(ScriptedCommand(k=int(round(at / period)), payload=payload))
    commands.sort(key=lambda c: c.k)
    return commands


def _parse_allowed_modules(ctx: _Ctx, raw: dict) -> tuple[str, ...]:
    extra_raw = raw.get("allowed_modules", []) or []
    if not isinstance(extra_raw, list):
        raise ctx.fail("allowed_modules", f"expected a list of module or package names, got {_typename(extra_raw)}")
    for i, m in enumerate(extra_raw):
        if not isinstance(m, str) or not _MODULE_NAME.match(m):
            raise ctx.fail(f"allowed_modules[{i}]", f"expected a dotted module name, got {m!r}")
    allowed_modules = PROJECT_PACKAGES + tuple(extra_raw)
    return allowed_modules


def parse_config(raw: Any, source: str = "<config>") -> RunConfig:
    """Validate a parsed YAML document into a :class:`RunConfig`."""
    ctx = _Ctx(source)
    raw = ctx.mapping(raw, "")
    allowed = {"target", "period", "clock", "seed", "duration", "scheduler", "guard", "status",
               "record", "commands", "pipeline", "plant", "driver", "zenoh", "can", "description", "restart",
               "allowed_modules", "emulator"}
    ctx.unknown_keys(raw, allowed, "")
    if "target" not in raw:
        raise ctx.fail("target", "missing")
    target = parse_target(ctx, raw["target"])
    if "period" not in raw:
        raise ctx.fail("period", "missing (cycle period in seconds, e.g. 0.001)")
    period = ctx.number(raw["period"], "period", positive=True)
    if not 1e-5 <= period <= 1.0:
        raise ctx.fail("period", f"must be within [1e-5, 1] s, got {period}")
    if abs(period * 1e9 - round(period * 1e9)) > 1e-3:
        raise ctx.fail("period", f"must be a whole number of nanoseconds, got {period}")
    clock = ctx.choice(raw.get("clock", "sim"), "clock", CLOCKS)
    seed = ctx.integer(raw.get("seed", 0), "seed", lo=0)
    duration = raw.get("duration")
    if duration is not None:
        duration = ctx.number(duration, "duration", positive=True)

    scheduler = _parse_scheduler(ctx, raw, period)

    guard = ctx.mapping(raw.get("guard", {}) or {}, "guard")
    ctx.unknown_keys(guard, {"tolerance"}, "guard")
    tol = ctx.number(guard.get("tolerance", 1e-9), "guard.tolerance", nonneg=True)
    if tol > 0.1:
        raise ctx.fail("guard.tolerance", f"relative tolerance above 10 % defeats the guard, got {tol}")

    status = ctx.mapping(raw.get("status", {}) or {}, "status")
    ctx.unknown_keys(status, {"rate"}, "status")
    status_rate = ctx.number(status.get("rate", 10.0), "status.rate", positive=True)

    rec = ctx.mapping(raw.get("record", {}) or {}, "record")
    ctx.unknown_keys(rec, {"enabled", "dir", "keep_seconds"}, "record")
    rec_dir = rec.get("dir", "runs")
    if not isinstance(rec_dir, str) or not rec_dir:
        raise ctx.fail("record.dir", f"expected a directory path, got {rec_dir!r}")

    restart = _parse_restart(ctx, raw)

    commands = _parse_commands(ctx, raw, period)

    pipe_raw = raw.get("pipeline")
    if not isinstance(pipe_raw, list) or not pipe_raw:
        raise ctx.fail("pipeline", f"expected a non-empty list of blocks, got {_typename(pipe_raw)}")
    allowed_modules = _parse_allowed_modules(ctx, raw)
    pipeline = tuple(_type_spec(ctx, b, f"pipeline[{i}]", allowed_modules) for i, b in enumerate(pipe_raw))
    plant = raw.get("plant")
    plant_spec = _type_spec(ctx, plant, "plant", allowed_modules) if plant is not None else None
    emulator = raw.get("emulator", {"type": DEFAULT_EMULATOR})
    emulator_spec = _type_spec(ctx, emulator, "emulator", allowed_modules)

    drv = ctx.mapping(raw.get("driver", {"type": "none"}) or {"type": "none"}, "driver")
    driver_type = ctx.choice(drv.get("type", "none"), "driver.type", tuple(BACKENDS))
    driver_params = {k: v for k, v in drv.items() if k != "type"}
    sections = {}
    for sec in ("zenoh", "can"):
        if sec in raw:
            sections[sec] = ctx.mapping(raw[sec], sec)
    cfg = RunConfig(
        source=source, target=target, period=period, clock=clock, seed=seed, duration=duration,
        scheduler=scheduler, guard_tolerance=tol, status_rate=status_rate,
        record_enabled=ctx.boolean(rec.get("enabled", True), "record.enabled"),
        record_dir=rec_dir,
        record_keep_seconds=ctx.number(rec.get("keep_seconds", 120.0), "record.keep_seconds", positive=True),
        commands=tuple(commands), pipeline=pipeline, plant=plant_spec,
        driver_type=driver_type, driver_params=driver_params, sections=sections, restart=restart,
        emulator=emulator_spec,
    )
    # Driver params are validated by the driver's own parser so a typo fails at load.
    for dtype in {driver_type} | set(sections):
        validate_driver_params(cfg, dtype)
    return cfg


def validate_driver_params(cfg: RunConfig, driver_type: str) -> None:
    """Check the params of ``driver_type`` with the driver's own parser (ConfigError names the key)."""
    from drivers import driver_class
    from drivers.base import DriverContext

    key = "driver" if driver_type == cfg.driver_type else driver_type
    ctx = DriverContext(cfg.target, cfg.period, cfg.source, key, section=cfg.params_for_driver)
    driver_class(driver_type).validate(cfg.params_for_driver(driver_type), ctx)


def load_config_text(text: str, source: str = "<string>") -> RunConfig:
    try:
        raw = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        raise ConfigError(source, where, f"invalid YAML: {getattr(exc, 'problem', exc)}") from exc
    return parse_config(raw, source)


def load_config(path: str | Path) -> RunConfig:
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(str(path), "", f"cannot read: {exc.strerror or exc}") from exc
    return load_config_text(text, str(path))


DEFAULT_CONFIG = "quanser_2r_tss.yaml"  # the Quanser target in simulation: TSS + MuJoCo plant


def default_config_path() -> Path:
    """The embedded default: ``configs/quanser_2r_tss.yaml`` of a source checkout, else the copy
    packaged as ``rtcore/default.yaml``."""
    repo = Path(__file__).resolve().parent.parent / "configs" / DEFAULT_CONFIG
    if repo.is_file():
        return repo
    return Path(__file__).resolve().parent / "default.yaml"
