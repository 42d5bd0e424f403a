"""The module paths of the previous release still import (kept one release for users) and give
the same objects as the new paths; nothing in the repository imports them any more."""
from __future__ import annotations

import importlib
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

OLD_TO_NEW = {  # old module -> (new module, a name both give)
    "planners.filter_kernels": ("planners.filters.kernels", "jerk_filter_step"),
    "planners.sync": ("planners.filters.sync", None),
    "planners.sync_arrival": ("planners.filters.sync_arrival", None),
    "planners.lp_check": ("planners.lp.osqp_check", "cross_check"),
    "planners.quanser_model": ("rtcore.contracts.quanser", "IDCGains"),
    "rtcore.blocks": ("planners.filters.block", "JointFilterBlock"),
    "rtcore.errors": ("rtcore.contracts.errors", "ParamError"),
    "rtcore.vocabulary": ("rtcore.contracts.vocabulary", "FLAG_SAFE_STOP"),
    "rtcore.limits": ("rtcore.contracts.limits", "limit_pairs"),
    "drivers.base": ("rtcore.contracts.driver", "DriverContext"),
    "drivers.zenoh_config": ("drivers.zenoh.config_file", None),
    "drivers.ros2": ("drivers.zenoh.ros2", None),
}


@pytest.mark.parametrize("old", sorted(OLD_TO_NEW))
def test_the_old_path_imports_the_new_objects(old):
    new, name = OLD_TO_NEW[old]
    mod = importlib.import_module(old)
    if name is not None:
        assert getattr(mod, name) is getattr(importlib.import_module(new), name)


def test_nothing_in_the_repository_imports_an_old_path():
    pattern = re.compile(r"^\s*(?:from|import)\s+(" + "|".join(re.escape(m) for m in OLD_TO_NEW) + r")\b", re.M)
    shims = {ROOT / (m.replace(".", "/") + ".py") for m in OLD_TO_NEW}
    here = Path(__file__).resolve()
    hits = []
    for sub in ("rtcore", "planners", "drivers", "sim_backends", "tests", "benchmarks"):
        for path in (ROOT / sub).rglob("*.py"):
            if path in shims or path == here:
                continue
            hits += [f"{path.relative_to(ROOT)}: {m.group(0).strip()}" for m in pattern.finditer(path.read_text())]
    assert not hits, hits
