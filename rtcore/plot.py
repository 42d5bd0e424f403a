"""``rtcore plot RECORD``: PNG figures of a run record.

One figure per joint (published position, velocity, acceleration and the jerk from finite
differences of the published acceleration, against the joint's limits; safe-stop samples shaded;
the measured position overlaid) and one timing figure (histograms of wake-up lateness and compute
time per cycle). Records of the joint-space TSS add the seed's Figs. 2.7-2.9: the time-law
(u_d vs u, and udot, uddot, udddot against the bounds handed to the filter), and the commanded
motor voltages and their rate against the configured limits.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from rtcore.recording import load_record


def _shade(ax, t, mask, color="tab:red", alpha=0.12):
    if not mask.any():
        return
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    for a, b in zip(edges[::2], edges[1::2]):
        ax.axvspan(t[a], t[min(b, len(t) - 1)], color=color, alpha=alpha, lw=0)


def plot_record(record: str | Path, out_dir: str | Path | None = None) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rec = load_record(record)
    record = Path(record)
    out = Path(out_dir) if out_dir else (record if record.is_dir() else record.parent)
    out.mkdir(parents=True, exist_ok=True)
    t = rec["t"]
    period = float(rec["meta"]["period"])
    names = [str(x) for x in rec["joint_names"]]
    stop = (rec["flags"] & 1).astype(bool)
    paths: list[Path] = []
    for i, name in enumerate(names):
        q = rec["q_ref"][:, i]
        qd = rec["qd_ref"][:, i]
        qdd = rec["qdd_ref"][:, i]
        jerk = np.diff(qdd) / period
        fig, axes = plt.subplots(4, 1, figsize=(10, 9), sharex=True)
        series = [(q, "position [rad]", "limit_position", t), (qd, "velocity [rad/s]", "limit_velocity", t),
                  (qdd, "acceleration [rad/s²]", "limit_acceleration", t),
                  (jerk, "jerk (Δq̈/T) [rad/s³]", "limit_jerk", t[1:])]
        for ax, (y, label, lim, tt) in zip(axes, series):
            ax.plot(tt, y, lw=1.0, label="published")
            lo, hi = rec[lim][i]
            ax.axhline(lo, color="k", ls="--", lw=0.8)
            ax.axhline(hi, color="k", ls="--", lw=0.8, label="limits")
            ax.set_ylabel(label)
            _shade(ax, t, stop)
            ax.grid(True, alpha=0.3)
        if "q_meas" in rec:
            axes[0].plot(t, rec["q_meas"][:, i], lw=0.8, ls=":", label="measured")
        if "q_raw" in rec and stop.any():
            axes[0].plot(t, rec["q_raw"][:, i], lw=0.6, alpha=0.6, label="pipeline (raw)")
        axes[0].legend(loc="upper right", fontsize=8)
        axes[-1].set_xlabel("sample time [s]")
        fig.suptitle(f"{rec['meta']['robot']} joint {name} (shaded: safe stop)")
        fig.tight_layout()
        p = out / f"joint_{i}_{name}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
    if "tss_u" in rec and "tss_bounds" in rec:
        paths.extend(_plot_joint_tss(plt, rec, t, period, out, record))
    if "compute_ns" in rec and len(rec["compute_ns"]):
        fig, axes = plt.subplots(1, 2, figsize=(11, 4))
        for ax, key, label in ((axes[0], "lateness_ns", "wake-up lateness [µs]"),
                               (axes[1], "compute_ns", "compute per cycle [µs]")):
            data = rec[key] / 1e3
            if data.size and np.any(data > 0):
                ax.hist(data, bins=100, log=True)
                p50, p99 = np.percentile(data, [50, 99])
                ax.set_title(f"p50 {p50:.1f} µs, p99 {p99:.1f} µs, max {data.max():.1f} µs", fontsize=9)
            else:
                ax.set_title("not measured (simulation clock)", fontsize=9)
            ax.set_xlabel(label)
        axes[0].set_ylabel("cycles")
        fig.tight_layout()
        p = out / "timing.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
    return paths


def _tss_voltage_limits(record: Path) -> tuple[float | None, float | None]:
    """Voltage and voltage-rate limits of the TSS block of the run's config, if it is readable."""
    import json

    import yaml

    run_dir = record if record.is_dir() else record.parent
    try:
        summary = json.loads((run_dir / "summary.json").read_text())
        raw = yaml.safe_load(Path(summary["config"]).read_text())
        for blk in raw.get("pipeline", []):
            if str(blk.get("type", "")).endswith(":JointTSSBlock"):
                prm = blk.get("params", {})
                return float(prm.get("voltage_limit", 5.0)), float(prm.get("voltage_rate_limit", 35.0))
    except (OSError, KeyError, ValueError, TypeError, AttributeError):
        pass
    return None, None


def _plot_joint_tss(plt, rec, t, period, out: Path, record: Path) -> list[Path]:
    """Figs. 2.7-2.9 of the seed from a joint-TSS record."""
    from planners.tss.joint_block import B_RTM, B_RTP, B_SFM, B_SFP, B_UFM, B_UFP

    u = rec["tss_u"]
    bnd = rec["tss_bounds"]
    fig, axes = plt.subplots(4, 1, figsize=(10, 10), sharex=True)
    axes[0].plot(t, u[:, 0], lw=1.0, ls="--", label="u_d (nominal)")
    axes[0].plot(t, u[:, 1], lw=1.0, label="u (scaled)")
    axes[0].set_ylabel("u")
    for ax, col, lo, hi, label in ((axes[1], 2, B_RTM, B_RTP, "u̇ [1/s]"), (axes[2], 3, B_SFM, B_SFP, "ü [1/s²]"),
                                   (axes[3], 4, B_UFM, B_UFP, "u⃛ [1/s³]")):
        ax.plot(t, u[:, col], lw=1.0, label="filter output")
        ax.plot(t, bnd[:, lo], lw=0.7, color="k", ls="--", label="bounds")
        ax.plot(t, bnd[:, hi], lw=0.7, color="k", ls="--")
        ax.set_ylabel(label)
        hi_abs = np.nanmax(np.abs(u[:, col])) if len(u) else 1.0
        ax.set_ylim(-3.0 * hi_abs - 1e-9, 3.0 * hi_abs + 1e-9)
    if "tss_psi" in rec:
        ax2 = axes[1].twinx()
        ax2.plot(t, rec["tss_psi"][:, 0], color="tab:green", lw=0.8)
        ax2.set_ylabel("ψ", color="tab:green")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("sample time [s]")
    fig.suptitle(f"{rec['meta']['robot']}: trajectory scaling of the time-law (seed Figs. 2.7-2.8)")
    fig.tight_layout()
    paths = [out / "tss_time_law.png"]
    fig.savefig(paths[0], dpi=110)
    plt.close(fig)
    if "v_cmd" in rec:
        vmax, vdmax = _tss_voltage_limits(record)
        v = rec["v_cmd"]
        vd = np.diff(v, axis=0) / period
        fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
        for j in range(v.shape[1]):
            axes[0].plot(t, v[:, j], lw=0.9, label=f"joint {j + 1}")
            axes[1].plot(t[1:], vd[:, j], lw=0.7, label=f"joint {j + 1}")
        for ax, lim, label in ((axes[0], vmax, "commanded voltage [V]"), (axes[1], vdmax, "voltage rate [V/s]")):
            if lim is not None:
                ax.axhline(lim, color="k", ls="--", lw=0.8, label="limit")
                ax.axhline(-lim, color="k", ls="--", lw=0.8)
            ax.set_ylabel(label)
            ax.grid(True, alpha=0.3)
            ax.legend(loc="upper right", fontsize=8)
        axes[-1].set_xlabel("sample time [s]")
        fig.suptitle(f"{rec['meta']['robot']}: motor voltages and their rate (seed Fig. 2.9)")
        fig.tight_layout()
        p = out / "tss_voltages.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
    return paths
