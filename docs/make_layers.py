"""Draws docs/layers.svg from the code's imports (python docs/make_layers.py).

Every ``import`` of a project module in rtcore/, planners/, drivers/ and sim_backends/ (lazy ones
inside functions too) is read with ``ast``; the figure shows each package's sub-packages, the
imports between them as arrows (the number is how many import statements), and the layer rule
tests/test_layers.py checks on the same reading:

    rtcore.contracts                   imports nothing else of the project
    planners, drivers, sim_backends    import only rtcore.contracts (and their own package)
    rtcore (the runtime)               imports any of them; nothing imports it
"""
from __future__ import annotations

import ast
import collections
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("rtcore", "planners", "drivers", "sim_backends")
#: what each layer may import besides itself
ALLOWED = {"contracts": {"contracts"}, "planners": {"contracts"}, "drivers": {"contracts"},
           "sim_backends": {"contracts"}, "rtcore": {"contracts", "planners", "drivers", "sim_backends"}}


def layer(module: str) -> str:
    if module == "rtcore.contracts" or module.startswith("rtcore.contracts."):
        return "contracts"
    return module.split(".")[0]


def module_name(path: Path) -> str:
    return ".".join(path.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")


def sources():
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            if "models" in path.parts and pkg == "sim_backends":
                continue  # model generators, not part of the product's import graph
            yield path


def project_imports(path: Path) -> list[tuple[int, str]]:
    """(line, module) of every import of a project module in ``path``."""
    tree = ast.parse(path.read_text(), str(path))
    here = module_name(path).split(".")
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[: len(here) - node.level + (path.name == "__init__.py")]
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
    """Imports against the layer rule, as ``file:line: layer imports module (layer)``."""
    bad = []
    for path in sources():
        own = layer(module_name(path))
        for line, mod in project_imports(path):
            other = layer(mod)
            if other != own and other not in ALLOWED[own]:
                bad.append(f"{path.relative_to(ROOT)}:{line}: {own} imports {mod} ({other})")
    return bad


def unit(module: str) -> str:
    """The box a module is drawn in: ``rtcore.contracts``, the runtime, or a second-level package."""
    parts = module.split(".")
    if layer(module) == "contracts":
        return "rtcore.contracts"
    if parts[0] in ("rtcore", "sim_backends"):
        return parts[0]
    if len(parts) > 1 and (ROOT / parts[0] / parts[1]).is_dir():
        return ".".join(parts[:2])
    return parts[0]  # the package's own modules


def graph() -> tuple[dict[str, int], dict[tuple[str, str], int]]:
    """Lines of code per box and import statements between boxes."""
    size: dict[str, int] = collections.Counter()
    edges: dict[tuple[str, str], int] = collections.Counter()
    for path in sources():
        src = unit(module_name(path))
        size[src] += len(path.read_text().splitlines())
        for _, mod in project_imports(path):
            dst = unit(mod)
            if dst != src and layer(dst) != layer(src):
                edges[(src, dst)] += 1
    return dict(size), dict(edges)


def main() -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import FancyArrowPatch, FancyBboxPatch

    size, edges = graph()
    rows = {"rtcore": 2.0, "planners": 1.0, "drivers": 1.0, "sim_backends": 1.0, "contracts": 0.0}
    order = {"planners": 0, "drivers": 1, "sim_backends": 2}
    boxes: dict[str, tuple[float, float, float, float]] = {}
    fig, ax = plt.subplots(figsize=(13, 5.6))
    ax.axis("off")
    W = 13.0
    ax.set_xlim(0, W)
    ax.set_ylim(-0.4, 2.8)
    # the runtime and the contracts span the width; the middle layer is grouped by package
    boxes["rtcore"] = (0.5, rows["rtcore"], W - 1.0, 0.5)
    boxes["rtcore.contracts"] = (0.5, rows["contracts"], W - 1.0, 0.5)
    middle = sorted((u for u in size if layer(u) in order), key=lambda u: (order[layer(u)], u))
    width = (W - 1.0) / max(1, len(middle))
    for i, u in enumerate(middle):
        boxes[u] = (0.5 + i * width + 0.04, rows["planners"], width - 0.08, 0.5)
    for u, (x, y, w, h) in boxes.items():
        color = {"contracts": "#eef5ea", "rtcore": "#f3f6fb"}.get(layer(u), "#fffdf3")
        ax.add_patch(FancyBboxPatch((x, y), w, h, boxstyle="round,pad=0.02", fc=color, ec="#345", lw=0.9))
        label = u.replace(".", "/\n") if layer(u) in order else u
        ax.text(x + w / 2, y + h * 0.6, label, ha="center", va="center", fontsize=6.5 if layer(u) in order else 10,
                weight="bold")
        ax.text(x + w / 2, y + h * 0.15, f"{size.get(u, 0)} lines", ha="center", va="center", fontsize=6.5,
                color="#567")
    for (a, b), count in sorted(edges.items()):
        if a not in boxes or b not in boxes:
            continue
        xa, ya, wa, ha = boxes[a]
        xb, yb, wb, hb = boxes[b]
        down = ya > yb
        p = (xa + wa / 2 if layer(a) in order else xb + wb / 2, ya if down else ya + ha)
        q = (xb + wb / 2, yb + hb if down else yb)
        bad = layer(b) not in ALLOWED[layer(a)]
        ax.add_patch(FancyArrowPatch(p, q, arrowstyle="-|>", mutation_scale=8, lw=0.6 + 0.08 * min(count, 20),
                                     color="#b22" if bad else "#456", alpha=0.55))
        if layer(a) in order:
            ax.text(p[0] + 0.05, (p[1] + q[1]) / 2, str(count), fontsize=6, color="#b22" if bad else "#345")
    ax.text(0.5, 2.62, "rtcore (the runtime): loop, stop supervisor, command queue, guard, recording, CLI",
            fontsize=8, color="#334")
    ax.text(0.5, -0.3, "rtcore.contracts: errors, JointLimits, TargetSpec, vocabulary, typed events, "
            "Block and Driver bases, registry, kernels", fontsize=8, color="#334")
    n_bad = len(violations())
    ax.text(W - 0.5, 2.62, f"{sum(edges.values())} imports between layers, {n_bad} against the layering",
            fontsize=8, ha="right", color="#b22" if n_bad else "#2a6")
    out = Path(__file__).resolve().parent / "layers.svg"
    fig.savefig(out, bbox_inches="tight", metadata={"Date": None})
    print(out)


if __name__ == "__main__":
    main()
