"""The command and event vocabulary: the docs list exactly what the code declares and emits."""
from __future__ import annotations

import re
from pathlib import Path

import pytest

from planners.sas import SASBlock
from planners.tss import CartesianTSSBlock, JointTSSBlock
from rtcore.blocks import JointFilterBlock
from rtcore.commands import CommandDecoder
from rtcore.vocabulary import EVENTS, RUNTIME_COMMANDS, STANDARD_COMMANDS
from runtime_helpers import QUANSER_TARGET

ROOT = Path(__file__).resolve().parent.parent
BLOCKS = {"rtcore.blocks:JointFilterBlock": JointFilterBlock, "planners.tss:JointTSSBlock": JointTSSBlock,
          "planners.tss:CartesianTSSBlock": CartesianTSSBlock, "planners.sas:SASBlock": SASBlock}
# "type" keys in source dicts that are not events: command types, config values
NOT_EVENTS = set(STANDARD_COMMANDS) | set(RUNTIME_COMMANDS) | {"tss_set", "none", "cycle", "step", "zenoh", "can"}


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
    events = {k.strip("`") for k in _table_rows(text, "| type | fields |")}
    assert events == set(EVENTS), f"docs only: {sorted(events - set(EVENTS))}, code only: {sorted(set(EVENTS) - events)}"


def test_every_event_the_code_emits_is_in_the_vocabulary():
    emitted = set()
    for pkg in ("rtcore", "planners", "drivers", "sim_backends"):
        for path in (ROOT / pkg).rglob("*.py"):
            emitted |= set(re.findall(r'\{"type": "(\w+)"', path.read_text()))
            emitted |= set(re.findall(r'"type": "(\w+)", "(?:reason|source|block|driver)"', path.read_text()))
    unknown = emitted - NOT_EVENTS - set(EVENTS)
    assert not unknown, f"emitted but not in rtcore.vocabulary.EVENTS: {sorted(unknown)}"


@pytest.fixture(scope="module")
def target():
    from rtcore.config import load_config_text

    return load_config_text(QUANSER_TARGET.format(name="v") + "period: 0.001\npipeline: [{type: 'a.b:C'}]\n").target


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
