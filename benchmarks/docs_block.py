"""Write a script's tables into a docs page between markers, stamped with the command.

    <!-- BEGIN name (generated: do not edit by hand) -->
    ...
    <!-- END name -->
"""
from __future__ import annotations

import shlex
import sys
from pathlib import Path


def command_line() -> str:
    """The command that ran this script, relative to the repository root."""
    script = Path(sys.argv[0])
    try:
        script = script.resolve().relative_to(Path(__file__).resolve().parents[1])
    except ValueError:
        pass
    return " ".join(["python", str(script), *(shlex.quote(a) for a in sys.argv[1:])])


def replace_block(doc: Path, name: str, body: str, command: str | None = None) -> None:
    """Replace the block `name` of `doc` (its markers must exist) by `body`, stamped with
    `command` (default: the command line that ran this script)."""
    begin = f"<!-- BEGIN {name} (generated: do not edit by hand) -->"
    end = f"<!-- END {name} -->"
    text = doc.read_text()
    if begin not in text or end not in text:
        raise SystemExit(f"{doc}: markers for {name!r} not found ({begin!r} ... {end!r})")
    head, rest = text.split(begin, 1)
    _, tail = rest.split(end, 1)
    stamp = f"Made by `{command or command_line()}`.\n\n"
    doc.write_text(head + begin + "\n" + stamp + body.strip() + "\n" + end + tail)
