"""The command and event vocabulary: the docs list exactly what the code declares and emits."""
from __future__ import annotations

import re
from pathlib import Path

import pytest

from planners.sas import SASBlock
from planners.tss import CartesianTSSBlock, JointTSSBlock
from planners.filters.block import JointFilterBlock
from rtcore.commands import CommandDecoder
from rtcore.contracts.events import registered
from rtcore.contracts.vocabulary import RUNTIME_COMMANDS
from runtime_helpers import QUANSER_TARGET

ROOT = Path(__file__).resolve().parent.parent
BLOCKS = {"joint_filter": JointFilterBlock, "joint_tss": JointTSSBlock, "cartesian_tss": CartesianTSSBlock,
          "sas": SASBlock}
PACKAGES = ("rtcore", "planners", "drivers", "sim_backends")


def _all_event_types() -> dict:
    """Every event type declared by any module of the product (each imported once)."""
    import importlib

    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            if path.name == "__main__.py" or "models" in path.parts:
                continue
            importlib.import_module(".".join(path.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__"))
    return registered()


def _table_rows(text: str, header: str) -> dict[str, str]:
    i = text.index(header)
    rows = {}
    for line in text[i:].splitlines()[2:]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        rows[cells[0]] = cells[1]
    return rows


def test_runtime_doc_lists_each_blocks_commands():
    rows = _table_rows((ROOT / "docs" / "runtime.md").read_text(), "| block | commands |")
    assert set(re.findall(r"`(\w+)`", rows["runtime (any pipeline)"])) == set(RUNTIME_COMMANDS)
    for name, cls in BLOCKS.items():
        listed = set(re.findall(r"`(\w+)`", rows[f"`{name}`"]))
        assert listed == set(cls.commands), f"{name}: docs {sorted(listed)} vs code {sorted(cls.commands)}"


def test_wire_format_doc_lists_every_command_and_event():
    text = (ROOT / "docs" / "wire-format.md").read_text()
    cmd_rows = _table_rows(text, "| command | example | rules |")
    documented = set()
    for example in (r for row in cmd_rows.values() for r in [row]):
        documented |= set(re.findall(r'"type": "(\w+)"', example))
    taken = set(RUNTIME_COMMANDS).union(*(set(cls.commands) for cls in BLOCKS.values()))
    assert documented == taken
    events = {k.strip("`"): v for k, v in _table_rows(text, "| type | fields |").items()}
    declared = _all_event_types()
    assert set(events) == set(declared), (f"docs only: {sorted(set(events) - set(declared))}, "
                                          f"code only: {sorted(set(declared) - set(events))}")


def test_no_event_is_built_by_hand():
    """Events are built by their EventType (the module that emits one declares it): a literal
    ``{"type": "<an event>"`` in product code bypasses the declaration."""
    declared = set(_all_event_types())
    for pkg in PACKAGES:
        for path in (ROOT / pkg).rglob("*.py"):
            literal = set(re.findall(r'\{"type": "(\w+)"', path.read_text())) & declared
            assert not literal - {"command_rejected"} or path.name == "link.py", (path, literal)


def test_every_event_type_has_a_sentence_for_the_console():
    from rtcore.console import format_event

    for name, et in _all_event_types().items():
        line = format_event(et(reason="r", q=[0.0], s=0.0), "robot")
        assert et.quiet or (line and "<robot>" not in line), name


@pytest.fixture(scope="module")
def target():
    from rtcore.config import load_config_text

    return load_config_text(QUANSER_TARGET.format(name="v") + "period: 0.001\npipeline: [{type: joint_filter}]\n").target


def test_a_pipeline_admits_exactly_what_its_blocks_declare(target):
    dec = CommandDecoder(target, JointTSSBlock.commands)
    assert dec.decode(b'{"type": "tss_set", "psi": 0.5}')[0] == {"type": "tss_set", "psi": 0.5}
    assert dec.decode(b'{"type": "stop"}')[1] is None
    cmd, reason = dec.decode(b'{"type": "target", "q": [0.1, 0.2]}')
    assert cmd is None and "this pipeline takes: reset, resume, speed, stop, tss_set" in reason
    assert "unknown key 'bogus'" in dec.decode(b'{"type": "tss_set", "bogus": 1}')[1]
    path = CommandDecoder(target, CartesianTSSBlock.commands)
    assert path.decode(b'{"type": "target", "params": {"s": 0.2}}')[0] == {"type": "target", "params": {"s": 0.2}}
    assert "unknown key 'q'" in path.decode(b'{"type": "target", "q": [0.1, 0.2]}')[1]  # no dummy q
    assert "needs params" in path.decode(b'{"type": "target"}')[1]
    joint = CommandDecoder(target, JointFilterBlock.commands)
    assert "needs q" in joint.decode(b'{"type": "target", "params": {"s": 0.2}}')[1]
