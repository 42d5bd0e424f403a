"""The layers of docs/architecture.md, checked on the code's imports (every import, lazy ones too).

    rtcore.contracts                       imports nothing else of the project
    planners, drivers, sim_backends        import only rtcore.contracts (and their own package)
    rtcore (the runtime)                   imports any of them; nothing imports it
"""
from __future__ import annotations

import hashlib
import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _reader():
    """docs/make_layers.py: the same reading of the imports draws docs/layers.svg."""
    spec = importlib.util.spec_from_file_location("make_layers", ROOT / "docs" / "make_layers.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


layers = _reader()
violations = layers.violations


def test_no_module_imports_a_layer_above_its_own():
    # not the probes of the next test, which another worker may be running at the same time
    bad = [b for b in violations() if "_layer_probe_" not in b]
    assert not bad, "imports against the layering:\n" + "\n".join(bad)


@pytest.mark.parametrize("line, allowed", [
    ("from rtcore.config import TargetSpec", False),
    ("    from rtcore import runtime", False),
    ("from rtcore.contracts.limits import JointLimits", True),
    ("from rtcore import contracts", True),
    ("import drivers.zenoh", False),
    ("from .records import field", True),
])
def test_the_checker_sees_each_kind_of_import(line, allowed):
    """The check itself, on a probe module in planners/: the runtime and a sibling layer are
    refused, the contracts and the package itself are not."""
    # a probe of its own per case: pytest-xdist runs the cases on two workers at once
    name = f"_layer_probe_{hashlib.sha1(line.encode()).hexdigest()[:12]}"
    fake = ROOT / "planners" / f"{name}.py"
    fake.write_text(("def f():\n" if line.startswith(" ") else "") + line + "\n")
    try:
        found = [b for b in violations() if name in b]
    finally:
        fake.unlink()
    assert bool(found) != allowed, found


def test_contracts_import_without_the_runtime():
    code = ("import sys, rtcore.contracts, rtcore.contracts.registry, rtcore.contracts.kernels; "
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('planners', 'drivers', 'sim_backends') "
            "or (m.startswith('rtcore.') and not m.startswith('rtcore.contracts'))); print(bad); "
            "sys.exit(1 if bad else 0)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stdout + r.stderr
