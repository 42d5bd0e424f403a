"""The runtime's warm-up loads every kernel the loop calls, the stop paths included.

A kernel's first call loads it from the cache (or compiles it): up to ~0.1 s for a block's stop
kernels, 50 periods of a 2 ms loop. The warm-up before the clock starts steps the pipeline, the
guard and the plant through a block's controlled stop and resume and the guard's joint-space stop,
so neither the first cycle nor the run's first stop command pays it. Checked from numba's own
dispatchers: no kernel gains a compiled overload while the loop runs.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from rtcore.config import ScriptedCommand, load_config
from rtcore.contracts import kernels
from rtcore.runtime import Runtime

ROOT = Path(__file__).resolve().parent.parent


def _loaded_in_loop(config: str, tmp_path: Path) -> list[str]:
    cfg = load_config(ROOT / "configs" / config)
    k = int(round(0.3 / cfg.period))
    cmds = (ScriptedCommand(k, b'{"type": "stop"}'), ScriptedCommand(2 * k, b'{"type": "resume"}'))
    cfg = dataclasses.replace(cfg, clock="sim", commands=cmds, faults=())
    rt = Runtime(cfg, driver="none", duration=1.0, record=False, record_dir=str(tmp_path))
    before: dict[int, int] = {}
    after: dict[int, int] = {}

    def snapshot(into):
        for d in kernels._dispatchers:
            into[id(d)] = len(d.overloads)

    run = rt.loop.run

    def loop_run(on_start=None):
        reason = run(lambda: snapshot(before))
        snapshot(after)
        return reason

    rt.loop.run = loop_run
    res = rt.run()
    assert res.summary["events"].get("safe_stop", 0) >= 1  # the stop command was taken
    return [f"{d.py_func.__module__}.{d.py_func.__qualname__}" for d in kernels._dispatchers
            if after.get(id(d), 0) > before.get(id(d), 0)]


@pytest.mark.parametrize("config", ["comau_smartsix_sas.yaml", "comau_smartsix_tss.yaml", "quanser_2r.yaml",
                                    "quanser_2r_tss.yaml"])
def test_no_kernel_is_first_called_in_the_loop(config, tmp_path):
    assert _loaded_in_loop(config, tmp_path) == []
