"""Seed §2.5 on the simulated Quanser 2R: Paths 1-3, closed loop, >= 20 periods each.

For every path: the full TSS, the ablations of the seed (local scaling off, global scaling off,
both off) and the +-30 % alpha-hat/beta-hat perturbation. Prints and writes a markdown table
(runs/quanser/results.md, results.json) and figures like Figs. 2.7-2.9 (runs/quanser/*.png).

    python benchmarks/quanser_experiments.py [--periods 22] [--out runs/quanser] [--docs [PAGE]]
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from planners.tss.joint_block import (  # noqa: E402
    B_RM, B_RP, B_RTM, B_RTP, B_SM, B_SP, B_UM, B_UP,
)
from rtcore.quanser_loop import PATH_SETTINGS, QuanserLoop, load_config, summarize  # noqa: E402

T = 1e-3
VARIANTS = {
    "full": {},
    "local off": {"local_scaling": False},
    "global off": {"global_scaling": False, "psi0": 1.0},
    "both off": {"local_scaling": False, "global_scaling": False, "psi0": 1.0},
}

# Path 3 also with the settings of Paths 1-2 (the previous results' setup), for comparison.
EXTRA = {"path3": {"full, 2 s cycle (Paths 1-2 settings)": {"__no_path_settings__": True}}}

# The seed's set-up (§2.5): U-bar 500 and, on every path, the 2 s cycle of Paths 1-2.
SEED_SETUP = {"__no_path_settings__": True, "thresholds": {"U_bar": 500.0}}


def algorithm_2(variant: str, tss: dict, cfg: dict) -> dict:
    """Params selecting Algorithm 2. The seed gives no PI gains; its error is a product of two
    margins, so the printed variant runs the project's gains divided by S-bar U-bar (the same
    psi step for margins of one threshold each)."""
    if variant == "project":
        return {}
    base = cfg["pipeline"][0]["params"]
    th = {**base.get("thresholds", {}), **tss.get("thresholds", {})}
    pi = {**base.get("pi", {}), **tss.get("pi", {})}
    scale = th["S_bar"] * th["U_bar"]
    return {"algorithm_2": "seed", "pi": {"kp": pi["kp"] / scale, "ki": pi["ki"] / scale}}


def run(path: str, periods: int, tss: dict | None = None, plant: dict | None = None):
    tss = dict(tss or {})
    if not tss.pop("__no_path_settings__", False):
        tss = {**PATH_SETTINGS.get(path, {}), **tss}
    loop = QuanserLoop(tss_params={"path": path, **tss}, plant_params=plant)
    t0 = time.perf_counter()
    rec = loop.run_periods(periods)
    wall = time.perf_counter() - t0
    s = summarize(loop, rec, skip_periods=1)
    steps = int(round(loop.cycle_period / T))
    u = rec["tss_u"][:, 1]
    s["u_per_period_last5"] = float(u[-1] - u[-1 - 5 * steps]) / 5.0
    return loop, rec, s, wall


def row(path, variant, s):
    kin = (s["fd_velocity"][0], s["fd_acceleration"][0], s["fd_jerk"][0])
    return {
        "path": path, "variant": variant,
        "fd_v/a/j_over": kin,
        "fd_worst": (round(s["fd_velocity"][1], 4), round(s["fd_acceleration"][1], 4),
                     round(s["fd_jerk"][1], 4)),
        "v_over": s["voltage"][0], "v_worst": round(s["voltage"][1], 4),
        "vrate_over": s["voltage_rate"][0], "vrate_over_1pct": s["voltage_rate_over_1pct"][0],
        "vrate_worst": round(s["voltage_rate"][1], 4),
        "psi_final": round(s["psi_final"], 3), "psi_last5_range": round(s["psi_last5_range"], 4),
        "jerk_sign_changes_per_period": round(s["jerk_sign_changes_per_period"], 1),
        "jerk_swings_per_period": round(s["jerk_swings_per_period"], 1),
        "cut_toggles_per_period": round(s["local_cut_toggles_per_period"], 1),
        "lag_end_max": round(max(abs(x) for x in s["lag_end_of_period"]), 6),
        "move_time_last": round(float(np.nanmean(s["move_times"][-3:])), 3),
        "ee_rms_mm": round(1e3 * s["ee_rms"], 3), "ee_max_mm": round(1e3 * s["ee_max"], 3),
        "infeasible": s["infeasible_samples"], "local_cuts": s["local_cuts"],
        "u_per_period_last5": round(s["u_per_period_last5"], 3),
    }


def figures(path, loop, rec, out: Path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = int(round(loop.cycle_period / T))
    n = len(rec["t"])
    sl = slice(max(0, n - 2 * steps), n)  # the last two periods
    t = rec["t"][sl]
    u = rec["tss_u"][sl]
    b = rec["tss_bounds"][sl]
    lim = loop.tss.nominal_limits
    fig, ax = plt.subplots(4, 1, figsize=(10, 11), sharex=True)
    ax[0].plot(t, u[:, 0], "--", label="u_d")
    ax[0].plot(t, u[:, 1], label="u")
    ax[0].set_ylabel("u")
    ax[0].legend(loc="upper left")
    ax[1].plot(t, u[:, 2], label="udot")
    ax[1].plot(t, b[:, B_RTP], "--", lw=0.8, label="R~+ (psi, local)")
    ax[1].plot(t, b[:, B_RTM], "--", lw=0.8, label="R~-")
    ax[1].plot(t, b[:, B_RP], ":", lw=0.8, label="R+")
    ax[1].plot(t, b[:, B_RM], ":", lw=0.8, label="R-")
    ax[1].set_ylim(-1.5, 3.5)
    ax[1].legend(loc="upper right", fontsize=7)
    ax[1].set_ylabel("udot [1/s]")
    ax[2].plot(t, u[:, 3], label="uddot")
    ax[2].plot(t, np.clip(b[:, B_SP], -200, 200), ":", label="S+")
    ax[2].plot(t, np.clip(b[:, B_SM], -200, 200), ":", label="S-")
    ax[2].set_ylim(-80, 80)
    ax[2].legend(loc="upper right", fontsize=7)
    ax[2].set_ylabel("uddot [1/s^2]")
    ax[3].plot(t, u[:, 4], lw=0.6, label="udddot")
    ax[3].plot(t, np.clip(b[:, B_UP], -3000, 3000), ":", label="U+")
    ax[3].plot(t, np.clip(b[:, B_UM], -3000, 3000), ":", label="U-")
    ax[3].set_ylim(-2000, 2000)
    ax[3].legend(loc="upper right", fontsize=7)
    ax[3].set_ylabel("udddot [1/s^3]")
    ax[3].set_xlabel("t [s]")
    fig.suptitle(f"{path}: TSS longitudinal signals and bounds (cf. seed Figs. 2.7, 2.9), "
                 f"psi = {rec['tss_psi'][-1, 0]:.2f}")
    fig.tight_layout()
    fig.savefig(out / f"{path}_longitudinal.png", dpi=90)
    plt.close(fig)

    q = rec["q_ref"]
    fd_v = np.diff(q, 1, axis=0) / T
    fd_a = np.diff(q, 2, axis=0) / T**2
    fd_j = np.diff(q, 3, axis=0) / T**3
    v = rec["v_cmd"]
    vd = np.diff(v, axis=0) / T
    tt = rec["t"]
    fig, ax = plt.subplots(5, 1, figsize=(10, 12), sharex=True)
    for a_, y, lo, hi, lab in ((ax[0], fd_v, lim.qd_min, lim.qd_max, "joint vel [rad/s]"),
                               (ax[1], fd_a, lim.qdd_min, lim.qdd_max, "joint acc [rad/s^2]"),
                               (ax[2], fd_j, lim.qddd_min, lim.qddd_max, "joint jerk [rad/s^3]"),
                               (ax[3], v, lim.v_min, lim.v_max, "v_cmd [V]"),
                               (ax[4], vd, lim.vd_min, lim.vd_max, "dv_cmd/dt [V/s]")):
        m = len(y)
        s0 = max(0, m - 2 * steps)
        a_.plot(tt[s0:s0 + (m - s0)], y[s0:], lw=0.7)
        a_.axhline(hi[0], color="r", ls="--", lw=0.8)
        a_.axhline(lo[0], color="r", ls="--", lw=0.8)
        a_.set_ylabel(lab)
    ax[4].set_xlabel("t [s]")
    fig.suptitle(f"{path}: references (finite differences of q_ref) and motor voltages "
                 "vs limits (cf. seed Fig. 2.8)")
    fig.tight_layout()
    fig.savefig(out / f"{path}_joints.png", dpi=90)
    plt.close(fig)


def psi_figure(psi_hist: dict, out: Path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 3.5))
    for path, hist in psi_hist.items():
        ax.plot(np.arange(1, len(hist) + 1), hist, "o-", ms=3, label=path)
    ax.set_xlabel("period")
    ax.set_ylabel("psi")
    ax.set_ylim(0, 1.05)
    ax.legend()
    ax.set_title("global scaling factor psi (eq. 2.36) per period")
    fig.tight_layout()
    fig.savefig(out / "psi.png", dpi=90)
    plt.close(fig)


def markdown(rows):
    cols = ["path", "setup", "alg2", "variant", "fd_v/a/j_over", "fd_worst", "v_over", "v_worst", "vrate_over",
            "vrate_over_1pct", "vrate_worst", "psi_final", "psi_last5_range",
            "jerk_sign_changes_per_period", "jerk_swings_per_period", "cut_toggles_per_period", "lag_end_max", "move_time_last",
            "ee_rms_mm", "ee_max_mm", "infeasible", "local_cuts", "u_per_period_last5"]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in rows:
        lines.append("| " + " | ".join(str(r[c]) for c in cols) + " |")
    return "\n".join(lines)


def docs_tables(rows) -> str:
    """The tables of docs/quanser.md: every run, then Path 3's psi side by side."""
    def pct(x):
        return f"{100 * x:.2f} %"

    head = ("| path | set-up | Algorithm 2 | variant | samples over qd / qdd / qddd | voltage over "
            "| V-rate over (> 1 %) | worst V-rate excess | psi final (last-5 range) "
            "| worst delay at a period end | u per period (last 5) | EE RMS / peak [mm] "
            "| jerk swings / period | infeasible samples |")
    lines = [head, "|" + "---|" * 14]
    for r in rows:
        lines.append(
            f"| {r['path'][-1]} | {r['setup']} | {r['alg2']} | {r['variant']} | "
            f"{' / '.join(str(x) for x in r['fd_v/a/j_over'])} | {r['v_over']} | "
            f"{r['vrate_over']} ({r['vrate_over_1pct']}) | {pct(r['vrate_worst'])} | "
            f"{r['psi_final']} ({r['psi_last5_range']}) | {round(r['lag_end_max'], 2)} rev | "
            f"{r['u_per_period_last5']} rev | {r['ee_rms_mm']:.2f} / {r['ee_max_mm']:.2f} | "
            f"{r['jerk_swings_per_period']} | {r['infeasible']} |")
    side = ["| Path 3 set-up | Algorithm 2 | psi final (last-5 range) | worst delay at a period end "
            "| u per period (last 5) | V-rate over (> 1 %) | worst V-rate excess |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["path"] == "path3" and r["variant"] == "full":
            side.append(f"| {r['setup']} | {r['alg2']} | {r['psi_final']} ({r['psi_last5_range']}) | "
                        f"{round(r['lag_end_max'], 2)} rev | {r['u_per_period_last5']} rev | "
                        f"{r['vrate_over']} ({r['vrate_over_1pct']}) | {pct(r['vrate_worst'])} |")
    return "\n".join(lines) + "\n\nPath 3, side by side:\n\n" + "\n".join(side) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--periods", type=int, default=22)
    ap.add_argument("--paths", nargs="*", default=["path1", "path2", "path3"])
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "quanser")
    ap.add_argument("--docs", type=Path, nargs="?", const=ROOT / "docs" / "quanser.md",
                    help="also write the tables into this page (default docs/quanser.md)")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    cfg = load_config()
    a0 = cfg["plant"]["params"]["alpha_hat"]
    b0 = cfg["plant"]["params"]["beta_hat"]
    rows, psi_hist = [], {}

    def one(path, name, over, plant=None, setup="project", alg2="project"):
        loop, rec, s, wall = run(path, args.periods, over, plant)
        rows.append({**row(path, name, s), "setup": setup, "alg2": alg2})
        print(f"{path:6s} {setup:7s} {alg2:7s} {name:10s} wall {wall:5.1f}s  {rows[-1]}", flush=True)
        return loop, rec, s

    for path in args.paths:
        own = PATH_SETTINGS.get(path, {})
        for name, over in VARIANTS.items():
            loop, rec, s = one(path, name, over)
            if name == "full":
                figures(path, loop, rec, args.out)
                psi_hist[path] = s["psi_per_period"]
        one(path, "full", algorithm_2("seed", own, cfg), alg2="seed")
        for alg2 in ("project", "seed"):
            one(path, "full", {**SEED_SETUP, **algorithm_2(alg2, SEED_SETUP, cfg)}, setup="seed", alg2=alg2)
        for name, over in EXTRA.get(path, {}).items():
            one(path, name, over, setup="2 s cycle, U_bar 300")
        for f in (0.7, 1.3):
            plant = {"alpha_hat": a0 * f, "beta_hat": b0 * f}
            one(path, f"alpha,beta x{f}", plant, plant)
    psi_figure(psi_hist, args.out)
    if args.docs:
        from docs_block import replace_block

        replace_block(args.docs, "quanser_experiments", docs_tables(rows))
    md = markdown(rows)
    (args.out / "results.md").write_text(
        f"Quanser 2R, {args.periods} periods per run (T_c = "
        f"{cfg['pipeline'][0]['params']['time_law']['cycle_period']} s); counts are samples.\n\n"
        + md + "\n")
    (args.out / "results.json").write_text(json.dumps(rows, indent=1))
    print()
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
