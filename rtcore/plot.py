"""``rtcore plot RECORD``: PNG figures of a run record.

One figure per joint: published position, velocity, acceleration and the jerk from finite
differences of the published acceleration, against the joint's limits (no limit line for a
quantity the pipeline does not bound: the jerk under AC-TSS); the measured state drawn over the
reference, with the tracking error in its own panel; safe-stop samples shaded; events and
commands marked. A timing figure: histograms of wake-up lateness and compute time per cycle
against the deadline (the period), cycle 0 (the first after the warm-up) left out; an unpaced
simulation has only the compute histogram (no deadline, no lateness).

Read at a glance: legends stand right of the axes, event labels above the top axes in rows that
never overlap (``place_labels``), histograms span the bulk of the distribution with the cycles
beyond counted and marked at the edge (``histogram_range``), and each title says which window of
the run the record holds (the last ``record.keep_seconds`` of a long run). Records of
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


LABEL_ROWS = 6        # rows of event labels above the top axes (further events: counted in the title)
LABEL_ROW_PT = 9.0   # height of a row, points
LABEL_GAP_PX = 6.0   # least space between two labels of a row
LEGEND_RIGHT = 0.80  # the axes end here (figure fraction); legends stand right of them


def _mark_events(axes, events: list[dict], period: float) -> list:
    """Dotted lines of the events on every axes, their labels above the top one (placed later by
    ``place_labels``); returns the labels."""
    marks = [e for e in events if e.get("type") in EVENT_MARKS][:MAX_MARKS]
    seen = set()
    labels = []
    for ev in marks:
        color, label = EVENT_MARKS[ev["type"]]
        t = float(ev.get("k", 0)) * period
        for ax in axes:
            ax.axvline(t, color=color, lw=0.8, ls=":", alpha=0.9,
                       label=(label if (ax is axes[0] and label not in seen) else None))
        seen.add(label)
        text = label if ev["type"] != "command_accepted" else f"{ev.get('command', 'cmd')}"
        labels.append(axes[0].annotate(text, (t, 1.0), xycoords=("data", "axes fraction"), xytext=(0, 2),
                                       textcoords="offset points", fontsize=7, va="bottom", ha="center",
                                       color=color, annotation_clip=False))
    return labels


def place_labels(fig, labels: list) -> tuple[int, int]:
    """Stack the labels in rows above the axes so that none overlaps or touches another (greedy,
    in time order; the horizontal layout must be final). Labels that find no room in LABEL_ROWS
    rows are removed; returns (rows used, labels removed)."""
    if not labels:
        return 0, 0
    renderer = fig.canvas.get_renderer()
    placed: list[list] = [[] for _ in range(LABEL_ROWS)]
    used = removed = 0
    for lab in sorted(labels, key=lambda a: a.xy[0]):
        for row in range(LABEL_ROWS):
            lab.set_position((0, 2 + row * LABEL_ROW_PT))
            box = lab.get_window_extent(renderer).padded(LABEL_GAP_PX / 2)
            if not any(box.overlaps(b) for b in placed[row]):
                placed[row].append(box)
                used = max(used, row + 1)
                break
        else:
            lab.remove()
            removed += 1
    return used, removed


def legend_outside(ax, **kw) -> None:
    """The legend right of the axes, where it covers no data."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize=7, **kw)


def run_window(rec: dict) -> str:
    """Which part of the run a record holds: all of it, or its last record.keep_seconds."""
    t = rec["t"]
    if not len(t):
        return "empty record"
    if t[0] > 0.0:
        return (f"t {t[0]:.3f}..{t[-1]:.3f} s: the last {t[-1] - t[0]:.1f} s of the run "
                f"(the record keeps record.keep_seconds)")
    return f"t 0..{t[-1]:.3f} s (the whole run)"


def _finish_layout(fig, labels, title: str) -> None:
    """Fixed horizontal margins (legends right), labels placed, top margin fitted to their rows;
    the title says how many event labels found no room."""
    w, h = fig.get_size_inches()
    fig.subplots_adjust(left=0.08, right=LEGEND_RIGHT, bottom=0.6 / h, hspace=0.25)
    rows, removed = place_labels(fig, labels)
    if removed:
        title += f"; {removed} event label{'s' if removed > 1 else ''} left out (no room)"
    lines = title.count("\n") + 1
    fig.suptitle(title, fontsize=10)
    top_in = 0.22 * lines + 0.15 + rows * LABEL_ROW_PT / 72.0
    fig.subplots_adjust(top=1.0 - top_in / h)


def plot_record(record: str | Path, out_dir: str | Path | None = None, keep: list | None = None) -> list[Path]:
    """PNG figures of a record (one per joint with its limits, the TSS, the TCP, the timing) in
    out_dir (default: the record's directory); returns their paths. ``keep``: a list that gets
    the figures, left open (tests measure their drawn layout)."""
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
        labels = _mark_events(list(axes), events, period)
        for ax in axes[:2]:
            legend_outside(ax)
        axes[-1].set_xlabel("sample time [s]")
        _finish_layout(fig, labels, f"{rec['meta']['robot']} {joint_title(name)}, {run_window(rec)}\n"
                                    "(shaded: safe stop; dotted: events)")
        if keep is not None:
            keep.append(fig)
        p = out / f"{joint_stem(i, name)}.png"
        fig.savefig(p, dpi=110)
        if keep is None:
            plt.close(fig)
        paths.append(p)
    if "tss_u" in rec and "tss_bounds" in rec:
        paths.extend(_plot_joint_tss(plt, rec, t, period, out, record))
    if "tcp_ref" in rec and len(names) == 6:
        p = _plot_tcp(plt, rec, t, out, _pipeline_specs(record))
        if p is not None:
            paths.append(p)
    if "compute_ns" in rec and len(rec["compute_ns"]) > 1:
        paths.append(_plot_timing(plt, rec, period, out, keep))
    return paths


def histogram_range(data: np.ndarray, deadline: float | None) -> tuple[float, int]:
    """Upper end of a histogram that shows the distribution: 1.5 x the 99.9th percentile, at most
    the maximum, and always past the deadline if there is one (a run that never came near it shows
    how far it stayed); returns it and how many values lie beyond it."""
    hi = min(1.5 * float(np.percentile(data, 99.9)), float(data.max()))
    if deadline is not None:
        hi = max(hi, 1.1 * deadline)
    return hi, int(np.sum(data > hi))


def _plot_timing(plt, rec, period: float, out: Path, keep: list | None = None) -> Path:
    """Histograms of the wake-up lateness and the compute time per cycle against the deadline;
    an unpaced simulation measured the compute time only."""
    deadline_us = period * 1e6
    lateness = rec["lateness_ns"][1:] / 1e3 if "lateness_ns" in rec else np.zeros(0)
    paced = bool(rec["meta"].get("paced", True)) and lateness.size and np.any(lateness > 0)
    panels = ([("lateness_ns", "wake-up lateness [µs]")] if paced else []) + [("compute_ns", "compute per cycle [µs]")]
    fig, axes = plt.subplots(1, len(panels), figsize=(6 * len(panels) + 2, 4.4), squeeze=False)
    axes = list(axes[0])
    first = rec["compute_ns"][0] / 1e3
    for ax, (key, label) in zip(axes, panels):
        data = rec[key][1:] / 1e3  # cycle 0, the first after the warm-up, is reported apart
        deadline = deadline_us if paced else None
        hi, beyond = histogram_range(data, deadline)
        ax.hist(data[data <= hi], bins=100, range=(0.0, hi), log=True, color="tab:blue")
        p50, p99 = np.percentile(data, [50, 99])
        if deadline is not None and deadline <= hi:
            ax.axvline(deadline, color="tab:red", ls="--", lw=1.0, label=f"deadline (period {deadline_us:g} µs)")
        if beyond:
            ax.annotate(f"{beyond} beyond →\n(max {data.max():.0f} µs)", (1.0, 0.97), xycoords="axes fraction",
                        ha="right", va="top", fontsize=8, color="tab:red")
            ax.plot([hi], [1.0], marker=">", color="tab:red", ms=8, clip_on=False,
                    label=f"{beyond} cycles beyond {hi:.0f} µs")
        over = int(np.sum(data > deadline)) if deadline is not None else 0
        ax.set_title(f"p50 {p50:.1f} µs, p99 {p99:.1f} µs, max {data.max():.1f} µs"
                     + (f"; {over} beyond the deadline" if deadline is not None else ""), fontsize=9)
        ax.set_xlim(0.0, hi * 1.02)
        if ax.get_legend_handles_labels()[0]:  # below the axes: over the bars it would hide some
            ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2, borderaxespad=0.0)
        ax.set_xlabel(label)
    axes[0].set_ylabel("cycles")
    how = "paced" if paced else "unpaced simulation: no deadline, no lateness"
    fig.suptitle(f"{rec['meta']['robot']} timing ({how})\n{run_window(rec)}: cycles 1..{len(rec['compute_ns']) - 1} "
                 f"(cycle 0, the first after the warm-up, {first:.0f} µs, left out)", fontsize=9)
    fig.tight_layout()
    if keep is not None:
        keep.append(fig)
    p = out / "timing.png"
    fig.savefig(p, dpi=110)
    if keep is None:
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
            legend_outside(ax)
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
        legend_outside(ax)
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
            legend_outside(ax)
        axes[-1].set_xlabel("sample time [s]")
        fig.suptitle(f"{rec['meta']['robot']}: motor voltages and their rate (seed Fig. 2.9)")
        fig.tight_layout()
        p = out / "tss_voltages.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
    return paths
