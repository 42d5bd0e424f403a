"""Seed §3.4 experiments on the Comau Smart SiX model: JC-TSS vs AC-TSS vs nominal time-law.

    python benchmarks/comau_experiments.py [--out runs/comau] [--quick] [--no-scan] [--docs [PAGE]]

1. The §3.4 line: x from +0.25 to -0.25 m, y = 0.83 m, 1.8 cm above the model's wrist singular
   point, constant orientation (approach +y), step time-law s_d = s_f, R- = 0. For both TSSs every
   joint and Cartesian limit is checked at every published sample *independently*: finite
   differences of the published joint references and pinocchio FK of them (not the TSS's numba
   kinematics). The reference position error |FK(q_k) - p(s_k)| and arrival at s_f are checked.
   Figures like Figs 3.2-3.5, a Table-3.3-like table of tracking errors from the MuJoCo closed
   loop, and the AC-TSS jerk chattering quantified.
2. Nominal time-law without TSS on the same path: which joint limits are violated, by how much.
3. The scan of Figs 3.7-3.8: parallel lines (1 mm apart) approaching the singular point with
   slopes m in {0, +-1/2, +-1, +-2, +-4, inf} in the xz-plane, speeds 0.1-0.4 m/s; for no-TSS,
   AC-TSS and JC-TSS the distance of the last feasible line.
Writes figures, results.json and results.md into --out; with --docs also the tables of
docs/comau.md (benchmarks/docs_block.py; the scan's only when it ran in full).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path as FsPath

import numpy as np

ROOT = FsPath(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from planners.kinematics.arm import ArmKinematics, wrist_singular_configuration  # noqa: E402
from planners.paths.cartesian import Path  # noqa: E402
from planners.paths.orientation import orientation_from_config  # noqa: E402
from planners.tss.cartesian_tss import CartesianTSS, ScalingLimits  # noqa: E402
from planners.tss.path_check import PathRefused, check_path  # noqa: E402

PERIOD = 0.002
SEED_DISTANCE = 0.018          # §3.4: 1.8 cm above the singular point
HALF_LENGTH = 0.25
MARGIN = 0.97                  # estimator safety factor (joint and Cartesian limits)
R_TOOL = orientation_from_config({"approach": [0.0, 1.0, 0.0], "x_axis": [0.0, 0.0, -1.0]})
SLOPES = (0.0, 0.5, -0.5, 1.0, -1.0, 2.0, -2.0, 4.0, -4.0, math.inf)
SPEEDS = (0.4, 0.3, 0.2, 0.1)
METHODS = ("none", "accel", "jerk")
LABEL = {"none": "no TSS", "accel": "AC-TSS", "jerk": "JC-TSS"}


# ----------------------------------------------------------------------------- set-up
def setup():
    kin = ArmKinematics()
    q_sing = wrist_singular_configuration(kin)
    p_sing, _ = kin.fk_pin(q_sing)
    # a seed on the q5 > 0 wrist branch for lines near the singular point
    q_seed = q_sing + np.array([0.3, 0.05, 0.05, -1.5, 0.3, 1.5])
    return kin, p_sing, q_sing, q_seed


def seed_line(p_sing, distance=SEED_DISTANCE) -> Path:
    z = p_sing[2] + distance
    return Path.line([HALF_LENGTH, p_sing[1], z], [-HALF_LENGTH, p_sing[1], z], R_TOOL)


def scan_line(p_sing, slope, distance) -> Path:
    """Line in the xz-plane (y = y_sing) with slope dz/dx = slope, at `distance` from the singular point."""
    if math.isinf(slope):
        d = np.array([0.0, 0.0, 1.0])
        nrm = np.array([-1.0, 0.0, 0.0])
    else:
        d = np.array([1.0, 0.0, slope]) / math.hypot(1.0, slope)
        nrm = np.array([-slope, 0.0, 1.0]) / math.hypot(1.0, slope)
    c = p_sing + distance * nrm
    return Path.line(c + HALF_LENGTH * d, c - HALF_LENGTH * d, R_TOOL)


def limits_for_speed(v: float) -> ScalingLimits:
    lim = ScalingLimits.table_3_2()
    lim.longitudinal[0:2] = (-v, v)
    return lim


def run(kin, path, mode, check, limits, margin=MARGIN, max_time=60.0, r_minus_zero=True, **kw):
    tss = CartesianTSS(kin, path, limits, PERIOD, mode=mode, margin=margin, check=check, **kw)
    if mode == "none":
        # nominal time-law ("commercial planner"): jerk-limited s-curve within the longitudinal
        # limits and the linear Cartesian ones (|p'| = 1), blind to the joint limits
        lin = limits.cartesian[:, :3]
        tss.longitudinal[2] = max(tss.longitudinal[2], lin[2].max())
        tss.longitudinal[3] = min(tss.longitudinal[3], lin[3].min())
        tss.longitudinal[4] = max(tss.longitudinal[4], lin[4].max())
        tss.longitudinal[5] = min(tss.longitudinal[5], lin[5].min())
    if r_minus_zero:  # §3.4: R- = 0, no backward motion
        tss.longitudinal[0] = 0.0
    res = tss.run_to(path.length, max_time=max_time)
    res["mode"] = mode
    return res


# ----------------------------------------------------------------------------- independent check
def _log_rot(E):
    c = max(-1.0, min(1.0, 0.5 * (np.trace(E) - 1.0)))
    v = 0.5 * np.array([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]])
    s = np.linalg.norm(v)
    th = math.atan2(s, c)
    return v if s < 1e-12 else v * th / s


def check_references(kin, path, res, limits: ScalingLimits, check_jerk=True, rtol=1e-9):
    """Check every published sample against the limits, independently of the TSS code.

    Joint velocity/acceleration/jerk: first/second/third finite differences of the published q_ref
    (a difference quotient is a positively weighted average of the derivative over its stencil, so
    it can only exceed a limit if the trajectory does). Cartesian: pinocchio FK of each q_ref, then
    the same differences of the positions and of the rotation increments. Path: |FK(q_k) - p(s_k)|.
    """
    T = res["period"]
    q = res["q"]
    s = res["state"][:, 0]
    n = len(q)
    P = np.zeros((n, 3))
    Rs = np.zeros((n, 3, 3))
    for k in range(n):
        P[k], Rs[k] = kin.fk_pin(q[k])
    p_des = np.array([path.position(x) for x in s])
    path_err = float(np.max(np.linalg.norm(P - p_des, axis=1))) if n else 0.0
    W = np.array([_log_rot(Rs[k + 1] @ Rs[k].T) / T for k in range(n - 1)])
    out = {"samples": n, "path_error_max": path_err}
    jl, cl = limits.joint, limits.cartesian
    d1 = np.diff(q, axis=0) / T
    d2 = np.diff(q, 2, axis=0) / T**2
    d3 = np.diff(q, 3, axis=0) / T**3
    v1 = np.hstack([np.diff(P, axis=0) / T, W])
    v2 = np.diff(v1, axis=0) / T
    v3 = np.diff(v1, 2, axis=0) / T**2
    # Cartesian values come from FK of references that are exact to IK_EXACT (m, rad): a k-th
    # difference quotient can carry 2^k IK_EXACT / T^k of that; joint values are exact.
    IK_EXACT = 1e-10
    items = [("joint_velocity", d1, jl[0], jl[1], 0.0), ("joint_acceleration", d2, jl[2], jl[3], 0.0),
             ("cartesian_velocity", v1, cl[0], cl[1], 2 * IK_EXACT / T),
             ("cartesian_acceleration", v2, cl[2], cl[3], 4 * IK_EXACT / T**2)]
    if check_jerk:
        items += [("joint_jerk", d3, jl[4], jl[5], 0.0), ("cartesian_jerk", v3, cl[4], cl[5], 8 * IK_EXACT / T**3)]
    total = 0
    for name, x, lo, hi, noise in items:
        if len(x) == 0:
            out[name] = {"violations": 0, "max_ratio": 0.0}
            continue
        ratio = np.maximum(x / hi, x / lo)            # lo < 0 < hi: ratio > 1 means a violation
        viol = (x > hi * (1 + rtol) + noise) | (x < lo * (1 + rtol) - noise)
        out[name] = {"violations": int(viol.sum()), "max_ratio": float(ratio.max()),
                     "worst_axis": int(np.argmax(ratio.max(axis=0))) + 1,
                     "per_axis_max_ratio": [float(v) for v in ratio.max(axis=0)]}
        total += int(viol.sum())
    out["violations_total"] = total
    out["reached"] = bool(res["reached"])
    return out


# ----------------------------------------------------------------------------- closed loop (MuJoCo)
def closed_loop(kin, res):
    """Feed the published references to ComauPlant sample by sample; tracking error from encoders."""
    from sim_backends.comau_mujoco import ComauPlant

    plant = ComauPlant(period=res["period"])
    sig = {name: np.zeros(n) for name, n in
           {"q_ref": 6, "qd_ref": 6, "qdd_ref": 6, "q_meas": 6, "qd_meas": 6, "tcp_meas": 3}.items()}
    plant.bind(sig)
    plant.reset()
    n = len(res["q"])
    err = np.zeros((n - 1, 3))
    qm = np.zeros((n - 1, 6))
    for k in range(n - 1):
        sig["q_ref"][:] = res["q"][k]
        sig["qd_ref"][:] = res["qd"][k]
        sig["qdd_ref"][:] = res["qdd"][k]
        plant.step(k)
        qm[k] = sig["q_meas"]
        p_meas, _ = kin.fk_pin(sig["q_meas"])      # end effector from the encoders (as the seed)
        err[k] = res["p"][k + 1] - p_meas
    return err, qm


def tracking_table(err, T):
    ez = err[:, 2]
    return {"e_z_max": float(np.max(np.abs(ez))), "E|e_z|": float(np.mean(np.abs(ez))),
            "var(e_z)": float(np.var(ez)), "e_z_rms": float(np.sqrt(np.mean(ez**2))),
            "sum|e_z|": float(np.sum(np.abs(ez))), "int|e_z|dt": float(np.sum(np.abs(ez)) * T),
            "e_x_max": float(np.max(np.abs(err[:, 0]))), "e_y_max": float(np.max(np.abs(err[:, 1])))}


def chattering(res):
    """Jerk chattering of the longitudinal acceleration and of the wrist joint references."""
    T = res["period"]
    sdd = res["state"][:, 2]
    dsdd = np.diff(sdd)
    moving = dsdd[np.abs(dsdd) > 1e-6]          # ignore round-off while s-ddot is constant
    reversals = int(np.sum(np.sign(moving[1:]) * np.sign(moving[:-1]) < 0))
    q = res["q"]
    d3 = np.diff(q, 3, axis=0) / T**3
    return {"total_variation_sdd": float(np.sum(np.abs(dsdd))),
            "sdd_reversals": reversals,
            "max_abs_sddd": float(np.max(np.abs(dsdd)) / T),
            "joint4_jerk_rms": float(np.sqrt(np.mean(d3[:, 3] ** 2))),
            "joint6_jerk_rms": float(np.sqrt(np.mean(d3[:, 5] ** 2))),
            "joint4_jerk_max": float(np.max(np.abs(d3[:, 3]))),
            "joint6_jerk_max": float(np.max(np.abs(d3[:, 5])))}


# ----------------------------------------------------------------------------- scan (Figs 3.7-3.8)
def line_feasible(kin, path, mode, q_seed, limits, check_cache=None, key=None):
    """Feasible = accepted by the pre-check, reaches s_f, no limit violated at any published sample
    (independent check; jerk only for the JC-TSS), reference path error <= 1e-9 m."""
    if check_cache is not None and key in check_cache:
        chk = check_cache[key]
    else:
        try:
            chk = check_path(kin, path, q_seed, ds=2e-3)
        except PathRefused:
            chk = None
        if check_cache is not None:
            check_cache[key] = chk
    if chk is None:
        return False
    res = run(kin, path, mode, chk, limits, max_time=120.0)
    if not res["reached"]:
        return False
    rep = check_references(kin, path, res, limits, check_jerk=(mode == "jerk"))
    return rep["violations_total"] == 0 and rep["path_error_max"] <= 1e-9


def scan_direction(kin, p_sing, q_seed, mode, slope, speed, d_start=0.200, coarse=0.010, step=0.001,
                   cache=None):
    """Distance of the last feasible line approaching the singular point (Fig. 3.7).

    Lines are 1 mm apart; to keep the run short the approach first moves in 10 mm strides and
    then walks the last stride 1 mm at a time (feasibility is taken as monotone within a stride).
    Returns None when not even the line at d_start is feasible.
    """
    limits = limits_for_speed(speed)
    cache = {} if cache is None else cache
    mm = lambda d: int(round(d / step))

    def ok(i):
        d = i * step
        return line_feasible(kin, scan_line(p_sing, slope, d), mode, q_seed, limits, cache, (slope, i))

    i = mm(d_start)
    if not ok(i):
        return None
    stride = mm(coarse)
    while i - stride >= 1 and ok(i - stride):
        i -= stride
    while i - 1 >= 1 and ok(i - 1):
        i -= 1
    return i * step


# ----------------------------------------------------------------------------- figures
def figures(out, results, limits):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    for mode, fig_name, rows in (("accel", "fig3_2_ac_tss.png", 3), ("jerk", "fig3_3_jc_tss.png", 4)):
        r = results[mode]
        T = r["period"]
        t = np.arange(len(r["state"])) * T
        st, b = r["state"], r["bounds"]
        fig, ax = plt.subplots(rows, 1, figsize=(8, 2.3 * rows), sharex=True)
        ax[0].plot(t, st[:, 0]); ax[0].set_ylabel("s [m]")
        ax[1].plot(t, st[:, 1], label="ṡ"); ax[1].plot(t, b[:, 1], "--", label="R+"); ax[1].plot(t, b[:, 0], ":", label="R-")
        ax[1].set_ylabel("ṡ [m/s]"); ax[1].legend(loc="upper right")
        ax[2].plot(t, st[:, 2], label="s̈"); ax[2].plot(t, np.clip(b[:, 3], -40, 40), "--", label="S+")
        ax[2].plot(t, np.clip(b[:, 2], -40, 40), ":", label="S-"); ax[2].set_ylabel("s̈ [m/s²]"); ax[2].legend(loc="upper right")
        if rows == 4:
            sddd = np.r_[np.diff(st[:, 2]) / T, 0.0]
            ax[3].plot(t, sddd, label="s⃛"); ax[3].plot(t, np.clip(b[:, 5], -3000, 3000), "--", label="U+")
            ax[3].plot(t, np.clip(b[:, 4], -3000, 3000), ":", label="U-"); ax[3].set_ylabel("s⃛ [m/s³]"); ax[3].legend(loc="upper right")
        ax[-1].set_xlabel("t [s]")
        fig.suptitle(f"{LABEL[mode]} outputs and equivalent bounds (cf. seed Fig. {3.2 if mode == 'accel' else 3.3})")
        fig.tight_layout(); fig.savefig(out / fig_name, dpi=110); plt.close(fig)

    fig, ax = plt.subplots(3, 2, figsize=(11, 8), sharex="col")
    jl = limits.joint
    for col, j in enumerate((3, 5)):
        for mode, style in (("accel", "-"), ("jerk", "-")):
            r = results[mode]
            T = r["period"]
            q = r["q"]
            for row, (x, lim) in enumerate(((np.diff(q, axis=0) / T, 0), (np.diff(q, 2, axis=0) / T**2, 2),
                                             (np.diff(q, 3, axis=0) / T**3, 4))):
                ax[row, col].plot(np.arange(len(x)) * T, x[:, j], style, label=LABEL[mode], lw=0.9)
                ax[row, col].axhline(jl[lim + 1, j], color="k", ls="--", lw=0.7)
                ax[row, col].axhline(jl[lim, j], color="k", ls="--", lw=0.7)
        ax[0, col].set_title(f"joint {j + 1}")
        ax[0, col].set_ylabel("q̇ [rad/s]"); ax[1, col].set_ylabel("q̈ [rad/s²]"); ax[2, col].set_ylabel("q⃛ [rad/s³]")
        ax[2, col].set_xlabel("t [s]")
    ax[0, 0].legend()
    fig.suptitle("Joint references (finite differences of the published q_ref) vs limits (cf. seed Fig. 3.4)")
    fig.tight_layout(); fig.savefig(out / "fig3_4_joint_refs.png", dpi=110); plt.close(fig)

    if "tracking" in results:
        fig, ax = plt.subplots(figsize=(8, 3))
        for mode in ("accel", "jerk"):
            err = results["tracking"][mode]["err"]
            x = results[mode]["p"][1:, 0]
            ax.plot(x, err[:, 2] * 1e3, label=LABEL[mode], lw=0.9)
        ax.set_xlabel("x [m]"); ax.set_ylabel("e_z [mm]"); ax.invert_xaxis(); ax.legend()
        ax.set_title("MuJoCo closed loop: tracking error along z vs position on the line (cf. Fig. 3.5)")
        fig.tight_layout(); fig.savefig(out / "fig3_5_tracking.png", dpi=110); plt.close(fig)


def scan_figure(out, scan, p_sing):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    speeds = sorted({float(k.split("@")[1]) for k in scan}, reverse=True)
    fig, axs = plt.subplots(1, len(speeds), figsize=(4 * len(speeds), 4), squeeze=False)
    for ax, v in zip(axs[0], speeds):
        for mode, mk in (("none", "o"), ("jerk", "s"), ("accel", "^")):
            pts = []
            for m in SLOPES:
                d = scan.get(f"{mode}|{m}@{v}")
                if d is None:
                    continue
                nrm = np.array([-1.0, 1e-300]) if math.isinf(m) else np.array([-m, 1.0]) / math.hypot(1, m)
                pts.append(d * 1e3 * nrm)
            if pts:
                pts = np.array(pts)
                ax.plot(pts[:, 0], pts[:, 1], mk, label=LABEL[mode])
        ax.plot(0, 0, "k+", ms=12)
        ax.set_title(f"{v} m/s"); ax.set_xlabel("x - x_sing [mm]"); ax.set_ylabel("z - z_sing [mm]")
        ax.set_aspect("equal", adjustable="datalim"); ax.grid(True, lw=0.3)
    axs[0][0].legend()
    fig.suptitle("Closest feasible parallel line per slope (cf. seed Fig. 3.8)")
    fig.tight_layout(); fig.savefig(out / "fig3_8_scan.png", dpi=110); plt.close(fig)


# ----------------------------------------------------------------------------- main
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=str(ROOT / "runs" / "comau"))
    ap.add_argument("--no-scan", action="store_true")
    ap.add_argument("--quick", action="store_true", help="scan only 0.4 m/s and slopes 0, 1, inf")
    ap.add_argument("--docs", type=FsPath, nargs="?", const=ROOT / "docs" / "comau.md",
                    help="also write the tables into this page (default docs/comau.md)")
    args = ap.parse_args(argv)
    out = FsPath(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    kin, p_sing, q_sing, q_seed = setup()
    path = seed_line(p_sing)
    limits = ScalingLimits.table_3_2()
    chk = check_path(kin, path, q_seed)
    print(f"model singular point: {np.round(p_sing, 6).tolist()}; line z = {p_sing[2] + SEED_DISTANCE:.6f} m; "
          f"min |q5| on the line {chk.min_abs_q5:.4f} rad")
    results, summary = {}, {"singular_point": p_sing.tolist(), "line_z": float(p_sing[2] + SEED_DISTANCE),
                            "margin": MARGIN}
    for mode in METHODS:
        res = run(kin, path, mode, chk, limits)
        rep = check_references(kin, path, res, limits, check_jerk=(mode != "accel"))
        results[mode] = res
        summary[mode] = {"check": rep, "duration_s": len(res["q"]) * PERIOD, "chattering": chattering(res)}
        print(f"{LABEL[mode]:7s}: {len(res['q'])} samples ({len(res['q']) * PERIOD:.3f} s), reached={rep['reached']}, "
              f"violations={rep['violations_total']}, path error {rep['path_error_max']:.2e} m")
        for key in ("joint_velocity", "joint_acceleration", "joint_jerk", "cartesian_velocity",
                    "cartesian_acceleration", "cartesian_jerk"):
            if key in rep:
                print(f"    {key:24s} violations {rep[key]['violations']:5d}  max ratio {rep[key]['max_ratio']:.4f} "
                      f"(axis {rep[key]['worst_axis']})")
    # ablation: what the singularity downscaling (3.48-3.49), the prediction and the margin buy
    abl = []
    for psi in (True, False):
        for predict in (True, False):
            for margin in (1.0, MARGIN):
                for mode in ("accel", "jerk"):
                    r = run(kin, path, mode, chk, limits, margin=margin, predict=predict,
                            singularity=None if psi else {})
                    rep = check_references(kin, path, r, limits, check_jerk=(mode == "jerk"))
                    worst = max((v["max_ratio"] for v in rep.values() if isinstance(v, dict)), default=0.0)
                    abl.append({"psi": psi, "predict": predict, "margin": margin, "mode": mode,
                                "violations": rep["violations_total"], "worst_ratio": worst,
                                "duration_s": len(r["q"]) * PERIOD})
    summary["ablation"] = abl
    for a in abl:
        print(f"ablation psi={a['psi']!s:5s} predict={a['predict']!s:5s} margin={a['margin']:.2f} {LABEL[a['mode']]}: "
              f"violations {a['violations']:4d}, worst ratio {a['worst_ratio']:.3f}, {a['duration_s']:.3f} s")
    results["tracking"] = {}
    for mode in ("accel", "jerk"):
        err, _ = closed_loop(kin, results[mode])
        results["tracking"][mode] = {"err": err}
        summary.setdefault("tracking", {})[mode] = tracking_table(err, PERIOD)
    for mode in ("accel", "jerk"):
        print(f"tracking {LABEL[mode]}: " + ", ".join(f"{k}={v:.3e}" for k, v in summary["tracking"][mode].items()))
    for mode in ("accel", "jerk"):
        print(f"chattering {LABEL[mode]}: " + ", ".join(f"{k}={v:.4g}" for k, v in summary[mode]["chattering"].items()))
    figures(out, results, limits)
    if not args.no_scan:
        slopes = (0.0, 1.0, math.inf) if args.quick else SLOPES
        speeds = (0.4,) if args.quick else SPEEDS
        scan = {}
        ts = time.perf_counter()
        cache = {}
        for v in speeds:
            for m in slopes:
                for mode in METHODS:
                    d = scan_direction(kin, p_sing, q_seed, mode, m, v, cache=cache)
                    scan[f"{mode}|{m}@{v}"] = d
                print(f"scan v={v} m={m}: " + ", ".join(f"{LABEL[x]} {scan[f'{x}|{m}@{v}'] * 1e3 if scan[f'{x}|{m}@{v}'] else float('nan'):.0f} mm" for x in METHODS), flush=True)
        summary["scan"] = scan
        summary["scan_runtime_s"] = time.perf_counter() - ts
        scan_figure(out, scan, p_sing)
    summary["runtime_s"] = time.perf_counter() - t0
    (out / "results.json").write_text(json.dumps(summary, indent=1, default=float))
    (out / "results.md").write_text(markdown(summary))
    if args.docs:
        from benchmarks.docs_block import replace_block

        for name, body in docs_tables(summary, full_scan=not args.quick).items():
            replace_block(args.docs, name, body)
        print(f"tables written into {args.docs}")
    print(f"wrote {out} in {summary['runtime_s']:.1f} s")
    return 0


_CHECK_ROWS = (("joint_velocity", "joint velocity"), ("joint_acceleration", "joint acceleration"),
               ("joint_jerk", "joint jerk"), ("cartesian_velocity", "Cartesian velocity"),
               ("cartesian_acceleration", "Cartesian acceleration"), ("cartesian_jerk", "Cartesian jerk"))
_AXIS = {"joint": "joint", "cartesian": "axis"}


def docs_tables(summary, full_scan: bool = True) -> dict[str, str]:
    """The generated blocks of docs/comau.md by name (docs_block.replace_block)."""
    out = {}
    L = ["| | no TSS (nominal law) | AC-TSS | JC-TSS |", "|---|---|---|---|"]
    for key, label in _CHECK_ROWS:
        row = [label]
        for mode in METHODS:
            rep = summary[mode]["check"]
            if key not in rep:
                row.append("not bounded")
                continue
            c = rep[key]
            where = f"{_AXIS[key.split('_')[0]]} {c['worst_axis']}"
            row.append(f"**{c['violations']}** (max **{c['max_ratio']:.3f}**, {where})" if c["violations"]
                       else f"0 ({c['max_ratio']:.3f}, {where})")
        L.append("| " + " | ".join(row) + " |")
    L.append("| reference path error max | " + " | ".join(f"{summary[m]['check']['path_error_max']:.1e} m"
                                                        for m in METHODS) + " |")
    L.append("| duration / reached s_f | " + " | ".join(
        f"{summary[m]['duration_s']:.3f} s / {'yes' if summary[m]['check']['reached'] else 'no'}" for m in METHODS) + " |")
    out["comau_line"] = "\n".join(L)
    on = {True: "on", False: "off"}
    L = ["| eq. 3.49 | prediction to k+1 | margin | AC-TSS | JC-TSS |", "|---|---|---|---|---|"]
    ab = summary["ablation"]
    for i in range(0, len(ab), 2):
        a, j = ab[i], ab[i + 1]
        L.append(f"| {on[a['psi']]} | {on[a['predict']]} | {a['margin']:.2f} | {a['violations']} / {a['worst_ratio']:.3f} "
                 f"| {j['violations']} / {j['worst_ratio']:.3f} |")
    out["comau_ablation"] = "\n".join(L)
    tr = summary["tracking"]
    rows = (("e_z_max", "e_z,max [m]"), ("E|e_z|", "E[abs e_z] [m]"), ("var(e_z)", "var(e_z) [m²]"),
            ("e_z_rms", "e_z,rms [m]"), ("sum|e_z|", "Σ abs e_z over samples [m] (the seed's ∫_T)"),
            ("int|e_z|dt", "∫ abs e_z dt [m s]"), ("e_x_max", "e_x,max (along the motion) [m]"))
    L = ["| | AC-TSS | JC-TSS |", "|---|---|---|"]
    L += [f"| {label} | {tr['accel'][k]:.3g} | {tr['jerk'][k]:.3g} |" for k, label in rows]
    out["comau_tracking"] = "\n".join(L)
    ch = {m: summary[m]["chattering"] for m in ("accel", "jerk")}
    L = ["| | AC-TSS | JC-TSS |", "|---|---|---|",
         f"| max abs longitudinal jerk Δs̈/T [m/s³] | {ch['accel']['max_abs_sddd']:.0f} | "
         f"{ch['jerk']['max_abs_sddd']:.0f} (bound 0.97·400) |",
         f"| total variation of s̈ [m/s²] | {ch['accel']['total_variation_sdd']:.1f} | "
         f"{ch['jerk']['total_variation_sdd']:.1f} |",
         f"| s̈ reversals (sign changes of Δs̈ above 1e-6) | {ch['accel']['sdd_reversals']:.0f} | "
         f"{ch['jerk']['sdd_reversals']:.0f} |"]
    for j in (4, 6):
        L.append(f"| joint {j} jerk rms / max [rad/s³] | {ch['accel'][f'joint{j}_jerk_rms']:.0f} / "
                 f"{ch['accel'][f'joint{j}_jerk_max']:.0f} | {ch['jerk'][f'joint{j}_jerk_rms']:.0f} / "
                 f"{ch['jerk'][f'joint{j}_jerk_max']:.0f} |")
    out["comau_chattering"] = "\n".join(L)
    if "scan" in summary and full_scan:
        heads = {0.0: "m=0", 0.5: "½", -0.5: "−½", 1.0: "1", -1.0: "−1", 2.0: "2", -2.0: "−2", 4.0: "4",
                 -4.0: "−4", math.inf: "∞"}
        L = ["| v [m/s] | method | " + " | ".join(heads.get(m, f"{m:g}") for m in SLOPES) + " |",
             "|---|---|" + "---|" * len(SLOPES)]
        for v in SPEEDS:
            for mode in METHODS:
                vals = []
                for m in SLOPES:
                    d = summary["scan"].get(f"{mode}|{m}@{v}")
                    vals.append("none" if d is None else f"{d * 1e3:.0f}")
                L.append(f"| {v} | {LABEL[mode]} | " + " | ".join(vals) + " |")
        out["comau_scan"] = "\n".join(L)
    return out


def markdown(summary) -> str:
    L = ["## Seed §3.4 line on the model", "",
         "| | no TSS | AC-TSS | JC-TSS |", "|---|---|---|---|"]
    for key in ("joint_velocity", "joint_acceleration", "joint_jerk", "cartesian_velocity",
                "cartesian_acceleration", "cartesian_jerk"):
        row = [key.replace("_", " ")]
        for mode in METHODS:
            rep = summary[mode]["check"]
            row.append(f"{rep[key]['violations']} (max {rep[key]['max_ratio']:.3f}, axis {rep[key]['worst_axis']})"
                       if key in rep else "not bounded")
        L.append("| " + " | ".join(row) + " |")
    L.append("| path error max [m] | " + " | ".join(f"{summary[m]['check']['path_error_max']:.1e}" for m in METHODS) + " |")
    L.append("| duration [s] | " + " | ".join(f"{summary[m]['duration_s']:.3f}" for m in METHODS) + " |")
    L.append("| reached s_f | " + " | ".join(str(summary[m]['check']['reached']) for m in METHODS) + " |")
    L += ["", "Cells: violating samples (max value/limit ratio, worst axis).", "",
          "## Tracking errors, MuJoCo closed loop (cf. Table 3.3)", "", "| | AC-TSS | JC-TSS |", "|---|---|---|"]
    for k in summary["tracking"]["accel"]:
        L.append(f"| {k} | {summary['tracking']['accel'][k]:.3e} | {summary['tracking']['jerk'][k]:.3e} |")
    L += ["", "## Jerk chattering", "", "| | AC-TSS | JC-TSS |", "|---|---|---|"]
    for k in summary["accel"]["chattering"]:
        L.append(f"| {k} | {summary['accel']['chattering'][k]:.4g} | {summary['jerk']['chattering'][k]:.4g} |")
    if "ablation" in summary:
        L += ["", "## Ablation on the §3.4 line (violating samples / worst value-to-limit ratio)", "",
              "| eq. 3.49 downscaling | prediction to k+1 | margin | AC-TSS | JC-TSS |", "|---|---|---|---|---|"]
        ab = summary["ablation"]
        for i in range(0, len(ab), 2):
            a, j = ab[i], ab[i + 1]
            L.append(f"| {a['psi']} | {a['predict']} | {a['margin']:.2f} | {a['violations']} / {a['worst_ratio']:.3f} "
                     f"| {j['violations']} / {j['worst_ratio']:.3f} |")
    if "scan" in summary:
        L += ["", "## Scan: distance of the last feasible line [mm] (cf. Fig. 3.8)", "",
              "| v [m/s] | slope m | no TSS | AC-TSS | JC-TSS |", "|---|---|---|---|---|"]
        present = {k.split("|")[1] for k in summary["scan"]}
        keys = [f"{m}@{v}" for v in SPEEDS for m in SLOPES if f"{m}@{v}" in present]
        for k in keys:
            m, v = k.split("@")
            vals = []
            for mode in METHODS:
                d = summary["scan"].get(f"{mode}|{k}")
                vals.append("none feasible" if d is None else f"{d * 1e3:.0f}")
            L.append(f"| {v} | {m} | " + " | ".join(vals) + " |")
        L.append(f"\nscan runtime {summary['scan_runtime_s']:.0f} s")
    return "\n".join(L) + "\n"


if __name__ == "__main__":
    sys.exit(main())
