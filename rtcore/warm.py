"""``rtcore warm``: compile every kernel the shipped configs use, once, into the kernel cache.

Each config runs a short lockstep simulation without a driver (0.25 s of sample time, with a stop
and a resume so the guard's and the blocks' stop and rejoin paths compile too). Nothing is
recorded. ``make run`` and ``make test`` call it after installing, so the first ``rtcore``
command a user types finds every kernel in the cache (rtcore.contracts.kernels says where).
"""
from __future__ import annotations

import dataclasses
import sys
import tempfile
import time
from pathlib import Path

from rtcore import compile_progress
from rtcore.config import ConfigError, ScriptedCommand, default_config_path, load_config
from rtcore.contracts.kernels import CACHE_DIR

WARM_S = 0.25


def shipped_configs() -> list[Path]:
    root = Path(__file__).resolve().parent.parent / "configs"
    found = sorted(root.glob("*.yaml")) if root.is_dir() else []
    return found or [default_config_path()]


def warm_one(path: Path) -> str:
    from rtcore.program_file import PROGRAM_BLOCKS
    from rtcore.runtime import Runtime

    cfg = load_config(path)
    k = int(round(0.05 / cfg.period))
    cmds = (ScriptedCommand(k, b'{"type": "stop"}'), ScriptedCommand(3 * k, b'{"type": "resume"}'))
    cfg = dataclasses.replace(cfg, clock="sim", duration=None, faults=(), commands=cmds)
    variants = [cfg]
    # a config whose Cartesian block plays its own path can take a program (``--program``): the
    # program's kernels too (the Cartesian TSS's joined moves run on a padded path record of their own)
    for i, spec in enumerate(cfg.pipeline):
        if spec.type in PROGRAM_BLOCKS and "program" not in spec.params:
            params = {key: val for key, val in spec.params.items() if key != "time_law"}
            blocks = list(cfg.pipeline)
            blocks[i] = dataclasses.replace(spec, params={**params, "program": []})
            variants.append(dataclasses.replace(cfg, pipeline=tuple(blocks), commands=()))
            break
    for run_cfg in variants:
        with tempfile.TemporaryDirectory() as tmp:
            Runtime(run_cfg, driver="none", duration=WARM_S, record=False, record_dir=tmp).run()
    return "ok"


def warm(paths=None, quiet: bool = False, force: bool = False) -> int:
    """Warm the kernel cache with ``paths`` (default: every shipped config); 0 when all ran. The
    shipped set is warmed once per cache (a marker in it), so ``make run`` calls this cheaply."""
    marker = Path(CACHE_DIR) / "warmed"
    if not paths and not force and marker.exists():
        if not quiet:
            print(f"rtcore warm: the kernel cache {CACHE_DIR} is warm", file=sys.stderr)
        return 0
    shipped = not paths
    paths = [Path(p) for p in paths] if paths else shipped_configs()
    out = sys.stderr
    listener = None if quiet else compile_progress.install(out)
    failed = 0
    t0 = time.monotonic()
    for i, path in enumerate(paths, 1):
        if not quiet:
            print(f"rtcore warm: [{i}/{len(paths)}] {path.name}", file=out, flush=True)
        try:
            warm_one(path)
        except ConfigError as exc:  # e.g. the secure config before its certificates exist
            if not quiet:
                print(f"rtcore warm:   skipped: {exc}", file=out, flush=True)
        except Exception as exc:  # noqa: BLE001 - one config must not stop the others warming
            failed += 1
            print(f"rtcore warm:   FAILED: {type(exc).__name__}: {exc}", file=out, flush=True)
    if shipped:
        # the LP's Python entry point (planners.lp.LPSolver.solve): the configs solve their LP
        # inside the SAS kernel, the library API and its tests through this one
        from planners.lp.solver import _make_exact

        if not quiet:
            print("rtcore warm: the LP's Python entry point (LPSolver.solve)", file=out, flush=True)
        _make_exact()
    if listener is not None:
        listener.done()
        compile_progress.uninstall(listener)
        print(f"rtcore warm: {len(paths)} configs in {time.monotonic() - t0:.1f} s; kernel cache {CACHE_DIR}",
              file=out, flush=True)
    if shipped and not failed:
        marker.parent.mkdir(parents=True, exist_ok=True)
        marker.write_text("\n".join(p.name for p in paths) + "\n")
    return 1 if failed else 0
