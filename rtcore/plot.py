"""``rtcore plot RECORD``: PNG figures of a run record.

One figure per joint (published position, velocity, acceleration and the jerk from finite
differences of the published acceleration, against the joint's limits; safe-stop samples shaded;
the measured position overlaid) and one timing figure (histograms of wake-up lateness and compute
time per cycle).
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
