"""Digest of a lockstep run's recorded signals for every config (behaviour-preservation check).

Each config runs on the simulated clock, unpaced, with no driver, for ``--duration`` seconds of
sample time; the sha256 of every recorded array (not the run metadata, which holds wall-clock
stamps) is printed. Two checkouts that print the same digests publish the same references bit
for bit. Usage: ``python benchmarks/record_digest.py [--duration 4] [configs/*.yaml]``.
"""
from __future__ import annotations

import argparse
import dataclasses
import hashlib
import sys
import tempfile
from pathlib import Path

import numpy as np

from rtcore.config import ConfigError, load_config
from rtcore.recording import load_record
from rtcore.runtime import Runtime

ROOT = Path(__file__).resolve().parent.parent


def digest(config: Path, duration: float) -> tuple[str, dict[str, str]]:
    cfg = dataclasses.replace(load_config(config), clock="sim")
    with tempfile.TemporaryDirectory() as tmp:
        rt = Runtime(cfg, driver="none", duration=duration, record_dir=tmp, record=True)
        res = rt.run()
        rec = load_record(res.record)
    parts = {}
    total = hashlib.sha256()
    for name in sorted(rec):
        value = rec[name]
        if not isinstance(value, np.ndarray) or name.endswith("_ns"):
            continue
        h = hashlib.sha256(np.ascontiguousarray(value).tobytes()).hexdigest()[:16]
        parts[name] = h
        total.update(name.encode() + h.encode())
    return total.hexdigest()[:16], parts


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("configs", nargs="*", type=Path)
    ap.add_argument("--duration", type=float, default=4.0)
    ap.add_argument("--verbose", action="store_true", help="one digest per recorded array")
    args = ap.parse_args(argv)
    configs = args.configs or sorted((ROOT / "configs").glob("*.yaml"))
    for path in configs:
        try:
            total, parts = digest(path, args.duration)
        except ConfigError as exc:  # e.g. the secure config before its certificates exist
            print(f"{'skipped':16s}  {path.name}: {exc}")
            continue
        print(f"{total}  {path.name}")
        if args.verbose:
            for name, h in parts.items():
                print(f"    {h}  {name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
