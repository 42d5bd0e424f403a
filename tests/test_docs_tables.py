"""The results tables under docs/ are made by scripts, never by hand (Makefile `experiments`).

Each table sits between ``<!-- BEGIN name ... -->`` and ``<!-- END name -->``, stamped with the
command that wrote it (benchmarks/docs_block.py). These tests check that every block has a maker
`make experiments` runs, and re-run the cheap makers on copies of their pages: a table that
disagrees with what the code produces today fails (the stamp line aside, which names the command).
"""
from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
BLOCK = re.compile(r"<!-- BEGIN (\S+) \(generated: do not edit by hand\) -->\n(.*?)<!-- END \1 -->", re.S)
STAMP = re.compile(r"\AMade by `python (benchmarks/\S+\.py)[^`]*`\.\n\n")
#: a one-off comparison with an older checkout, kept as the record of a fix (not re-made)
RECORDS = {"quanser_before_after"}


def blocks(text: str) -> dict[str, str]:
    return {m.group(1): m.group(2) for m in BLOCK.finditer(text)}


def body(block: str) -> str:
    return STAMP.sub("", block, count=1).strip()


def test_every_block_is_closed_stamped_and_made_by_make_experiments():
    makefile = (ROOT / "Makefile").read_text()
    recipe = makefile.split("\nexperiments:", 1)[1].split("\n\n", 1)[0]
    seen = 0
    for page in sorted(DOCS.glob("*.md")):
        text = page.read_text()
        found = blocks(text)
        assert text.count("<!-- BEGIN ") == len(found), f"{page.name}: a BEGIN marker without its END"
        for name, block in found.items():
            m = STAMP.match(block)
            assert m, f"{page.name}: block {name} has no 'Made by' stamp"
            script = m.group(1)
            assert (ROOT / script).is_file(), f"{page.name}: block {name}: {script} does not exist"
            if name not in RECORDS:
                assert script in recipe, f"{page.name}: block {name} is made by {script}, which `make experiments` does not run"
            assert body(block), f"{page.name}: block {name} is empty"
            seen += 1
    assert seen >= 15


def _remake(tmp_path, page: str, argv: list[str]) -> tuple[dict, dict]:
    copy = tmp_path / page
    shutil.copy(DOCS / page, copy)
    res = subprocess.run([sys.executable, *argv, "--docs", str(copy)], cwd=ROOT, capture_output=True, text=True,
                         timeout=900)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-4000:]
    return blocks((DOCS / page).read_text()), blocks(copy.read_text())


@pytest.mark.parametrize("page,argv,names", [
    ("comau.md", ["benchmarks/comau_experiments.py", "--no-scan", "--elastic"],
     ["comau_line", "comau_ablation", "comau_tracking", "comau_chattering", "comau_tracking_elastic",
      "comau_tracking_elastic_sweep", "comau_scan_closed_loop"]),
    ("sas.md", ["benchmarks/sas_experiments.py", "--sections", "first"], ["sas_first_test"]),
])
def test_the_tables_agree_with_the_code(tmp_path, page, argv, names):
    """The cheap makers (tens of seconds) re-run; the expensive ones (scans) run in `make experiments`."""
    committed, made = _remake(tmp_path, page, [*argv, "--out", str(tmp_path / "out")])
    for name in names:
        assert name in committed and name in made, name
        assert body(made[name]) == body(committed[name]), (
            f"docs/{page}, table {name}: the code now gives\n{body(made[name])}\nthe page says\n"
            f"{body(committed[name])}\n(run `make experiments`, or the command in its stamp)")
