"""Hybrid SAS + TSS (docs/future-work.md §2): the section ``hybrid`` of benchmarks/future_work.py.

1. Fig. 4.7 scan: per slope (10) and programmed speed, parallel lines in y = 0.83 approaching the
   singular point from 60 mm; the closest line with 0 finite-difference violations (joint
   velocity and acceleration, ±10 rad/s, ±100 rad/s²) before feasibility is first lost, for the
   nominal motion (no TSS), the Cartesian JC-TSS (ch. 3, same limits plus Table 3.2's joint jerk,
   Cartesian and longitudinal limits at the programmed speed), the plain SAS and the hybrid. The
   walk moves in `stride` mm steps, then `step` mm within the last stride (feasibility taken as
   monotone within a stride); 0 means every line down to the singular point itself.
2. The line through the singular point itself (slope 0), programmed 0.4 and 0.8 m/s: the checks
   of tests.sas_helpers.independent_check (finite differences of q, pinocchio FK), time lost
   against the programmed time-law.
3. Cost per cycle: the hybrid and the plain SAS stepped alternately on the same line (2.5 cm above
   the singular point, where both run), p50 / p99; the hybrid alone on the singular line.
"""
from __future__ import annotations

import math
import time

import numpy as np

from tests.sas_helpers import (LIMITS, PERIOD, Q_SEED, arrival, independent_check, kinematics, make_sas,
                               programmed_arrival, run_line, scan_line)

SLOPES = (0.0, -0.5, -1.0, -2.0, -4.0, math.inf, 4.0, 2.0, 1.0, 0.5)   # Fig. 4.7
METHODS = ("nominal", "tss", "sas", "hybrid")


def _fd_violations(q) -> int:
    d1 = np.diff(q, axis=0) / PERIOD
    d2 = np.diff(q, 2, axis=0) / PERIOD**2
    return int(np.sum(np.abs(d1) > LIMITS[1] * (1 + 1e-9)) + np.sum(np.abs(d2) > LIMITS[3] * (1 + 1e-9)))


def _sas_line_ok(path, speed, method) -> bool:
    kw = {"enabled": method != "nominal"}
    if method == "hybrid":
        kw["hybrid"] = {}
    try:
        sas = make_sas(path=path, solver="custom", **kw)
    except ValueError:
        return False
    sas.set_programmed_speed(speed)
    try:
        res = run_line(sas, int((path.length / speed + 1.0) / PERIOD))
    except AssertionError:          # IK failure (a singular configuration on the way)
        return False
    return arrival(res, path.length) is not None and _fd_violations(res["q"]) == 0


def _tss_line_ok(path, speed) -> bool:
    from benchmarks.comau_experiments import limits_for_speed, run
    from planners.tss.path_check import PathRefused, check_path

    lim = limits_for_speed(speed)
    lim.joint[0], lim.joint[1] = LIMITS[0], LIMITS[1]
    lim.joint[2], lim.joint[3] = LIMITS[2], LIMITS[3]
    kin = kinematics()
    try:
        chk = check_path(kin, path, np.asarray(Q_SEED, dtype=float), ds=2e-3)
    except (PathRefused, ValueError):
        return False
    res = run(kin, path, "jerk", chk, lim, max_time=40.0)
    return bool(res["reached"]) and _fd_violations(res["q"]) == 0


def line_ok(method, slope, mm, speed) -> bool:
    path = scan_line(slope, mm * 1e-3)
    return _tss_line_ok(path, speed) if method == "tss" else _sas_line_ok(path, speed, method)


def closest_line(method, slope, speed, start=60, stride=10, step=2):
    """mm of the closest feasible line before feasibility is first lost (None: not even at start)."""
    if not line_ok(method, slope, start, speed):
        return None
    mm = start
    while mm - stride >= 0 and line_ok(method, slope, mm - stride, speed):
        mm -= stride
    while mm - step >= 0 and line_ok(method, slope, mm - step, speed):
        mm -= step
    return mm


def direction_scan(speeds, slopes=SLOPES, stride=10, step=2, log=print):
    rows = []
    for v in speeds:
        for m in slopes:
            row = {"speed": v, "slope": m}
            for method in METHODS:
                t0 = time.perf_counter()
                row[method] = closest_line(method, m, v, stride=stride, step=step)
                row[f"{method}_s"] = round(time.perf_counter() - t0, 1)
            rows.append(row)
            log(f"  scan {v} m/s slope {m}: " + ", ".join(f"{k} {row[k]}" for k in METHODS))
    return rows


def through_singular_point(speeds=(0.1, 0.4, 0.8)):
    """The slope-0 line through (0, 0.83, Z_SINGULAR): every method, and the hybrid's figures."""
    path = scan_line(0.0, 0.0)
    out = {}
    runs = {}
    for v in speeds:
        row = {}
        for method in ("nominal", "sas"):
            row[method] = "feasible" if _sas_line_ok(path, v, method) else "infeasible"
        row["tss"] = "feasible" if _tss_line_ok(path, v) else "refused or infeasible"
        sas = make_sas(path=path, solver="custom", hybrid={})
        sas.set_programmed_speed(v)
        res = run_line(sas, int((path.length / v + 1.5) / PERIOD))
        chk = independent_check(res, path)
        t = arrival(res, path.length)
        t_prog = programmed_arrival(path.length, v)
        sd = np.diff(res["s"]) / PERIOD
        row["hybrid"] = {**chk, "arrival_s": t, "programmed_arrival_s": t_prog,
                         "time_lost_s": None if t is None else t - t_prog,
                         "min_speed_mid_path": float(sd[(res["s"][:-1] > 0.05) & (res["s"][:-1] < path.length - 0.05)].min()),
                         "lp_infeasible_samples": int((~res["feasible"]).sum()),
                         "final_phi": res["phi"][-1].tolist()}
        out[str(v)] = row
        runs[v] = res
    return out, runs


def lines_through_singular_point(slopes=SLOPES, speeds=(0.1, 0.4, 0.8)):
    """The hybrid alone on lines through the singular point in every direction of the scan: the
    engine's references (no block fallback), checked independently (tests.sas_helpers)."""
    rows = []
    for m in slopes:
        path = scan_line(m, 0.0)
        for v in speeds:
            row = {"slope": m, "speed": v}
            try:
                sas = make_sas(path=path, solver="custom", hybrid={})
            except ValueError as exc:
                rows.append({**row, "failed": f"refused: {exc}"})
                continue
            sas.set_programmed_speed(v)
            try:
                res = run_line(sas, int((path.length / v + 1.5) / PERIOD))
            except AssertionError:
                rows.append({**row, "failed": "IK failed (a singular configuration reached)"})
                continue
            t = arrival(res, path.length)
            rows.append({**row, **independent_check(res, path), "arrival_s": t,
                         "time_lost_s": None if t is None else t - programmed_arrival(path.length, v),
                         "lp_infeasible_samples": int((~res["feasible"]).sum())})
    return rows


def cycle_cost(n_cycles=4000, repeats=3):
    """Plain SAS vs hybrid, stepped alternately on the 2.5 cm line; hybrid alone through the singular point."""
    near = scan_line(0.0, 0.025)
    plain = make_sas(path=near, solver="custom")
    hyb = make_sas(path=near, solver="custom", hybrid={})
    hyb_sing = make_sas(path=scan_line(0.0, 0.0), solver="custom", hybrid={})
    times = {"plain": [], "hybrid": [], "hybrid_singular_line": []}
    for _ in range(repeats):
        for sas in (plain, hyb, hyb_sing):
            sas.reset(0.0)
            sas.state.target[0] = sas.path.length
        for _ in range(n_cycles):
            for name, sas in (("plain", plain), ("hybrid", hyb), ("hybrid_singular_line", hyb_sing)):
                if abs(sas.state.time_law[0] - sas.path.length) < 1e-9 and abs(sas.state.time_law[1]) < 1e-12:
                    sas.state.target[0] = 0.0 if sas.state.target[0] > 0 else sas.path.length   # back and forth
                t0 = time.perf_counter_ns()
                sas.step()
                times[name].append(time.perf_counter_ns() - t0)
    out = {}
    for name, t in times.items():
        d = np.asarray(t) / 1e3
        out[name] = {"p50_us": float(np.percentile(d, 50)), "p99_us": float(np.percentile(d, 99)), "cycles": int(d.size)}
    out["ratio_p50"] = out["hybrid"]["p50_us"] / out["plain"]["p50_us"]
    out["ratio_p99"] = out["hybrid"]["p99_us"] / out["plain"]["p99_us"]
    return out


def plot_singular_line(runs, png):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for v, res in runs.items():
        t = np.arange(len(res["s"])) * PERIOD
        ax[0].plot(t[:-1], np.diff(res["s"]) / PERIOD, label=f"programmed {v} m/s")
        ax[1].plot(t, np.degrees(res["phi"][:, 0]), label=f"α, {v} m/s")
        ax[1].plot(t, np.degrees(res["phi"][:, 1]), "--", label=f"β, {v} m/s")
        ax[2].plot(t[:-1], np.abs(np.diff(res["q"][:, 3])) / PERIOD, label=f"|q̇4| (FD), {v} m/s")
    ax[2].axhline(10.0, color="k", ls=":")
    ax[0].set_ylabel("ṡ [m/s]")
    ax[1].set_ylabel("Φ [deg]")
    ax[2].set_ylabel("|q̇4| [rad/s]")
    ax[2].set_xlabel("t [s]")
    for a in ax:
        a.legend(fontsize=7)
    fig.suptitle("Hybrid SAS + TSS on the line through the singular point (slope 0)")
    fig.savefig(png, dpi=110)
    plt.close(fig)


def hybrid_section(out, quick: bool, log=print) -> dict:
    t0 = time.perf_counter()
    cost = cycle_cost()
    log(f"cycle p50 plain {cost['plain']['p50_us']:.1f} µs, hybrid {cost['hybrid']['p50_us']:.1f} µs; "
        f"p99 {cost['plain']['p99_us']:.1f} / {cost['hybrid']['p99_us']:.1f} µs")
    sing, runs = through_singular_point()
    plot_singular_line(runs, out / "hybrid_singular_line.png")
    for v, row in sing.items():
        h = row["hybrid"]
        log(f"through the singular point {v} m/s: nominal {row['nominal']}, TSS {row['tss']}, SAS {row['sas']}; "
            f"hybrid violations {h['violations']}, max dev {h['max_deviation_deg']:.2f} deg, time lost "
            f"{h['time_lost_s']}, qd/lim {h['qd_over_limit']:.3f}, qdd/lim {h['qdd_over_limit']:.3f}, "
            f"line distance {h['line_distance_m']:.1e} m")
    lines = lines_through_singular_point()
    log(f"lines through the singular point: {sum(1 for r in lines if 'failed' not in r and r['violations'] == 0)} "
        f"of {len(lines)} clean")
    speeds = (0.4, 0.1) if quick else (0.4, 0.3, 0.2, 0.1)
    scan = direction_scan(speeds, log=log)
    return {"quick": quick, "cycle_cost": cost, "through_singular_point": sing, "lines": lines, "scan": scan,
            "scan_settings": {"start_mm": 60, "stride_mm": 10, "step_mm": 2, "speeds": list(speeds)},
            "runtime_s": time.perf_counter() - t0}
