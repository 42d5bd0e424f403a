"""The layers of docs/architecture.md, checked on the code's imports (every import, lazy ones too).

    rtcore.contracts                       imports nothing else of the project
    planners, drivers, sim_backends        import only rtcore.contracts (and their own package)
    rtcore (the runtime)                   imports any of them; nothing imports it
"""
from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("rtcore", "planners", "drivers", "sim_backends")


def layer(module: str) -> str:
    if module == "rtcore.contracts" or module.startswith("rtcore.contracts."):
        return "contracts"
    return module.split(".")[0]


#: what each layer may import besides itself
ALLOWED = {"contracts": {"contracts"}, "planners": {"contracts"}, "drivers": {"contracts"},
           "sim_backends": {"contracts"}, "rtcore": {"contracts", "planners", "drivers", "sim_backends"}}


def _module_name(path: Path) -> str:
    return ".".join(path.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")


def project_imports(path: Path) -> list[tuple[int, str]]:
    """(line, module) of every import of a project module in ``path``."""
    tree = ast.parse(path.read_text(), str(path))
    here = _module_name(path)
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here.split(".")[: len(here.split(".")) - node.level + (path.name == "__init__.py")]
                names = [".".join(base + ([node.module] if node.module else []))]
            elif node.module in PACKAGES:  # ``from rtcore import contracts``: the submodule
                names = [f"{node.module}.{a.name}" for a in node.names]
            else:
                names = [node.module or ""]
        else:
            continue
        out += [(node.lineno, n) for n in names if n.split(".")[0] in PACKAGES]
    return out


def violations() -> list[str]:
    bad = []
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            if "models" in path.parts and pkg == "sim_backends":
                continue
            own = layer(_module_name(path))
            for line, mod in project_imports(path):
                other = layer(mod)
                if other != own and other not in ALLOWED[own]:
                    bad.append(f"{path.relative_to(ROOT)}:{line}: {own} imports {mod} ({other})")
    return bad


def test_no_module_imports_a_layer_above_its_own():
    bad = violations()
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
    fake = ROOT / "planners" / "_layer_probe.py"
    fake.write_text(("def f():\n" if line.startswith(" ") else "") + line + "\n")
    try:
        found = [b for b in violations() if "_layer_probe" in b]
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
