"""The target: a robot's name, its joints, their hard limits and initial position.

Immutable (as pinocchio's ``Model``): built once from the config's ``target:`` section by
:func:`parse_target` and passed as it is to every block, driver, plant and the guard.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from rtcore.contracts.errors import ConfigError
from rtcore.contracts.limits import KIND_SIGN, KINDS, JointLimits, limit_pair, number, typename

ROBOT_NAME = re.compile(r"^[A-Za-z0-9_\-]+$")
MAX_JOINTS = 64


@dataclass(frozen=True, eq=False)
class TargetSpec:
    """The robot: joint names, hard joint limits (SI units) and the initial position."""

    name: str
    joint_names: tuple[str, ...]
    limits: JointLimits
    initial: np.ndarray

    @property
    def n(self) -> int:
        return len(self.joint_names)

    # the limit rows by name (views of ``limits.table``)
    position_min = property(lambda self: self.limits.position_min)
    position_max = property(lambda self: self.limits.position_max)
    velocity_min = property(lambda self: self.limits.velocity_min)
    velocity_max = property(lambda self: self.limits.velocity_max)
    acceleration_min = property(lambda self: self.limits.acceleration_min)
    acceleration_max = property(lambda self: self.limits.acceleration_max)
    jerk_min = property(lambda self: self.limits.jerk_min)
    jerk_max = property(lambda self: self.limits.jerk_max)

    def limits_dict(self) -> dict[str, list[list[float]]]:
        """JSON-able per-joint [min, max] limits (status topic, summary)."""
        return self.limits.to_dict()


def parse_target(raw: Any, source: str = "<target>", key: str = "target") -> TargetSpec:
    """A TargetSpec from a config's ``target:`` mapping; errors name ``source``, the key and why."""

    def fail(k: str, reason: str) -> ConfigError:
        return ConfigError(source, k, reason)

    def mapping(value: Any, k: str) -> dict:
        if not isinstance(value, dict):
            raise fail(k, f"expected a mapping, got {typename(value)}")
        return value

    def unknown(m: dict, allowed: set[str], k: str) -> None:
        extra = sorted(str(x) for x in set(m) - allowed)
        if extra:
            raise fail(f"{k}.{extra[0]}", f"unknown key (allowed: {', '.join(sorted(allowed))})")

    raw = mapping(raw, key)
    unknown(raw, {"name", "joints"}, key)
    if "name" not in raw:
        raise fail(f"{key}.name", "missing (the robot name used in Zenoh keys rtcore/<name>/...)")
    name = raw["name"]
    if not isinstance(name, str) or not ROBOT_NAME.match(name):
        raise fail(f"{key}.name", f"must match [A-Za-z0-9_-]+ (it is a Zenoh key chunk), got {name!r}")
    joints = raw.get("joints")
    if not isinstance(joints, list) or not joints:
        raise fail(f"{key}.joints", f"expected a non-empty list of joints, got {typename(joints)}")
    if len(joints) > MAX_JOINTS:
        raise fail(f"{key}.joints", f"at most {MAX_JOINTS} joints, got {len(joints)}")
    names: list[str] = []
    table = np.zeros((8, len(joints)))
    initial = np.zeros(len(joints))
    for i, j in enumerate(joints):
        jk = f"{key}.joints[{i}]"
        j = mapping(j, jk)
        unknown(j, {"name", *KINDS, "initial"}, jk)
        for req in ("name", *KINDS):
            if req not in j:
                raise fail(f"{jk}.{req}", "missing")
        jn = j["name"]
        if not isinstance(jn, str) or not jn:
            raise fail(f"{jk}.name", f"expected a non-empty string, got {jn!r}")
        if jn in names:
            raise fail(f"{jk}.name", f"duplicate joint name {jn!r}")
        names.append(jn)
        if not isinstance(j["position"], (list, tuple)):
            raise fail(f"{jk}.position", f"expected [min, max], got {typename(j['position'])}")
        for r, kind in enumerate(KINDS):
            table[2 * r:2 * r + 2, i] = limit_pair(j[kind], f"{jk}.{kind}", sign=KIND_SIGN[kind], fail=fail)
        pmin, pmax = table[0, i], table[1, i]
        if "initial" in j:
            init = number(j["initial"], f"{jk}.initial", fail=fail)
            if not pmin <= init <= pmax:
                raise fail(f"{jk}.initial", f"{init} outside position limits [{pmin}, {pmax}]")
        else:
            init = 0.0 if pmin <= 0.0 <= pmax else 0.5 * (pmin + pmax)
        initial[i] = init
    initial.setflags(write=False)
    return TargetSpec(name=name, joint_names=tuple(names), limits=JointLimits(table), initial=initial)
