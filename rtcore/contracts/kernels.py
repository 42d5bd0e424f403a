"""The one jit decorator of rtcore's kernels, and the cache every entry point shares.

``@kernel`` is ``numba.njit`` with the project's one option set (nopython, cached, GIL released);
``@kernel(inline=True)`` asks numba to inline a small helper into its callers (a compile-time
choice, the arithmetic is the same). ``@kernel(fastmath=True)`` lets LLVM reassociate and contract
(FMA) floating-point sums, never assume finite values: the LP's slacks, row norms and finiteness scans
(planners/lp/basis.py) use it, and their results depend on it bit for bit.

Numba validates a cached kernel against its own source file only; a kernel that inlines one from
another module (the scaling engine inlines every constraint's overload) would keep running the old
code after that module changed, and numba freezes the globals a kernel reads (constants of other
modules) into its compiled code. The cache therefore lives in a directory keyed by a hash of
every source compiled code can depend on: the project's files that make kernels (``@kernel``,
numba overloads; the ``tests/`` ones are test constraints) and every project module they import,
transitively (:func:`kernel_sources`; editing the CLI, the runtime's loop or a test does not
recompile), and the modules a config allows (``allowed_modules``, :func:`cover`). Every kernel
made with ``@kernel`` is rekeyed when that set grows, so an edited extension never runs stale
compiled code.

The base directory is ``$NUMBA_CACHE_DIR``, else ``<venv>/numba-cache`` inside a virtual
environment (the one ``make`` fills and the installed ``rtcore`` uses), else
``~/.cache/rtcore/numba``.

Kernels compiled in different processes share the cache, and numba names each compiled function
by its qualified name, its argument types and a per-process counter that starts at 1 in every
process (numba issue #10486). Two specialisations whose types mangle alike (records of different
joint counts do) then get one symbol name, and a process that loads both links every caller to
the first body loaded: a 6-joint guard ran a 2-joint guard's code after a Quanser run had loaded
its own (tests/test_kernels_in_one_process.py). Importing this module makes the counter random
per process (``_RandomIds``), so names from different processes do not meet.
"""
from __future__ import annotations

import hashlib
import importlib.util
import os
import secrets
import sys
from pathlib import Path

import numba
from numba.core.bytecode import FunctionIdentity

ROOT = Path(__file__).resolve().parents[2]
_PACKAGES = ("planners", "rtcore", "sim_backends", "drivers", "tests")
# no C-callable (cfunc) wrapper: kernels are called from Python (the CPython wrapper) and from one
# another, never through a C function pointer, and the wrapper was compiled for every signature
OPTIONS = {"cache": True, "nogil": True, "no_cfunc_wrapper": True}
# reassociation and contraction only: NaN/inf semantics kept (the LP's finiteness tests need them)
FASTMATH = {"reassoc", "contract"}

_dispatchers: list = []
_extra_files: dict[str, Path] = {}


class _RandomIds:
    """numba's FunctionIdentity counter from a random 62-bit start per process: the uids of two
    processes that each compile m functions meet with a probability of about 2 m / 2⁶²."""

    def __init__(self):
        self._next = secrets.randbits(62) + 1

    def __iter__(self):
        return self

    def __next__(self):
        uid = self._next
        self._next += 1
        return uid


FunctionIdentity._unique_ids = _RandomIds()


def base_dir() -> Path:
    env = os.environ.get("NUMBA_CACHE_DIR")
    if env:
        return Path(env)
    if sys.prefix != sys.base_prefix:
        return Path(sys.prefix) / "numba-cache"
    return Path.home() / ".cache" / "rtcore" / "numba"


def _hash_files(h, files) -> None:
    for path in files:
        rel = path.relative_to(ROOT) if path.is_relative_to(ROOT) else path
        h.update(str(rel).encode())
        try:
            h.update(path.read_bytes())
        except OSError:
            h.update(b"<unreadable>")


_project: str | None = None


def _makes_kernels(path: Path) -> bool:
    try:
        src = path.read_bytes()
    except OSError:
        return True
    # compiled code is defined by the decorators, numba's extension API or a direct njit
    return any(m in src for m in (b"@kernel", b"numba.extending", b"njit(", b"@njit", b"@numba.njit"))


def _project_module(name: str) -> Path | None:
    """The file of project module ``name`` (a package: its __init__), None outside the project."""
    parts = name.split(".")
    if parts[0] not in _PACKAGES:
        return None
    base = ROOT.joinpath(*parts)
    for path in (base.with_suffix(".py"), base / "__init__.py"):
        if path.is_file():
            return path
    return None


def _imports(path: Path) -> set[Path]:
    """Project files ``path`` imports (absolute and relative imports, parsed, not run; a package's
    __init__ with each module imported from it)."""
    import ast

    try:
        tree = ast.parse(path.read_bytes())
    except (OSError, SyntaxError, ValueError):
        return set()
    rel = path.relative_to(ROOT).with_suffix("")
    here = list(rel.parts[:-1])  # the package a level-1 import names (a module's, or an __init__'s own)
    out: set[Path] = set()
    for node in ast.walk(tree):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                pkg = here[:len(here) - node.level + 1]
                base = ".".join(pkg + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            names = [base] + [f"{base}.{a.name}" for a in node.names]
        for name in names:
            parts = name.split(".")
            for i in range(1, len(parts) + 1):  # a.b.c imports a/__init__, a/b/__init__, a/b/c
                f = _project_module(".".join(parts[:i]))
                if f is not None:
                    out.add(f)
    return out


def kernel_sources() -> list[Path]:
    """Every project file compiled code can depend on: the files that make kernels and, through
    their imports, every project module they read (sorted)."""
    todo = [f for pkg in _PACKAGES for f in sorted((ROOT / pkg).rglob("*.py")) if _makes_kernels(f)]
    seen: set[Path] = set()
    tests = ROOT / "tests"
    while todo:
        f = todo.pop()
        if f in seen:
            continue
        seen.add(f)
        if not f.is_relative_to(tests):  # a test's kernels read the planners, not the runtime it drives
            todo.extend(_imports(f) - seen)
    return sorted(seen)


def _project_digest() -> str:
    global _project
    if _project is None:
        h = hashlib.sha256()
        _hash_files(h, kernel_sources())
        _project = h.hexdigest()
    return _project


def cache_dir() -> str:
    """The cache directory for the sources covered so far."""
    h = hashlib.sha256(_project_digest().encode())
    _hash_files(h, [_extra_files[k] for k in sorted(_extra_files)])
    return str(base_dir() / h.hexdigest()[:16])


def _configure() -> str:
    from numba.core import config

    config.CACHE_DIR = cache_dir()
    return config.CACHE_DIR


def _module_files(name: str) -> list[Path]:
    """Source files of module or package ``name`` without importing it (none if not found)."""
    try:
        spec = importlib.util.find_spec(name)
    except (ImportError, ValueError):
        return []
    if spec is None or not spec.origin or not spec.origin.endswith(".py"):
        return []
    origin = Path(spec.origin)
    if spec.submodule_search_locations:
        return sorted(origin.parent.rglob("*.py"))
    return [origin]


def cover(modules) -> str:
    """Key the cache by the sources of ``modules`` too (a config's ``allowed_modules``); kernels
    made before are rekeyed. Returns the cache directory."""
    added = False
    for name in modules:
        root = name.split(".")[0]
        if root in _PACKAGES:
            continue
        for path in _module_files(name):
            if str(path) not in _extra_files and not str(path).startswith(str(ROOT / "tests")):
                _extra_files[str(path)] = path
                added = True
    if added:
        _configure()
        for disp in _dispatchers:
            disp.enable_caching()
    from numba.core import config

    return config.CACHE_DIR


def kernel(fn=None, *, inline: bool = False, fastmath: bool = False):
    """``numba.njit`` with the project's options; ``inline=True`` for small helpers,
    ``fastmath=True`` for reductions that may be reassociated (``FASTMATH``)."""
    opts = dict(OPTIONS)
    if inline:
        opts["inline"] = "always"
    if fastmath:
        opts["fastmath"] = FASTMATH

    def wrap(f):
        disp = numba.njit(**opts)(f)
        _dispatchers.append(disp)
        return disp

    return wrap if fn is None else wrap(fn)


def interpreted() -> bool:
    """Whether kernels run as plain Python (``NUMBA_DISABLE_JIT=1``: ``rtcore check`` on a cold
    cache validates a config by building it this way, without compiling)."""
    return bool(numba.config.DISABLE_JIT)


def interpret_from_now() -> bool:
    """Make every kernel decorated from now on plain Python (``rtcore check``: a config is built,
    and so validated, without compiling). False, and nothing changed, once a kernel was made."""
    if _dispatchers:
        return False
    numba.config.DISABLE_JIT = True
    return True


def entry_point(disp, *types):
    """The compiled overload of kernel ``disp`` for exactly these numba types, callable without
    the dispatcher's type resolution (numba resolves a structured array in Python, a cost per
    call). Only for callers that always pass those types: a filter's own record, Python floats."""
    if interpreted():
        return disp
    return disp.compile(tuple(types))


def bound_to(disp, *args):
    """``entry_point`` of ``disp`` for the types of ``args``: for a caller that passes the same
    objects (records, arrays, tuples of them) every cycle, so the dispatcher's per-call type
    resolution (microseconds for tuples of records) is paid once."""
    if interpreted():
        return disp
    return entry_point(disp, *(numba.typeof(a) for a in args))


CACHE_DIR = _configure()
