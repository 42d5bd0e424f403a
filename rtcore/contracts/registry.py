"""Kinds a config may name, and the modules it may load (as python-can's interface registry).

A config names a registered kind (``type: joint_tss``); moving a module never breaks it. A user
extension is ``type: "package.module:Class"`` from a package listed in ``allowed_modules``; the
project's own packages are always allowed. Nothing outside the allow-list is imported: the check
runs on the name, first. ``rtcore check --kinds`` prints the tables below.

The kernel cache covers every module a config may load (:func:`rtcore.contracts.kernels.cover`).
"""
from __future__ import annotations

import importlib
import re
from dataclasses import dataclass
from typing import Any, Callable

from rtcore.contracts.errors import ConfigError

#: packages whose modules a config may name without an allow-list
PROJECT_PACKAGES = ("rtcore", "planners", "drivers", "sim_backends")
TYPE_PATH = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_]\w*$")
KIND_NAME = re.compile(r"^[a-z][a-z0-9_]*$")


@dataclass(frozen=True)
class Kind:
    name: str
    path: str          # "module:attribute"
    doc: str


def _table(*kinds: Kind) -> dict[str, Kind]:
    return {k.name: k for k in kinds}


BLOCKS = _table(
    Kind("joint_filter", "planners.filters:JointFilterBlock",
         "commanded joint targets and waypoint programs through the jerk-limited filter (ch. 1)"),
    Kind("joint_tss", "planners.tss:JointTSSBlock", "joint-space trajectory scaling (ch. 2)"),
    Kind("cartesian_tss", "planners.tss:CartesianTSSBlock", "Cartesian trajectory scaling, JC-/AC-TSS (ch. 3)"),
    Kind("sas", "planners.sas:SASBlock",
         "singularity avoidance by tool re-orientation (ch. 4), optionally hybrid with the TSS"),
    Kind("joint_stream", "planners.filters.stream:JointStreamBlock",
         "a stream of setpoints (Zenoh, ROS 2 JointTrajectory) pursued through the jerk-limited filter (ch. 1)"),
)
PLANTS = _table(
    Kind("quanser_mujoco", "sim_backends.quanser_mujoco:QuanserPlant",
         "the Quanser two-DoF closed chain in MuJoCo with its IDC servo (eq. 2.19)"),
    Kind("comau_mujoco", "sim_backends.comau_mujoco:ComauPlant",
         "the Comau Smart SiX in MuJoCo with second-order joint servos"),
)
EMULATORS = _table(
    Kind("cia402_drives", "sim_backends.can_drives:EmulatedDriveGroup",
         "emulated CiA 402 drives (CSP) on the CAN bus, one per joint"),
)
DRIVERS = _table(
    Kind("zenoh", "drivers.zenoh:ZenohDriver", "joint references on rtcore/<robot>/joint_ref over Zenoh"),
    Kind("can", "drivers.can:CanDriver", "CANopen CiA 402 master in cyclic synchronous position mode"),
    Kind("none", "rtcore.contracts.driver:NullDriver", "publishes nothing (offline runs)"),
)
CONSTRAINTS = _table(
    Kind("joint_limits", "planners.tss.constraints.joint_limits:factory",
         "joint velocity, acceleration, jerk (eqs. 2.30-2.32 = 3.36-3.38; default the target's)"),
    Kind("cartesian_limits", "planners.tss.constraints.cartesian_limits:factory",
         "tool velocity, acceleration, jerk (eqs. 3.39-3.41)"),
    Kind("singularity", "planners.tss.constraints.singularity:factory",
         "velocity downscaling near the wrist singularity (eqs. 3.48-3.49)"),
    Kind("junctions", "planners.tss.constraints.junctions:factory",
         "speed caps at given arc lengths, approached along a braking curve"),
    Kind("joint_torque", "planners.tss.constraints.joint_torque:factory",
         "joint torque and torque rate on the rigid-body model (future work of the thesis)"),
)
TABLES: dict[str, dict[str, Kind]] = {"block": BLOCKS, "plant": PLANTS, "emulator": EMULATORS,
                                      "driver": DRIVERS, "constraint": CONSTRAINTS}
#: module:Class names of earlier releases -> the kind that replaces them
DEPRECATED: dict[str, str] = {
    "planners.filters.block:JointFilterBlock": "joint_filter",
    "planners.tss:JointTSSBlock": "joint_tss",
    "planners.tss:CartesianTSSBlock": "cartesian_tss",
    "planners.sas:SASBlock": "sas",
    "sim_backends.quanser_mujoco:QuanserPlant": "quanser_mujoco",
    "sim_backends.comau_mujoco:ComauPlant": "comau_mujoco",
    "sim_backends.can_drives:EmulatedDriveGroup": "cia402_drives",
    "planners.tss.constraints.joint_torque:joint_torque": "joint_torque",
}


def module_allowed(module_name: str, allowed: tuple[str, ...]) -> bool:
    """True if ``module_name`` is one of ``allowed`` or inside one of those packages."""
    return any(module_name == a or module_name.startswith(a + ".") for a in allowed)


def not_allowed(module_name: str) -> str:
    return (f"module {module_name!r} is not allowed: types come from the project's packages "
            f"({', '.join(PROJECT_PACKAGES)}) or the modules listed in allowed_modules (not imported)")


def check_name(name: Any, table: str, allowed: tuple[str, ...] | None = PROJECT_PACKAGES) -> str | None:
    """Why ``name`` cannot be a ``table`` type (a kind or an allowed ``module:attr``), else None.
    Nothing is imported. ``allowed=None``: the caller has checked the module against the config's
    allow-list (a block resolving its constraints: the config loader checks them)."""
    kinds = TABLES[table]
    if isinstance(name, str) and name in kinds:
        return None
    if not isinstance(name, str) or not TYPE_PATH.match(name):
        return (f"unknown {table} kind {name!r} (kinds: {', '.join(kinds)}; or 'module:{_attr(table)}' "
                f"of an allowed module)")
    module_name = name.split(":")[0]
    if allowed is not None and not module_allowed(module_name, allowed):
        return not_allowed(module_name)
    return None


def _attr(table: str) -> str:
    return "factory" if table == "constraint" else "Class"


def deprecation(name: str) -> str | None:
    """The message for an old ``module:Class`` name of a registered kind, else None."""
    kind = DEPRECATED.get(name)
    if kind is None:
        return None
    return f"type {name!r} is deprecated: name the kind {kind!r} instead (rtcore check --kinds)"


def path_of(name: str, table: str) -> str:
    """``module:attr`` of a kind, or ``name`` itself when it is a path."""
    kind = TABLES[table].get(name)
    return kind.path if kind is not None else name


def resolve(name: str, table: str, source: str, key: str, allowed: tuple[str, ...] | None = PROJECT_PACKAGES,
            factory: str | None = None, signature: str = "") -> Any:
    """Import the kind (or allowed ``module:attr``) ``name``; errors are ConfigErrors naming
    ``source`` and ``key``. With ``factory``, the object must have that callable attribute."""
    reason = check_name(name, table, allowed)
    if reason is not None:
        raise ConfigError(source, key, reason)
    path = path_of(name, table)
    module_name, attr = path.split(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ConfigError(source, key, f"cannot import module {module_name!r}: {exc}") from exc
    obj = getattr(module, attr, None)
    if obj is None:
        raise ConfigError(source, key, f"module {module_name!r} has no attribute {attr!r}")
    if factory is not None and not callable(getattr(obj, factory, None)):
        raise ConfigError(source, key, f"{name} has no {factory}{signature}")
    return obj


def kinds_text() -> str:
    """The registered kinds, one per line, grouped by table (``rtcore check --kinds``)."""
    lines = []
    for table, kinds in TABLES.items():
        lines.append(f"{table}s:")
        for k in kinds.values():
            lines.append(f"  {k.name:<16} {k.doc}  [{k.path}]")
    return "\n".join(lines)


Resolver = Callable[[str], Any]
