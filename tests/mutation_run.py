"""Mutation testing of the modules that keep references within the limits (``make mutation``).

Each module is mutated by cosmic-ray 8 against the tests that concern it (``MODULES``), in its own
copy of the tracked tree under ``.mutation/`` (cosmic-ray edits files in place; the work tree is
never touched). Modules whose tests run as plain Python run with NUMBA_DISABLE_JIT=1 (a mutant
would otherwise recompile every kernel: numba's cache is keyed by the sources); the others
(``jit=True``: the guard's stop uses the filter's record arrays, which only numba handles as
attribute-accessible records; the LP's sequences would take hours as plain Python) compile per
mutant and are run last. ``--sample N`` runs N mutants per module drawn with a fixed seed from
all cosmic-ray generates (random mutant sampling: the score estimates the whole module's at a
fraction of the cost; the size of the draw is reported).

Each module's last run is kept in ``docs/mutation_results.json`` (score, every survivor, the
command and date); ``docs/mutation.md`` is generated from all of them. A survivor's verdict (killed
by a later test, or equivalent) comes from ``docs/mutation_verdicts.json`` (key:
module:line:operator:occurrence).

    python tests/mutation_run.py [--only rtcore/commands.py,...] [--sample 150] [--budget-min 60]
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
WORK = ROOT / ".mutation"
DOC = ROOT / "docs" / "mutation.md"
VERDICTS = ROOT / "docs" / "mutation_verdicts.json"
RESULTS = ROOT / "docs" / "mutation_results.json"
SEED = 20261224

# module -> (tests, jit needed), cheapest first
MODULES: list[tuple[str, list[str], bool]] = [
    ("rtcore/commands.py", ["tests/test_runtime_commands.py", "tests/test_operator_inputs.py",
                            "tests/test_vocabulary.py", "tests/test_commands_moves.py"], False),
    ("planners/moves/spec.py", ["tests/test_commands_moves.py"], False),
    ("drivers/zenoh/wire.py", ["tests/test_zenoh_wire.py"], False),
    # real sessions on loopback; test_cell.py (the link's loss and the name check, 90 s) is left out for its cost
    ("drivers/zenoh/link.py", ["tests/test_zenoh_link.py", "tests/test_zenoh_wire.py", "tests/test_operations.py",
                               "tests/test_zenoh_e2e.py"], False),
    ("drivers/can/cia402.py", ["tests/test_can_reset_edges.py", "tests/test_can_drives.py"], False),
    ("drivers/can/recovery.py", ["tests/test_can_reset_edges.py", "tests/test_can_drives.py"], False),
    ("rtcore/recording.py", ["tests/test_journal_gaps.py", "tests/test_runtime_recording.py",
                             "tests/test_recording_artefacts.py"], False),
    ("planners/braking.py", ["tests/test_runtime_guard.py::test_rest_point_matches_closed_forms",
                             "tests/test_runtime_guard.py::test_rest_point_is_mirror_symmetric",
                             "tests/test_runtime_guard.py::test_rest_point_matches_a_simulated_bang_bang_stop"], False),
    # the plant's simulation runs a TSS pipeline, whose overloaded kernels need numba
    ("rtcore/restart.py", ["tests/test_restart.py", "tests/test_restart_record.py", "--deselect",
                           "tests/test_restart.py::test_a_simulation_with_a_plant_persists_nothing_and_refuses_nothing"],
     False),
    ("rtcore/limit_guard.py", ["tests/test_runtime_guard.py", "tests/test_guard_refusals.py",
                               "tests/test_guard_resume.py", "tests/test_guard_checks.py"], False),
    ("planners/filters/viability.py", ["tests/test_runtime_guard.py", "tests/test_guard_refusals.py",
                                       "tests/test_guard_viability.py"], False),
    # the SAS's record arrays need numba (attribute access on records); each mutant recompiles its kernels
    ("planners/sas/equivalent_bounds.py", ["tests/test_sas_extrapolation.py", "tests/test_sas_drift_response.py",
                                           "tests/test_sas_bounds.py"], True),
    ("planners/lp/simplex.py", ["tests/test_lp.py", "tests/test_lp_pivots.py"], True),
    ("planners/lp/solve.py", ["tests/test_lp.py", "tests/test_lp_pivots.py"], True),
    ("planners/lp/basis.py", ["tests/test_lp.py", "tests/test_lp_pivots.py"], True),
    ("planners/lp/layout.py", ["tests/test_lp.py", "tests/test_lp_pivots.py"], True),
    ("planners/lp/solver.py", ["tests/test_lp.py", "tests/test_lp_pivots.py"], True),
]


def _copy_tree(dest: Path) -> None:
    if dest.exists():
        shutil.rmtree(dest)
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT, check=True,
                           capture_output=True, text=True).stdout.split("\n")
    for f in filter(None, files):
        src = ROOT / f
        if src.is_file() and not f.startswith(".mutation/"):
            (dest / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / f)


def _env(tree: Path, jit: bool) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree), PYTHONDONTWRITEBYTECODE="1")
    if not jit:
        env["NUMBA_DISABLE_JIT"] = "1"
    else:
        env.pop("NUMBA_DISABLE_JIT", None)
        env["NUMBA_CACHE_DIR"] = str(WORK / "numba-cache")
    return env


def _sample(session: Path, size: int) -> tuple[int, int]:
    """Keep ``size`` of the session's mutants, drawn with SEED from all of them in source order.
    Returns (kept, generated)."""
    import random
    import sqlite3

    con = sqlite3.connect(session)
    rows = con.execute("SELECT job_id FROM mutation_specs ORDER BY start_pos_row, start_pos_col, "
                       "operator_name, occurrence").fetchall()
    jobs = [r[0] for r in rows]
    keep = set(random.Random(SEED).sample(jobs, size)) if size < len(jobs) else set(jobs)
    drop = [(j,) for j in jobs if j not in keep]
    con.executemany("DELETE FROM mutation_specs WHERE job_id = ?", drop)
    con.executemany("DELETE FROM work_items WHERE job_id = ?", drop)
    con.commit()
    con.close()
    return len(keep), len(jobs)


def run_module(module: str, tests: list[str], jit: bool, timeout: float, deadline: float,
               sample: int = 0) -> dict:
    slug = module.replace("/", "_").removesuffix(".py")
    tree = WORK / slug
    _copy_tree(tree)
    py = sys.executable
    # timeout(1) kills the mutant's pytest itself: cosmic-ray's own timeout left busy-looping
    # test processes behind
    test_cmd = (f"timeout -k 5 {timeout:.0f} {py} -m pytest -x -q -p no:cacheprovider -p no:randomly "
                f"{' '.join(tests)}")
    cfg = tree / "cosmic-ray.toml"
    cfg.write_text(f'[cosmic-ray]\nmodule-path = "{module}"\ntimeout = {timeout + 30}\nexcluded-modules = []\n'
                   f'test-command = "{test_cmd}"\n\n[cosmic-ray.distributor]\nname = "local"\n')
    env = _env(tree, jit)
    out = {"module": module, "tests": tests, "jit": jit}
    t0 = time.monotonic()
    base = subprocess.run(test_cmd.split(), cwd=tree, env=env, capture_output=True, text=True)
    out["baseline_s"] = round(time.monotonic() - t0, 1)
    if base.returncode != 0:
        out["error"] = "baseline failed: " + (base.stdout + base.stderr)[-800:]
        return out
    session = tree / "session.sqlite"
    cr = Path(py).with_name("cosmic-ray")
    subprocess.run([str(cr), "init", str(cfg), str(session)], cwd=tree, env=env, check=True, capture_output=True)
    if sample:
        out["sampled"], out["generated"] = _sample(session, sample)
    left = deadline - time.monotonic()
    try:
        subprocess.run([str(cr), "exec", str(cfg), str(session)], cwd=tree, env=env, capture_output=True,
                       timeout=max(left, 1.0))
        out["complete"] = True
    except subprocess.TimeoutExpired:
        out["complete"] = False  # the budget ran out: the done part is reported, the rest pending
        _copy_tree_file(tree, module)  # the copy's module may be left mutated; the work tree never is
    out.update(_tally(module, session, env))
    out["seconds"] = round(time.monotonic() - t0, 1)
    out["date"] = time.strftime("%Y-%m-%d %H:%M")
    return out


def _tally(module: str, session: Path, env: dict) -> dict:
    """Killed / survived / pending of a cosmic-ray session."""
    cr = Path(sys.executable).with_name("cosmic-ray")
    dump = subprocess.run([str(cr), "dump", str(session)], cwd=session.parent, env=env, capture_output=True,
                          text=True).stdout
    killed, survived, pending, other = 0, [], 0, 0
    for line in filter(None, dump.split("\n")):
        item, result = json.loads(line)
        if result is None:
            pending += 1
            continue
        outcome = result.get("test_outcome")
        if outcome == "killed":
            killed += 1
        elif outcome == "survived":
            m = item["mutations"][0]
            survived.append({"key": f"{module}:{m['start_pos'][0]}:{m['operator_name']}:{m['occurrence']}",
                             "line": m["start_pos"][0], "operator": m["operator_name"],
                             "diff": "\n".join(d for d in (result.get("diff") or "").split("\n")
                                               if d.startswith(("+", "-")) and not d.startswith(("+++", "---")))})
        else:
            other += 1  # incompetent (the mutant does not import) counts as killed by the suite
            killed += 1
    return dict(killed=killed, survived=survived, pending=pending, incompetent=other)


def _copy_tree_file(tree: Path, module: str) -> None:
    shutil.copy2(ROOT / module, tree / module)


def keep_results(results: list[dict], command: str) -> dict:
    """Merge this run's per-module results into RESULTS (a module's last run replaces its
    earlier one; a module's ``notes`` are kept) and return all of them."""
    kept = json.loads(RESULTS.read_text()) if RESULTS.exists() else {}
    for r in results:
        if "error" not in r and "date" not in r:
            continue  # not started (budget)
        notes = kept.get(r["module"], {}).get("notes", "")
        kept[r["module"]] = r | {"command": command, "notes": notes}
    RESULTS.write_text(json.dumps(kept, indent=1, sort_keys=True) + "\n")
    return kept


def write_doc(kept: dict) -> None:
    """docs/mutation.md from every module's last run (RESULTS) and the verdicts."""
    verdicts = json.loads(VERDICTS.read_text()) if VERDICTS.exists() else {}
    order = [m for m, _, _ in MODULES] + sorted(set(kept) - {m for m, _, _ in MODULES})
    runs = [kept[m] for m in order if m in kept]
    lines = ["# Mutation testing", "",
             "Generated by `make mutation` (tests/mutation_run.py, cosmic-ray 8) from each module's last",
             "run, kept in docs/mutation_results.json. Each module is mutated against the tests listed;",
             "score = killed / (killed + survived) of the mutants run; sampled: a draw (fixed seed) of the",
             "mutants cosmic-ray generates; pending: not run within the time budget. A survivor's verdict",
             "(the test that kills it, written after the run, or why it is equivalent) comes from",
             "docs/mutation_verdicts.json.", "",
             "| module | run | tests | killed | survived | pending | score | survivors killed later or equivalent |",
             "|---|---|---|---|---|---|---|---|"]
    for r in runs:
        tests = " ".join(Path(t).name for t in r["tests"] if t.startswith("tests/") and "::" not in t)
        if "error" in r:
            lines.append(f"| {r['module']} | {r.get('date', '-')} | {tests} | - | - | - | {r['error'][:80]!r} | - |")
            continue
        done = r["killed"] + len(r["survived"])
        score = f"{100.0 * r['killed'] / done:.1f} %" if done else "-"
        judged = sum(verdicts.get(s["key"], "").startswith(("killed", "equivalent")) for s in r["survived"])
        drawn = f" (sample {r['sampled']} of {r['generated']})" if r.get("sampled") else ""
        lines.append(f"| {r['module']} | {r.get('date', '-')}{drawn} | {tests} | {r['killed']} | "
                     f"{len(r['survived'])} | {r['pending']} | {score} | {judged}/{len(r['survived'])} |")
    for r in runs:
        lines += ["", f"## {r['module']}", "", f"Command: `{r.get('command', '-')}`."]
        if r.get("notes"):
            lines += ["", r["notes"]]
        if r.get("survived"):
            lines += ["", "Surviving mutants:", ""]
        for s in r.get("survived", []):
            v = verdicts.get(s["key"], "not yet judged")
            diff = s["diff"].replace("\n", " / ").replace("|", "\\|")
            lines.append(f"- `{s['key']}` `{diff}` — {v}")
    DOC.write_text("\n".join(lines) + "\n")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", default="", help="comma-separated module paths (default: all, cheapest first)")
    ap.add_argument("--budget-min", type=float, default=24 * 60.0, help="stop starting mutants after this long")
    ap.add_argument("--timeout", type=float, default=300.0, help="seconds per mutant's test run")
    ap.add_argument("--sample", type=int, default=0, help="mutants per module, drawn with a fixed seed (0: all)")
    ap.add_argument("--no-jit-modules", action="store_true", help="skip the modules that need numba per mutant")
    ap.add_argument("--report-only", action="store_true", help="rewrite docs/mutation.md from docs/mutation_results.json and the verdicts")
    args = ap.parse_args(argv)
    if args.report_only:
        # the kept runs as they were (their dates, draws and commands) with today's verdicts
        write_doc(json.loads(RESULTS.read_text()))
        return 0
    only = [m for m in args.only.split(",") if m]
    command = "make mutation MUTATION_ARGS='" + " ".join(argv if argv is not None else sys.argv[1:]) + "'"
    deadline = time.monotonic() + 60.0 * args.budget_min
    WORK.mkdir(exist_ok=True)
    results = []
    for module, tests, jit in MODULES:
        if (only and module not in only) or (jit and args.no_jit_modules):
            continue
        if time.monotonic() >= deadline:
            results.append({"module": module, "tests": tests, "jit": jit, "killed": 0, "survived": [],
                            "pending": "all (budget)", "incompetent": 0})
            continue
        r = run_module(module, tests, jit, args.timeout, deadline, args.sample)
        results.append(r)
        print(json.dumps({k: v for k, v in r.items() if k != "survived"} | {"survived": len(r.get("survived", []))}),
              flush=True)
        write_doc(keep_results([r], command))
    return 0


if __name__ == "__main__":
    sys.exit(main())
