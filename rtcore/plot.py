"""``rtcore plot RECORD``: PNG figures of a run record.

One figure per joint: published position, velocity, acceleration and the jerk from finite
differences of the published acceleration, against the joint's limits (no limit line for a
quantity the pipeline does not bound: the jerk under AC-TSS); the measured state drawn over the
reference, with the tracking error in its own panel; safe-stop samples shaded; events and
commands marked. A timing figure: histograms of wake-up lateness and compute time per cycle
against the deadline (the period), cycle 0 (the first after the warm-up) left out. Records of
the joint-space TSS add the seed's Figs. 2.7-2.9: the time-law (u_d vs u, and udot, uddot,
udddot against the bounds handed to the filter), and the commanded motor voltages and their rate
against the configured limits. Records with a TCP (Comau, operational-space TSS) add the TCP path
error and the tool orientation (forward kinematics of the published and measured joints).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from rtcore.contracts import registry
from rtcore.recording import load_record


def _shade(ax, t, mask, color="tab:red", alpha=0.12):
    if not mask.any():
        return
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    for a, b in zip(edges[::2], edges[1::2]):
        ax.axvspan(t[a], t[min(b, len(t) - 1)], color=color, alpha=alpha, lw=0)


# events marked on the joint figures: colour and short label
EVENT_MARKS = {"command_accepted": ("tab:green", "cmd"), "command_rejected": ("tab:red", "rejected"),
               "safe_stop": ("tab:red", "safe stop"), "resumed": ("tab:green", "resumed"),
               "driver_fault": ("black", "fault"), "tss_fault": ("black", "TSS fault"),
               "stopped": ("tab:gray", "at rest")}
MAX_MARKS = 40


def joint_stem(i: int, name: str) -> str:
    """File stem of joint i's figure: ``joint_0_theta1``, but ``joint_1`` for a joint named joint_1."""
    return name if name.lower().startswith("joint") else f"joint_{i}_{name}"


def joint_title(name: str) -> str:
    return name if name.lower().startswith("joint") else f"joint {name}"


def _pipeline_specs(record: Path) -> list[dict]:
    """The run config's pipeline entries (from summary.json's config path), or [] if unreadable."""
    import json

    import yaml

    run_dir = record if record.is_dir() else record.parent
    try:
        summary = json.loads((run_dir / "summary.json").read_text())
        raw = yaml.safe_load(Path(summary["config"]).read_text())
        return [b for b in raw.get("pipeline", []) if isinstance(b, dict)]
    except (OSError, KeyError, ValueError, TypeError, AttributeError):
        return []


def unbounded_quantities(specs: list[dict]) -> dict[str, str]:
    """Quantities a pipeline does not bound -> why (the AC-TSS bounds velocity and acceleration)."""
    out = {}
    for blk in specs:
        if registry.path_of(str(blk.get("type", "")), "block").endswith(":CartesianTSSBlock"):
            mode = str((blk.get("params") or {}).get("mode", "jerk"))
            if mode in ("accel", "ac"):
                out["jerk"] = "not bounded by AC-TSS"
            elif mode == "none":
                out["jerk"] = out["acceleration"] = out["velocity"] = "nominal time law: not bounded"
    return out


def _mark_events(axes, events: list[dict], period: float) -> None:
    marks = [e for e in events if e.get("type") in EVENT_MARKS][:MAX_MARKS]
    seen = set()
    for ev in marks:
        color, label = EVENT_MARKS[ev["type"]]
        t = float(ev.get("k", 0)) * period
        for ax in axes:
            ax.axvline(t, color=color, lw=0.8, ls=":", alpha=0.9,
                       label=(label if (ax is axes[0] and label not in seen) else None))
        seen.add(label)
        text = label if ev["type"] != "command_accepted" else f"{ev.get('command', 'cmd')}"
        axes[0].annotate(text, (t, 1.0), xycoords=("data", "axes fraction"), fontsize=7, rotation=90,
                         va="top", ha="right", color=color)


def plot_record(record: str | Path, out_dir: str | Path | None = None) -> list[Path]:
    """PNG figures of a record (one per joint with its limits, the TSS, the TCP, the timing) in
    out_dir (default: the record's directory); returns their paths."""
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
    from rtcore.mcap_record import measured_is_recorded

    measured = measured_is_recorded(rec)
    unbounded = unbounded_quantities(_pipeline_specs(record))
    events = rec["events"]
    for i, name in enumerate(names):
        q = rec["q_ref"][:, i]
        qd = rec["qd_ref"][:, i]
        qdd = rec["qdd_ref"][:, i]
        jerk = np.diff(qdd) / period
        rows = 5 if measured else 4
        fig, axes = plt.subplots(rows, 1, figsize=(10, 2.2 * rows + 0.6), sharex=True)
        series = [(q, "position [rad]", "limit_position", t, "position"),
                  (qd, "velocity [rad/s]", "limit_velocity", t, "velocity"),
                  (qdd, "acceleration [rad/s²]", "limit_acceleration", t, "acceleration"),
                  (jerk, "jerk (Δq̈/T) [rad/s³]", "limit_jerk", t[1:], "jerk")]
        for ax, (y, label, lim, tt, quantity) in zip(axes, series):
            ax.plot(tt, y, lw=1.4, color="tab:blue", label="reference (published)")
            if quantity in unbounded:
                label = f"{label}\n({unbounded[quantity]})"
            else:
                lo, hi = rec[lim][i]
                ax.axhline(lo, color="k", ls="--", lw=0.8)
                ax.axhline(hi, color="k", ls="--", lw=0.8, label="limits")
            ax.set_ylabel(label, fontsize=8)
            _shade(ax, t, stop)
            ax.grid(True, alpha=0.3)
        if measured:
            axes[0].plot(t, rec["q_meas"][:, i], lw=1.0, ls="--", color="tab:orange", label="measured")
            axes[1].plot(t, rec["qd_meas"][:, i], lw=1.0, ls="--", color="tab:orange", label="measured")
            err = rec["q_meas"][:, i] - q
            axes[4].plot(t, 1e3 * err, lw=1.0, color="tab:orange", label="measured − reference")
            axes[4].set_ylabel("tracking error [mrad]", fontsize=8)
            axes[4].grid(True, alpha=0.3)
            _shade(axes[4], t, stop)
        if "q_raw" in rec and stop.any():
            axes[0].plot(t, rec["q_raw"][:, i], lw=0.6, alpha=0.6, color="tab:purple", label="pipeline (raw)")
        _mark_events(list(axes), events, period)
        for ax in axes[:2]:
            ax.legend(loc="upper right", fontsize=7)
        axes[-1].set_xlabel("sample time [s]")
        fig.suptitle(f"{rec['meta']['robot']} {joint_title(name)} (shaded: safe stop; dotted: events)")
        fig.tight_layout()
        p = out / f"{joint_stem(i, name)}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
    if "tss_u" in rec and "tss_bounds" in rec:
        paths.extend(_plot_joint_tss(plt, rec, t, period, out, record))
    if "tcp_ref" in rec and len(names) == 6:
        p = _plot_tcp(plt, rec, t, out, _pipeline_specs(record))
        if p is not None:
            paths.append(p)
    if "compute_ns" in rec and len(rec["compute_ns"]) > 1:
        paths.append(_plot_timing(plt, rec, period, out))
    return paths


def _plot_timing(plt, rec, period: float, out: Path) -> Path:
    """Histograms of the wake-up lateness and the compute time per cycle against the deadline."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    deadline_us = period * 1e6
    first = rec["compute_ns"][0] / 1e3
    for ax, key, label in ((axes[0], "lateness_ns", "wake-up lateness [µs]"),
                           (axes[1], "compute_ns", "compute per cycle [µs]")):
        data = rec[key][1:] / 1e3  # cycle 0, the first after the warm-up, is reported apart
        if data.size and np.any(data > 0):
            ax.hist(data, bins=100, log=True, color="tab:blue")
            p50, p99 = np.percentile(data, [50, 99])
            ax.axvline(deadline_us, color="tab:red", ls="--", lw=1.0, label=f"deadline (period {deadline_us:g} µs)")
            over = int(np.sum(data > deadline_us))
            ax.set_title(f"p50 {p50:.1f} µs, p99 {p99:.1f} µs, max {data.max():.1f} µs; {over} beyond the deadline",
                         fontsize=9)
            ax.legend(fontsize=8)
        else:
            ax.set_title("not measured (simulation clock)", fontsize=9)
        ax.set_xlabel(label)
    axes[0].set_ylabel("cycles")
    fig.suptitle(f"{rec['meta']['robot']} timing: cycles 1..{len(rec['compute_ns']) - 1} "
                 f"(cycle 0, the first after the warm-up, computed in {first:.0f} µs, left out)", fontsize=10)
    fig.tight_layout()
    p = out / "timing.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p


def _plot_tcp(plt, rec, t, out: Path, specs: list[dict]) -> Path | None:
    """TCP path error and tool orientation of a 6-joint record (forward kinematics of q, with the
    URDF and tool frame of the run's Cartesian TSS block)."""
    try:
        from planners.kinematics.arm import DEFAULT_URDF, ArmKinematics

        prm = next((b.get("params") or {} for b in specs if str(b.get("type", "")).endswith(":CartesianTSSBlock")), {})
        kin = ArmKinematics(prm.get("urdf", DEFAULT_URDF), prm.get("tool_frame", "flange"))
    except Exception:  # noqa: BLE001 - no model for this robot: no figure
        return None
    step = max(1, len(t) // 4000)
    idx = np.arange(0, len(t), step)

    def fk_all(q):
        ps, rs = [], []
        for k in idx:
            p, r = kin.fk(np.ascontiguousarray(q[k]))
            ps.append(p)
            rs.append(r)
        return np.array(ps), np.array(rs)

    p_ref, r_ref = fk_all(rec["q_ref"])
    from rtcore.mcap_record import measured_is_recorded

    measured = measured_is_recorded(rec)
    fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    tt = t[idx]
    tcp_path = rec["tcp_ref"][idx]
    axes[0].plot(tt, 1e3 * np.linalg.norm(p_ref - tcp_path, axis=1), lw=1.0, color="tab:blue",
                 label="FK(q_ref) − planned TCP")
    r0 = r_ref[0]

    def angle(ra, rb):
        c = (np.einsum("kij,kij->k", ra, rb) - 1.0) / 2.0
        return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))

    axes[1].plot(tt, angle(np.broadcast_to(r0, r_ref.shape), r_ref), lw=1.0, color="tab:blue",
                 label="reference tool orientation vs its start")
    if measured:
        p_meas, r_meas = fk_all(rec["q_meas"])
        if "tcp_meas" in rec:
            p_meas = rec["tcp_meas"][idx]  # the plant's own measured TCP
        axes[0].plot(tt, 1e3 * np.linalg.norm(p_meas - tcp_path, axis=1), lw=1.0, ls="--", color="tab:orange",
                     label="measured TCP − planned TCP")
        axes[1].plot(tt, angle(np.broadcast_to(r0, r_meas.shape), r_meas), lw=1.0, ls="--", color="tab:orange",
                     label="measured tool orientation vs the reference's start")
        axes[2].plot(tt, angle(r_ref, r_meas), lw=1.0, color="tab:orange", label="measured vs reference")
    axes[0].set_ylabel("TCP path error [mm]")
    axes[1].set_ylabel("orientation [deg]")
    axes[2].set_ylabel("orientation error [deg]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("sample time [s]")
    fig.suptitle(f"{rec['meta']['robot']}: TCP path error and tool orientation")
    fig.tight_layout()
    p = out / "tcp.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p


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
        names = [str(x) for x in rec["joint_names"]]
        for j in range(v.shape[1]):
            axes[0].plot(t, v[:, j], lw=0.9, label=f"motor of {names[j]}")
            axes[1].plot(t[1:], vd[:, j], lw=0.7, label=f"motor of {names[j]}")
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
