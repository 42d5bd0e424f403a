"""The kernel cache's key (rtcore.contracts.kernels.kernel_sources): every source compiled code can
depend on — the files that make kernels and, transitively, the project modules they import — and
nothing else, so editing the CLI, the runtime or a test does not recompile the planners."""
from __future__ import annotations

from pathlib import Path

from rtcore.contracts import kernels as K

ROOT = Path(__file__).resolve().parent.parent


def rel(paths) -> set[str]:
    return {str(p.relative_to(ROOT)) for p in paths}


def test_every_file_that_makes_kernels_and_what_it_imports_is_in_the_key():
    keyed = rel(K.kernel_sources())
    # files that make kernels
    for f in ("planners/filters/kernels.py", "planners/lp/basis.py", "planners/tss/constraints/joint_limits.py",
              "rtcore/limit_guard.py", "rtcore/restart.py", "rtcore/recording.py", "tests/speed_cap_constraint.py"):
        assert f in keyed, f
    # modules whose globals those kernels read: the guard's row indices, the braking it calls,
    # the flags of the scaling engine, the packages' __init__ run on import
    for f in ("rtcore/contracts/limits.py", "planners/braking.py", "planners/tss/flags.py",
              "planners/__init__.py", "planners/tss/__init__.py"):
        assert f in keyed, f


def test_the_runtime_the_cli_and_the_tests_that_make_no_kernels_are_not_in_the_key():
    keyed = rel(K.kernel_sources())
    for f in ("rtcore/cli.py", "rtcore/runtime.py", "rtcore/loop.py", "rtcore/live_view.py", "rtcore/status.py",
              "drivers/zenoh/link.py", "tests/test_runtime_guard.py", "tests/test_kernel_cache_key.py"):
        assert f not in keyed, f


def test_relative_and_dotted_imports_are_followed(tmp_path, monkeypatch):
    """A kernel module importing ``from . import sibling`` and ``import pkg.sub.mod``: both in."""
    for pkg in K._PACKAGES:
        (tmp_path / pkg).mkdir()
        (tmp_path / pkg / "__init__.py").write_text("")
    (tmp_path / "planners" / "sub").mkdir()
    (tmp_path / "planners" / "sub" / "__init__.py").write_text("")
    (tmp_path / "planners" / "sub" / "k.py").write_text(
        "from rtcore.contracts.kernels import kernel\nfrom . import sibling\nimport planners.sub.deep\n"
        "from ..top import X\n" + "@" + "kernel\ndef f():\n    return 1\n")  # (this file makes none)
    (tmp_path / "planners" / "sub" / "sibling.py").write_text("Y = 1\n")
    (tmp_path / "planners" / "sub" / "deep.py").write_text("Z = 2\n")
    (tmp_path / "planners" / "top.py").write_text("X = 3\n")
    (tmp_path / "planners" / "unrelated.py").write_text("W = 4\n")
    monkeypatch.setattr(K, "ROOT", tmp_path)
    keyed = {str(p.relative_to(tmp_path)) for p in K.kernel_sources()}
    assert {"planners/sub/k.py", "planners/sub/sibling.py", "planners/sub/deep.py", "planners/top.py",
            "planners/__init__.py", "planners/sub/__init__.py"} <= keyed
    assert "planners/unrelated.py" not in keyed
