"""Seed §4.5 on this model: first test, z scan (Fig. 4.6), warm-start statistics -> runs/sas/.

    python benchmarks/sas_experiments.py [--out runs/sas] [--quick] [--sections first,zscan,table,variants,directions]
                                         [--docs [PAGE]]

- First test (Figs 4.3-4.5): the line y = 0.83, x 0.65 -> -0.2 at 0.4 m/s, 4.3 cm above the
  model's singular point (the seed's distance; this model stays feasible there even without the
  SAS) and 2.5 cm above it (where, as in the seed, joints 4 and 6 leave their limits without it):
  joint 4 with/without the SAS, alpha/beta with the EBE bounds and the OM's alpha-hat/beta-hat.
- z scan (Fig. 4.6): distances -27 mm ... +43 mm around the singular point at 0.4 m/s (and
  0.1 m/s): max orientation deviation, feasibility (0 finite-difference violations of joint
  velocity/acceleration), the precluded band.
- LP warm-start cases over all runs.
Feasibility is checked independently of the SAS: finite differences of the published q.
With --docs the tables of docs/sas.md are written (benchmarks/docs_block.py), each from its section.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path as FsPath

import numpy as np

ROOT = FsPath(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from tests.sas_helpers import LIMITS, PERIOD, kinematics, make_sas, run_line  # noqa: E402


def fd_check(q, limits=LIMITS):
    d1 = np.diff(q, axis=0) / PERIOD
    d2 = np.diff(q, 2, axis=0) / PERIOD**2
    v = (d1 > limits[1] * (1 + 1e-9)) | (d1 < limits[0] * (1 + 1e-9))
    a = (d2 > limits[3] * (1 + 1e-9)) | (d2 < limits[2] * (1 + 1e-9))
    return {"velocity_violations": v.sum(axis=0).tolist(), "acceleration_violations": a.sum(axis=0).tolist(),
            "max_abs_velocity": np.abs(d1).max(axis=0).round(3).tolist(),
            "max_abs_acceleration": np.abs(d2).max(axis=0).round(2).tolist(),
            "violations_total": int(v.sum() + a.sum())}


def deviation_deg(res):
    c = (np.einsum("kij,kij->k", res["R_T"], res["R_mod"]) - 1) / 2
    return np.degrees(np.arccos(np.clip(c, -1, 1)))


SOLVER = "custom"    # planners.lp; --solver highs for the reference


def one_run(distance, enabled, speed=0.4, n=None):
    sas = make_sas(distance, enabled=enabled, solver=SOLVER)
    if speed != 0.4:
        sas.set_programmed_speed(speed)
    n = n or int((sas.path.length / speed + 0.6) / PERIOD)
    res = run_line(sas, n)
    kin = kinematics()
    err = max(float(np.linalg.norm(kin.fk_pin(q)[0] - sas.path.position(s))) for q, s in zip(res["q"][::5], res["s"][::5]))
    rep = fd_check(res["q"])
    rep.update({"distance_mm": distance * 1e3, "speed": speed, "sas": enabled,
                "max_deviation_deg": float(deviation_deg(res).max()),
                "max_abs_alpha_beta_gamma_deg": np.degrees(np.abs(res["phi"]).max(axis=0)).round(3).tolist(),
                "lp_infeasible_samples": int((~res["feasible"]).sum()) if enabled else None,
                "path_error_max_m": err, "cases": sas.case_counts[1:].tolist()})
    return sas, res, rep


#: seed Table 4.1 (real robot, SAS on): (line, speed, bounds) -> (max path error mm, max |α|, |β| deg), as printed
SEED_TABLE_4_1 = {("vertical", 0.1, "B1"): ("0.299", "1.04"), ("vertical", 0.1, "B2"): ("0.193", "1.04"),
                  ("vertical", 0.2, "B1"): ("0.628", "3.00"), ("vertical", 0.2, "B2"): ("0.526", "2.99"),
                  ("vertical", 0.4, "B1"): ("1.59", "6.58"), ("vertical", 0.4, "B2"): ("1.05", "6.22"),
                  ("horizontal", 0.03, "B1"): ("0.465", "0.391"), ("horizontal", 0.03, "B2"): ("0.528", "0.391"),
                  ("horizontal", 0.2, "B1"): ("1.35", "2.86"), ("horizontal", 0.2, "B2"): ("1.06", "3.02"),
                  ("horizontal", 0.4, "B1"): ("2.19", "4.57"), ("horizontal", 0.4, "B2"): ("1.64", "5.07")}
#: seed §4.6 bounds of Table 4.1: (rad/s, rad/s²)
TABLE_BOUNDS = {"B1": (8.0, 40.0), "B2": (10.0, 25.0)}
#: the programmed time-law of Table 4.1 (the seed does not give it): the first test's 15 m/s², 1000 m/s³
#: were chosen with ±100 rad/s²; at the vertical line's start they take joint 3 to 59.5 rad/s² without
#: the SAS (beyond B1's 40 and B2's 25), so they are scaled by B2's 25/100
TABLE_LONGITUDINAL = {"velocity": 0.4, "acceleration": 3.75, "jerk": 250.0}
TABLE_SPEEDS = {"vertical": (0.1, 0.2, 0.4), "horizontal": (0.03, 0.1, 0.2, 0.4)}


def table_lines(vertical=0.005, horizontal=0.0035):
    """The seed §4.6 lines around the model's singular point: vertical at x = `vertical`, z from
    z_s + 0.3 down to z_s − 0.25; horizontal at z = z_s + `horizontal`, x 0.65 → −0.2 (y = 0.83)."""
    from planners.paths.cartesian import Path
    from tests.sas_helpers import R_TOOL, Z_SINGULAR

    return {"vertical": Path.line([vertical, 0.83, Z_SINGULAR + 0.3], [vertical, 0.83, Z_SINGULAR - 0.25], R_TOOL),
            "horizontal": Path.line([0.65, 0.83, Z_SINGULAR + horizontal], [-0.2, 0.83, Z_SINGULAR + horizontal],
                                    R_TOOL)}


def table_run(path, speed, bounds, tuning=None, longitudinal=None):
    """One Table 4.1 reference (plain SAS, planners.lp): (sas, run_line result, limits)."""
    from planners.sas.engine import SAS
    from tests.sas_helpers import Q_SEED

    vb, ab = TABLE_BOUNDS[bounds]
    lim = np.array([[-vb] * 6, [vb] * 6, [-ab] * 6, [ab] * 6])
    sas = SAS(kinematics(), path, PERIOD, lim, dict(longitudinal or TABLE_LONGITUDINAL), Q_SEED, tuning=tuning,
              solver=SOLVER)
    sas.set_programmed_speed(speed)
    return sas, run_line(sas, int((path.length / speed + 0.6) / PERIOD)), lim


def table_4_1(vertical=0.005, horizontal=0.0035, tuning=None, longitudinal=None, plant=True):
    """Table 4.1 in closed loop (MuJoCo plant): vertical lines `vertical` beside and horizontal lines
    `horizontal` above the model's singular point (the seed's 5 and 3.5 mm) with the seed's bounds B1
    and B2; path error from the encoders, max |α|, |β|, and the reference's own feasibility (finite
    differences of the published q against the bounds)."""
    from sim_backends.comau_mujoco import ComauPlant

    kin = kinematics()
    rows = []
    for lname, path in table_lines(vertical, horizontal).items():
        for speed in TABLE_SPEEDS[lname]:
            for bname in TABLE_BOUNDS:
                try:
                    sas, res, lim = table_run(path, speed, bname, tuning, longitudinal)
                except (ValueError, AssertionError) as exc:
                    rows.append({"line": lname, "speed": speed, "bounds": bname, "error": str(exc)})
                    continue
                err = math.nan
                if plant:
                    pl = ComauPlant(period=PERIOD, q0=res["q"][0])
                    sig = {k: np.zeros(v) for k, v in {"q_ref": 6, "qd_ref": 6, "qdd_ref": 6, "q_meas": 6,
                                                       "qd_meas": 6, "tcp_meas": 3}.items()}
                    pl.bind(sig)
                    pl.reset()
                    err = 0.0
                    for k in range(len(res["q"]) - 1):
                        sig["q_ref"][:], sig["qd_ref"][:], sig["qdd_ref"][:] = res["q"][k], res["qd"][k], res["qdd"][k]
                        pl.step(k)
                        err = max(err, float(np.linalg.norm(path.position(res["s"][k + 1]) - kin.fk_pin(sig["q_meas"])[0])))
                rep = fd_check(res["q"], lim)
                rows.append({"line": lname, "speed": speed, "bounds": bname, "path_error_max_mm": err * 1e3,
                             "max_abs_alpha_beta_deg": np.degrees(np.abs(res["phi"][:, :2]).max(axis=0)).round(3).tolist(),
                             "reference_violations": rep["violations_total"],
                             "lp_infeasible_samples": int((~res["feasible"]).sum()),
                             "end_deviation_deg": float(deviation_deg(res)[-1])})
                print(f"  Table 4.1 {lname:10s} {speed} m/s {bname}: path error {err * 1e3:.3f} mm, max |a|,|b| "
                      f"{rows[-1]['max_abs_alpha_beta_deg']} deg, reference violations {rep['violations_total']}")
    return rows


#: the seed's variant of each piece the model changed, switched one at a time (planners.sas.engine)
VARIANTS = (("this model's SAS (PLAIN_TUNING)", {}),
            ("seed's OM: steepest ascent at the current pose (lookahead 0)", {"lookahead": 0.0}),
            ("look-ahead without the sight rule (sight 0)", {"sight": 0.0}),
            ("λ1, λ2 at a quarter of the seed's (the hybrid's)", {"lambda1": 7.0 / 1800.0, "lambda2": 1.0 / 9000.0}),
            ("seed's 26 probe poses (probes 1)", {"probes": 1.0}),
            ("seed's sign rows 4.24-4.27 (vel_balance, acc_balance 0)", {"vel_balance": 0.0, "acc_balance": 0.0}),
            ("seed's EBE rows at sample k (prediction 0)", {"prediction": 0.0}),
            ("the drift's response to Φ̇ bounded (drift_response 1, the hybrid's)", {"drift_response": 1.0}),
            ("seed's alarm without hold (hold 0)", {"hold": 0.0}),
            ("seed's OM with the seed's ā, λ1, λ2, no hold", {"lookahead": 0.0, "a_bar": 9.0, "lambda1": 7.0 / 450.0,
                                                              "lambda2": 2.0 / 4500.0, "hold": 0.0}),
            ("SEED_TUNING (every seed variant)", "seed"),
            ("seed's OM, the first test's 15 m/s², 1000 m/s³ time-law", ({"lookahead": 0.0},
                                                                       {"velocity": 0.4, "acceleration": 15.0,
                                                                        "jerk": 1000.0})),
            ("this model's SAS, the first test's 15 m/s², 1000 m/s³ time-law", ({}, {"velocity": 0.4,
                                                                                "acceleration": 15.0,
                                                                                "jerk": 1000.0})))


def variants(vertical=0.005, horizontal=0.0035):
    """Per variant, the reference samples beyond B1/B2 over the Table 4.1 cells (no plant)."""
    from planners.sas.engine import SEED_TUNING

    lines = table_lines(vertical, horizontal)
    rows = []
    for label, spec in VARIANTS:
        longitudinal = None
        if spec == "seed":
            tuning = dict(SEED_TUNING)
        elif isinstance(spec, tuple):
            tuning, longitudinal = spec
        else:
            tuning = spec
        cells = []
        for lname, path in lines.items():
            for speed in TABLE_SPEEDS[lname]:
                for bname in TABLE_BOUNDS:
                    try:
                        _, res, lim = table_run(path, speed, bname, tuning, longitudinal)
                        cells.append(fd_check(res["q"], lim)["violations_total"])
                    except (ValueError, AssertionError):
                        cells.append(None)
        rows.append({"variant": label, "cells": cells})
        print(f"  variant {label}: {cells}")
    return rows


SLOPES = (0.0, -0.5, -1.0, -2.0, -4.0, float("inf"), 4.0, 2.0, 1.0, 0.5)   # Fig. 3.7 / 4.7


def direction_scan(speed=0.4, start_mm=60, step_mm=2, half_length=0.25):
    """Fig. 4.7: per slope, parallel lines in y = 0.83 approaching the singular point 2 mm apart;
    the closest line with 0 finite-difference violations before feasibility is lost, with and
    without the SAS."""
    import math

    from planners.paths.cartesian import Path
    from tests.sas_helpers import R_TOOL, Z_SINGULAR

    p_s = np.array([0.0, 0.83, Z_SINGULAR])
    rows = []
    for m in SLOPES:
        if math.isinf(m):
            d, nrm = np.array([0.0, 0.0, 1.0]), np.array([-1.0, 0.0, 0.0])
        else:
            d = np.array([1.0, 0.0, m]) / math.hypot(1.0, m)
            nrm = np.array([-m, 0.0, 1.0]) / math.hypot(1.0, m)
        row = {"slope": m}
        for on in (False, True):
            closest = None
            for mm in range(start_mm, -1, -step_mm):
                c = p_s + mm * 1e-3 * nrm
                path = Path.line(c + half_length * d, c - half_length * d, R_TOOL)
                try:
                    sas = make_sas(path=path, enabled=on, solver=SOLVER)
                except ValueError:
                    break
                sas.set_programmed_speed(speed)
                try:
                    res = run_line(sas, int((path.length / speed + 0.4) / PERIOD))
                except AssertionError:
                    break
                if fd_check(res["q"])["violations_total"]:
                    break
                closest = mm
            row["sas" if on else "nominal"] = closest
        rows.append(row)
        print(f"  direction scan slope {m}: closest feasible line nominal {row['nominal']} mm, SAS {row['sas']} mm")
    return rows


def plot_first_test(out, runs, distance):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    (_, off, _), (_, on, _) = runs[distance, False], runs[distance, True]
    t = np.arange(len(on["q"])) * PERIOD
    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for res, style, lab in ((off, "--", "without SAS"), (on, "-", "with SAS")):
        ax[0].plot(t, res["qd"][:, 3], style, label=lab)
        ax[1].plot(t, res["qdd"][:, 3], style, label=lab)
    for a_, lim in ((ax[0], 10.0), (ax[1], 100.0)):
        a_.axhline(lim, color="k", ls=":")
        a_.axhline(-lim, color="k", ls=":")
    ax[0].set_ylabel("joint 4 velocity [rad/s]")
    ax[1].set_ylabel("joint 4 acceleration [rad/s²]")
    ax[1].set_xlabel("t [s]")
    ax[0].legend()
    fig.suptitle(f"Fig. 4.3 equivalent, line {distance * 100:.1f} cm above the singular point")
    fig.savefig(out / f"fig4_3_joint4_{int(distance * 1e3)}mm.png", dpi=110)
    plt.close(fig)
    for i, name in ((0, "alpha"), (1, "beta")):
        fig, ax = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
        ax[0].plot(t, on["phi"][:, i], label=name)
        ax[0].plot(t, on["phi_hat"][:, i], "--", label=name + "-hat (OM)")
        ax[1].plot(t, on["phid"][:, i])
        ax[1].plot(t, on["bounds"][:, i], ":k")
        ax[1].plot(t, on["bounds"][:, 3 + i], ":k")
        ax[2].plot(t, on["phidd"][:, i])
        ax[2].plot(t, on["bounds"][:, 6 + i], ":k")
        ax[2].plot(t, on["bounds"][:, 9 + i], ":k")
        ax[0].set_ylabel(f"{name} [rad]")
        ax[1].set_ylabel(f"{name}-dot [rad/s]")
        ax[2].set_ylabel(f"{name}-ddot [rad/s²]")
        ax[2].set_xlabel("t [s]")
        ax[0].legend()
        fig.suptitle(f"Fig. {4.4 + 0.1 * i:.1f} equivalent ({distance * 100:.1f} cm): {name} with the EBE bounds")
        fig.savefig(out / f"fig4_{4 + i}_{name}_{int(distance * 1e3)}mm.png", dpi=110)
        plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=str(ROOT / "runs" / "sas"))
    ap.add_argument("--quick", action="store_true", help="coarser z scan")
    ap.add_argument("--solver", default="custom", help="custom (planners.lp) or highs")
    ap.add_argument("--sections", default="first,zscan,table,variants,directions",
                    help="comma-separated: first (Figs 4.3-4.5), zscan (Fig. 4.6), table (Table 4.1), "
                         "variants (the seed's variants on the Table 4.1 cells), directions (Fig. 4.7); "
                         "table, variants and directions are skipped with --quick")
    ap.add_argument("--docs", type=FsPath, nargs="?", const=ROOT / "docs" / "sas.md",
                    help="also write the tables of the sections run into this page (default docs/sas.md)")
    a = ap.parse_args(argv)
    sections = set(a.sections.split(","))
    unknown = sections - {"first", "zscan", "table", "variants", "directions"}
    if unknown:
        ap.error(f"--sections: unknown {sorted(unknown)}")
    global SOLVER
    SOLVER = a.solver
    out = FsPath(a.out)
    out.mkdir(parents=True, exist_ok=True)
    summary = {"solver": SOLVER, "first_test": {}, "z_scan": {}, "cases": [0, 0, 0, 0]}
    runs = {}
    for d in ((0.043, 0.025) if "first" in sections else ()):
        for on in (False, True):
            runs[d, on] = one_run(d, on)
            summary["first_test"][f"{d * 1e3:.0f}mm_{'sas' if on else 'nominal'}"] = runs[d, on][2]
            print(f"first test {d * 1e3:.0f} mm, SAS {'on ' if on else 'off'}: "
                  f"{runs[d, on][2]['violations_total']} FD violations, max deviation "
                  f"{runs[d, on][2]['max_deviation_deg']:.2f} deg, path error {runs[d, on][2]['path_error_max_m']:.1e} m")
        plot_first_test(out, runs, d)
    step = 10 if a.quick else 5
    for speed in ((0.4, 0.1) if "zscan" in sections else ()):
        rows = []
        for mm in range(-27, 44, step):
            for on in (False, True):
                _, _, rep = one_run(mm * 1e-3, on, speed)
                rows.append(rep)
                if on:
                    summary["cases"] = [x + y for x, y in zip(summary["cases"], rep["cases"])]
            nom, sas = rows[-2], rows[-1]
            print(f"  {speed} m/s z {mm:+3d} mm: nominal {nom['violations_total']:4d} viol, SAS "
                  f"{sas['violations_total']:4d} viol, deviation {sas['max_deviation_deg']:.2f} deg")
        summary["z_scan"][str(speed)] = rows
        ok = [r["distance_mm"] for r in rows if r["sas"] and r["violations_total"] == 0]
        bad = [r["distance_mm"] for r in rows if r["sas"] and r["violations_total"] > 0]
        summary["z_scan"][f"{speed}_precluded_mm"] = [min(bad), max(bad)] if bad else None
        summary["z_scan"][f"{speed}_feasible_mm"] = ok
    if not a.quick and "table" in sections:
        summary["table_4_1"] = table_4_1()
    if not a.quick and "variants" in sections:
        summary["variants"] = variants()
    if not a.quick and "directions" in sections:
        summary["direction_scan_0.4"] = direction_scan()
    tot = sum(summary["cases"])
    summary["cases_share_percent"] = [round(100 * c / tot, 3) for c in summary["cases"]] if tot else None
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(7, 4))
        for speed in [v for v in ("0.4", "0.1") if v in summary["z_scan"]]:
            rows = [r for r in summary["z_scan"][speed] if r["sas"]]
            z = [r["distance_mm"] for r in rows]
            dev = [r["max_deviation_deg"] if r["violations_total"] == 0 else np.nan for r in rows]
            ax.plot(z, dev, "o-", label=f"{speed} m/s (gaps: infeasible)")
        ax.set_xlabel("line height above the singular point [mm]")
        ax.set_ylabel("max orientation deviation [deg]")
        ax.legend()
        fig.savefig(out / "fig4_6_z_scan.png", dpi=110)
        plt.close(fig)
    except ImportError:
        pass
    if summary["z_scan"]:
        print(f"precluded band 0.4 m/s: {summary['z_scan']['0.4_precluded_mm']} mm; "
              f"0.1 m/s: {summary['z_scan']['0.1_precluded_mm']} mm")
        print(f"LP cases 1..4: {summary['cases']} ({summary['cases_share_percent']} %)")
    if a.docs:
        from benchmarks.docs_block import replace_block

        for name, body in docs_tables(summary, step).items():
            replace_block(a.docs, name, body)
        print(f"tables written into {a.docs}")
    print(f"wrote {out}/summary.json and figures")


def _deg(x):
    return f"{x:.2f}°"


def docs_tables(summary, step_mm) -> dict[str, str]:
    """The generated blocks of docs/sas.md by name, for the sections in the summary."""
    out = {}
    ft = summary["first_test"]
    if ft:
        L = ["| line | SAS | FD violations joint 4 / joint 6 | max \\|q̇4\\| | max \\|q̈4\\| | max deviation "
             "| LP without solution | path error |", "|---|---|---|---|---|---|---|---|"]
        for d in (43, 25):
            for on in (False, True):
                r = ft[f"{d}mm_{'sas' if on else 'nominal'}"]
                v, a = r["velocity_violations"], r["acceleration_violations"]
                viol = f"{v[3] + a[3]} / {v[5] + a[5]}"
                if v[3] + a[3] + v[5] + a[5]:
                    viol += f" ({v[3]} + {a[3]}, {v[5]} + {a[5]} vel + acc)"
                elif on:
                    viol = f"**{viol}**"
                abg = r["max_abs_alpha_beta_gamma_deg"]
                dev = f"{_deg(r['max_deviation_deg'])} (α {abg[0]:.1f}°, β {abg[1]:.1f}°)" if on else "—"
                lp = f"{r['lp_infeasible_samples']} samples" if on else "—"
                L.append(f"| {d / 10:.1f} cm | {'on' if on else 'off'} | {viol} | {r['max_abs_velocity'][3]:.2f} "
                         f"| {r['max_abs_acceleration'][3]:.1f} | {dev} | {lp} | {r['path_error_max_m']:.1e} m |")
        out["sas_first_test"] = "\n".join(L)
    if summary["z_scan"]:
        L = [f"| speed | feasible with the SAS (mm, {step_mm} mm steps) | infeasible with the SAS | nominal feasible "
             "| max deviation where feasible |", "|---|---|---|---|---|"]
        for speed in ("0.4", "0.1"):
            rows = summary["z_scan"].get(speed)
            if not rows:
                continue
            ok = summary["z_scan"][f"{speed}_feasible_mm"]
            bad = [r["distance_mm"] for r in rows if r["sas"] and r["violations_total"] > 0]
            nominal_ok = [r["distance_mm"] for r in rows if not r["sas"] and r["violations_total"] == 0]
            devs = [r["max_deviation_deg"] for r in rows if r["sas"] and r["violations_total"] == 0]
            L.append(f"| {speed} m/s | {', '.join(f'{x:+.0f}' for x in ok) or 'none'} | "
                     f"{', '.join(f'{x:+.0f}' for x in bad) or 'none'} | "
                     f"{', '.join(f'{x:+.0f}' for x in nominal_ok) or 'none'} | "
                     f"{f'{min(devs):.1f}-{max(devs):.1f}°' if devs else '—'} |")
        sh = summary.get("cases_share_percent")
        if sh:
            L += ["", f"LP warm-start cases over the scan's {sum(summary['cases'])} solves: case 1 {sh[0]} %, "
                      f"case 2 {sh[1]} %, case 3 {sh[2]} %, case 4 {sh[3]} %."]
        out["sas_z_scan"] = "\n".join(L)
    if "table_4_1" in summary:
        L = ["| line | speed | bounds | reference samples beyond the bounds | LP without solution "
             "| path error max (encoders) | seed | max \\|α\\|, \\|β\\| | seed | deviation at the end |",
             "|---|---|---|---|---|---|---|---|---|---|"]
        for r in summary["table_4_1"]:
            if "error" in r:
                L.append(f"| {r['line']} | {r['speed']} m/s | {r['bounds']} | refused: {r['error']} | | | | | | |")
                continue
            ab = r["max_abs_alpha_beta_deg"]
            bad = r["reference_violations"]
            seed = SEED_TABLE_4_1.get((r["line"], r["speed"], r["bounds"]))
            L.append(f"| {r['line']} | {r['speed']} m/s | {r['bounds']} | {f'**{bad}**' if bad else 0} | "
                     f"{r['lp_infeasible_samples']} | {r['path_error_max_mm']:.2f} mm | "
                     f"{f'{seed[0]} mm' if seed else '—'} | {ab[0]:.2f}°, {ab[1]:.2f}° | "
                     f"{f'{seed[1]}°' if seed else '—'} | {r['end_deviation_deg']:.3f}° |")
        out["sas_table_4_1"] = "\n".join(L)
    if "variants" in summary:
        names = [f"{lname[0]} {speed} {b}" for lname in ("vertical", "horizontal") for speed in TABLE_SPEEDS[lname]
                 for b in TABLE_BOUNDS]
        L = ["| variant | total | " + " | ".join(names) + " |", "|---|---|" + "---|" * len(names)]
        for r in summary["variants"]:
            tot = sum(c for c in r["cells"] if c is not None)
            fails = sum(c is None for c in r["cells"])
            cells = " | ".join("IK failed" if c is None else str(c) for c in r["cells"])
            L.append(f"| {r['variant']} | {tot}{f' (+{fails} IK failed)' if fails else ''} | {cells} |")
        out["sas_variants"] = "\n".join(L)
    if "direction_scan_0.4" in summary:
        rows = summary["direction_scan_0.4"]
        names = {0.0: "0", -0.5: "−1/2", -1.0: "−1", -2.0: "−2", -4.0: "−4", float("inf"): "∞", 4.0: "4",
                 2.0: "2", 1.0: "1", 0.5: "1/2"}
        L = ["| slope m | " + " | ".join(names.get(r["slope"], f"{r['slope']:g}") for r in rows) + " |",
             "|---|" + "---|" * len(rows)]
        for key, label in (("nominal", "without SAS"), ("sas", "with SAS")):
            L.append(f"| {label} | " + " | ".join("none" if r[key] is None else str(r[key]) for r in rows) + " |")
        out["sas_direction_scan"] = "\n".join(L)
    return out


if __name__ == "__main__":
    main()
