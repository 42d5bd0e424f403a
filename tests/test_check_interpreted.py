"""`rtcore check` builds a config with interpreted kernels: nothing compiles, whatever the cache.

Each check runs in a fresh process with an empty kernel cache (as on a new clone): it must say OK
for every shipped config, write nothing into the cache and print no compile progress, and refuse a
bad config with the same message as the compiled build (``--compiled``), which the numerical
checks of the blocks produce (here: an initial position that is not the path start, from IK).
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = sorted(p.name for p in (ROOT / "configs").glob("*.yaml") if "secure" not in p.name)


def _check(config: Path, cache: Path | None, *extra: str) -> subprocess.CompletedProcess:
    """``rtcore check`` in a new process; ``cache``: an empty kernel cache (None: the warm one)."""
    env = dict(os.environ)
    if cache is not None:
        env["NUMBA_CACHE_DIR"] = str(cache)
    env.pop("NUMBA_DISABLE_JIT", None)
    return subprocess.run([sys.executable, "-c", "import sys; from rtcore.cli import main; sys.exit(main(sys.argv[1:]))",
                           "check", *extra, str(config)], capture_output=True, text=True, env=env, cwd=ROOT, timeout=300)


def _cache_files(cache: Path) -> list[Path]:
    return [p for p in cache.rglob("*") if p.is_file()] if cache.exists() else []


@pytest.mark.parametrize("name", SHIPPED)
def test_check_of_a_shipped_config_compiles_nothing(name, tmp_path):
    cache = tmp_path / "cache"
    r = _check(ROOT / "configs" / name, cache)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().endswith("OK")
    assert "compil" not in r.stderr, r.stderr
    assert _cache_files(cache) == []


def test_interpreted_check_refuses_what_the_compiled_one_refuses(tmp_path):
    text = (ROOT / "configs" / "comau_smartsix_tss.yaml").read_text()
    assert "initial: -1.242935869" in text
    bad = tmp_path / "bad_start.yaml"
    bad.write_text(text.replace("initial: -1.242935869", "initial: -1.142935869"))
    interpreted = _check(bad, tmp_path / "cache")
    assert interpreted.returncode == 2
    assert "joints[0].initial = -1.142936 rad is not the path start q = -1.242936 rad" in interpreted.stderr
    assert _cache_files(tmp_path / "cache") == []
    compiled = _check(bad, None, "--compiled")
    assert compiled.returncode == 2
    last = [ln for ln in compiled.stderr.splitlines() if ln.startswith("rtcore check:")]
    assert last and last[-1] == interpreted.stderr.strip().splitlines()[-1]
