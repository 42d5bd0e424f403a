"""YAML run configuration: load, validate, and describe the target.

Every validation error names the file, the key path (``pipeline[1].params``) and the reason, so a
user can fix a config without reading the source. Validation is explicit (no schema library) and
happens entirely at load: the loop never meets a malformed setting.
"""
from __future__ import annotations

import json
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from rtcore.contracts import kernels, registry
from rtcore.contracts import params as readers
from rtcore.contracts.errors import ConfigError  # noqa: F401 - the config API raises it
from rtcore.contracts.limits import typename as _typename
from rtcore.contracts.registry import PROJECT_PACKAGES, module_allowed  # noqa: F401 - re-exported
from rtcore.contracts.target import TargetSpec, parse_target as _parse_target  # noqa: F401 - re-exported

CLOCKS = ("sim", "realtime")
OVERRUN_POLICIES = ("late", "safe_stop")
#: what a CAN driver with ``emulated_drives`` (default on the virtual bus) runs against
DEFAULT_EMULATOR = "cia402_drives"
_MODULE_NAME = re.compile(r"^[A-Za-z_]\w*(\.[A-Za-z_]\w*)*$")


@dataclass(frozen=True)
class TypeSpec:
    """A block, plant or emulator named by its registered kind (or an allowed ``module:Class``),
    with its params and its key path in the file."""

    type: str
    params: dict[str, Any]
    key: str
    name: str | None = None
    allowed: tuple[str, ...] = PROJECT_PACKAGES  # importable module roots (``allowed_modules``)
    table: str = "block"  # the registry table the kind is looked up in

    @property
    def deprecation(self) -> str | None:
        """The message when the spec names an old ``module:Class`` of a registered kind."""
        return registry.deprecation(self.type)


@dataclass(frozen=True)
class RestartSpec:
    """``restart:``: where the last published reference is persisted and how far a start may be."""

    state_file: str | None = None  # None: <record.dir>/<robot>.state
    tolerance: float = 0.02  # rad (or m) per joint
    joint_state_timeout: float = 0.3  # s to wait for a downstream controller's answer
    #: approach move to the initial position when the robot is farther than ``tolerance``: the
    #: fraction of the limits it moves with (None: refuse such a start)
    approach: float | None = None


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
class ScriptedFault:
    """A fault injected into an emulated CiA 402 drive at a fixed sample index (``faults:``)."""

    k: int
    node: int
    kind: str
    key: str


FAULT_KINDS = ("fault", "fault_cause", "silence", "clear")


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
    restart: RestartSpec = field(default_factory=RestartSpec)
    #: the simulated hardware a driver may ask for (CAN: emulated CiA 402 drives on the virtual
    #: bus), declared like a plant: ``emulator: {type: cia402_drives}``
    emulator: TypeSpec | None = None
    #: faults injected into the emulated drives in sample time (a HIL scenario as a config)
    faults: tuple[ScriptedFault, ...] = ()

    @property
    def deprecations(self) -> list[str]:
        """``"<file>: <key>: <message>"`` for every type named by an old ``module:Class`` path."""
        specs = [*self.pipeline, self.plant, self.emulator]
        return [f"{self.source}: {s.key}.type: {s.deprecation}" for s in specs if s is not None and s.deprecation]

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

    # the readers of rtcore.contracts.params, failing with this file's ConfigError
    def mapping(self, value: Any, key: str) -> dict:
        return readers.mapping(value, key, optional=False, fail=self.fail)

    def number(self, value: Any, key: str, *, positive: bool = False, nonneg: bool = False) -> float:
        return readers.number(value, key, positive=positive, nonneg=nonneg, fail=self.fail)

    def integer(self, value: Any, key: str, *, lo: int | None = None, hi: int | None = None) -> int:
        return readers.integer(value, key, lo=lo, hi=hi, fail=self.fail)

    def boolean(self, value: Any, key: str) -> bool:
        return readers.boolean(value, key, fail=self.fail)

    def choice(self, value: Any, key: str, choices: tuple[str, ...]) -> str:
        return readers.choice(value, key, choices, fail=self.fail)

    def unknown_keys(self, mapping: dict, allowed: set[str], key: str) -> None:
        readers.unknown_keys(mapping, allowed, key, fail=self.fail)


def parse_target(ctx: _Ctx, raw: Any, key: str = "target") -> TargetSpec:
    return _parse_target(raw, ctx.source, key)


def target_from_mapping(raw: Any, source: str = "<target>") -> TargetSpec:
    """A TargetSpec from the `target:` mapping of a config (same checks and errors)."""
    return _parse_target(raw, source)


def _type_spec(ctx: _Ctx, raw: Any, key: str, allowed: tuple[str, ...] = PROJECT_PACKAGES,
               table: str = "block") -> TypeSpec:
    raw = ctx.mapping(raw, key)
    ctx.unknown_keys(raw, {"type", "params", "name"}, key)
    t = raw.get("type")
    reason = registry.check_name(t, table, allowed)
    if reason is not None:
        raise ctx.fail(f"{key}.type", reason)
    params = raw.get("params", {})
    if params is None:
        params = {}
    ctx.mapping(params, f"{key}.params")
    name = raw.get("name")
    if name is not None and (not isinstance(name, str) or not name):
        raise ctx.fail(f"{key}.name", f"expected a non-empty string, got {name!r}")
    spec = TypeSpec(type=t, params=dict(params), key=key, name=name, allowed=allowed, table=table)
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
        reason = registry.check_name(entry["type"], "constraint", spec.allowed)
        if reason is not None:
            raise ctx.fail(f"{spec.key}.params.constraints[{j}].type", reason)


def resolve_type(spec: TypeSpec, source: str, factory: str = "from_config",
                 signature: str = "(params, target, period)") -> type:
    """Import the spec's kind (or allowed ``module:Class``); errors name its key path. Only the
    project's packages and the config's ``allowed_modules`` are imported: any other is refused
    first. The class must have the classmethod ``factory`` (blocks and plants: from_config)."""
    return registry.resolve(spec.type, spec.table, source, f"{spec.key}.type", spec.allowed, factory, signature)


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


def _parse_restart(ctx: _Ctx, raw: dict) -> RestartSpec:
    rs = ctx.mapping(raw.get("restart", {}) or {}, "restart")
    ctx.unknown_keys(rs, {"state_file", "tolerance", "joint_state_timeout", "approach"}, "restart")
    state_file = rs.get("state_file")
    if state_file is not None and (not isinstance(state_file, str) or not state_file):
        raise ctx.fail("restart.state_file", f"expected a file path, got {state_file!r}")
    restart = RestartSpec(state_file=state_file,
                          tolerance=ctx.number(rs.get("tolerance", 0.02), "restart.tolerance", nonneg=True),
                          joint_state_timeout=ctx.number(rs.get("joint_state_timeout", 0.3),
                                                         "restart.joint_state_timeout", nonneg=True),
                          approach=_parse_approach(ctx, rs.get("approach", False), "restart.approach"))
    return restart


DEFAULT_APPROACH_SCALE = 0.2


def _parse_approach(ctx: _Ctx, value: Any, key: str) -> float | None:
    """``approach``: false, true (at DEFAULT_APPROACH_SCALE of the limits) or {scale: s}, 0 < s <= 1."""
    if value is False or value is None:
        return None
    if value is True:
        return DEFAULT_APPROACH_SCALE
    value = ctx.mapping(value, key)
    ctx.unknown_keys(value, {"scale"}, key)
    scale = ctx.number(value.get("scale", DEFAULT_APPROACH_SCALE), f"{key}.scale", positive=True)
    if scale > 1.0:
        raise ctx.fail(f"{key}.scale", f"must be in (0, 1] (a fraction of the joint limits), got {scale}")
    return scale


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


def _parse_faults(ctx: _Ctx, raw: dict, period: float, driver_type: str, driver_params: dict,
                  sections: dict) -> tuple[ScriptedFault, ...]:
    """``faults: [{at: s, node: id, kind: fault | fault_cause | silence | clear}]``: needs a CAN driver
    with emulated drives; every node must be one of its joints' node ids."""
    items = raw.get("faults", []) or []
    if not isinstance(items, list):
        raise ctx.fail("faults", f"expected a list of {{at, node, kind}}, got {_typename(items)}")
    if not items:
        return ()
    can = driver_params if driver_type == "can" else sections.get("can")
    if not isinstance(can, dict):
        raise ctx.fail("faults", "faults are injected into emulated CiA 402 drives: the config needs a CAN driver")
    if can.get("emulated_drives", can.get("interface", "virtual") == "virtual") is False:
        raise ctx.fail("faults", "faults are injected into emulated drives: set driver.emulated_drives: true")
    nodes = [j.get("node_id") for j in can.get("joints", []) if isinstance(j, dict)]
    out = []
    for i, f in enumerate(items):
        key = f"faults[{i}]"
        f = ctx.mapping(f, key)
        ctx.unknown_keys(f, {"at", "node", "kind"}, key)
        for req in ("at", "node", "kind"):
            if req not in f:
                raise ctx.fail(f"{key}.{req}", "missing")
        at = ctx.number(f["at"], f"{key}.at", nonneg=True)
        node = ctx.integer(f["node"], f"{key}.node", lo=1, hi=127)
        if node not in nodes:
            raise ctx.fail(f"{key}.node", f"no drive with node id {node} (the CAN joints' node ids: "
                                          f"{', '.join(str(n) for n in nodes)})")
        kind = ctx.choice(f["kind"], f"{key}.kind", FAULT_KINDS)
        out.append(ScriptedFault(k=int(round(at / period)), node=node, kind=kind, key=key))
    return tuple(sorted(out, key=lambda f: f.k))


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
               "allowed_modules", "emulator", "faults"}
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
    plant_spec = _type_spec(ctx, plant, "plant", allowed_modules, "plant") if plant is not None else None
    emulator = raw.get("emulator", {"type": DEFAULT_EMULATOR})
    emulator_spec = _type_spec(ctx, emulator, "emulator", allowed_modules, "emulator")

    drv = ctx.mapping(raw.get("driver", {"type": "none"}) or {"type": "none"}, "driver")
    driver_type = ctx.choice(drv.get("type", "none"), "driver.type", tuple(registry.DRIVERS))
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
        emulator=emulator_spec, faults=_parse_faults(ctx, raw, period, driver_type, driver_params, sections),
    )
    # Driver params are validated by the driver's own parser so a typo fails at load.
    for dtype in {driver_type} | set(sections):
        validate_driver_params(cfg, dtype)
    for msg in cfg.deprecations:
        warnings.warn(msg, DeprecationWarning, stacklevel=2)
    # kernels that inline an allowed module's code are cached under a key covering its source
    kernels.cover(allowed_modules[len(PROJECT_PACKAGES):])
    return cfg


def validate_driver_params(cfg: RunConfig, driver_type: str) -> None:
    """Check the params of ``driver_type`` with the driver's own parser (ConfigError names the key)."""
    from rtcore.contracts.driver import DriverContext

    key = "driver" if driver_type == cfg.driver_type else driver_type
    ctx = DriverContext(cfg.target, cfg.period, cfg.source, key, section=cfg.params_for_driver)
    cls = registry.resolve(driver_type, "driver", cfg.source, f"{key}.type")
    cls.validate(cfg.params_for_driver(driver_type), ctx)


def parse_yaml(text: str, source: str):
    """The YAML document of ``text``; ConfigError with its line and column if it is not YAML."""
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        raise ConfigError(source, where, f"invalid YAML: {getattr(exc, 'problem', exc)}") from exc


def load_config_text(text: str, source: str = "<string>") -> RunConfig:
    return parse_config(parse_yaml(text, source), source)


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
