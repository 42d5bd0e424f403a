"""The thesis's future work, built: figures for docs/future-work.md (written to runs/future/).

Section ``torque`` -- joint torque limits in the Cartesian TSS on the seed §3.4 line
(configs/comau_smartsix_tss.yaml, JC-TSS), all in one run:

1. cost per TSS cycle (p50/p99, µs) without and with the joint_torque constraint, the two
   planners stepped alternately in the same process;
2. the planned motion: traversal time and the torque at every sample by pinocchio's RNEA on
   central differences of the published q (independent of the constraint's own RNEA);
3. peer: TOPP-RA (offline time-optimal, no jerk limits) on the same joint path q(s) (IK on a
   grid of s) with the same joint velocity / acceleration, tool speed / acceleration and torque
   limits: TSS time / TOPP-RA time;
4. the MuJoCo plant with the drives' torque saturated at the same limits (ComauPlant
   ``torque_limit``): saturated physics steps and tracking error, without and with the constraint
   (planned at 99.5 % of the limits, and at 95 %: headroom for the servo's feedback).

Section ``hybrid`` -- the hybrid SAS + TSS (benchmarks/hybrid_experiments.py): the Fig. 4.7
scan for no TSS / TSS / SAS / hybrid, the line through the singular point itself, the cost per
cycle against the plain SAS (``--quick``: scan speeds 0.4 and 0.1 m/s only).

    python benchmarks/future_work.py [--section torque|hybrid|all] [--quick] [--out runs/future] [--docs [PAGE]]

With --docs the tables of docs/future-work.md of the sections run are written
(benchmarks/docs_block.py; the hybrid scan's only without --quick).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

CONFIG = ROOT / "configs" / "comau_smartsix_tss.yaml"
ARMATURE = [3.0, 3.0, 1.5, 0.3, 0.3, 0.1]            # the MuJoCo plant's rotor inertias
TORQUE_LIMIT = [60.0, 170.0, 1000.0, 12.0, 1000.0, 1000.0]   # N m: bind J1, J2, J4 on the line
MARGIN = 0.995
CON_TYPE = "planners.tss.constraints.joint_torque:joint_torque"


SERVO_HEADROOM = 0.95   # planner margin that leaves the plant's feedback 5 % of the peak torque


def _constraint(limit=TORQUE_LIMIT, margin=MARGIN):
    return {"type": CON_TYPE, "params": {"limit": list(limit), "armature": ARMATURE, "margin": margin}}


def _tss(cfg, constraints):
    from planners.tss.cartesian_block import CartesianTSSBlock

    params = {**cfg.pipeline[0].params, "constraints": constraints}
    return CartesianTSSBlock.from_config(params, cfg.target, cfg.period).tss


def _pin_model():
    import pinocchio as pin

    from planners.kinematics.arm import DEFAULT_URDF

    model = pin.buildModelFromUrdf(str(DEFAULT_URDF))
    model.armature[:] = ARMATURE
    return pin, model, model.createData()


def fd_torques(q, T):
    """pinocchio RNEA at the central differences of the published positions (samples 1..N-2)."""
    pin, model, data = _pin_model()
    qd = (q[2:] - q[:-2]) / (2 * T)
    qdd = (q[2:] - 2 * q[1:-1] + q[:-2]) / (T * T)
    return np.array([pin.rnea(model, data, a, b, c) for a, b, c in zip(q[1:-1], qd, qdd)])


def _step_to_end(tss, n_max=4000):
    """Step reference to the end of the line until rest; per-cycle ns and the published q."""
    tss.reset(0.0)
    L = tss.path.length
    Q, dt = [], []
    rest = 0
    for _ in range(n_max):
        t0 = time.perf_counter_ns()
        tss.step(L)
        dt.append(time.perf_counter_ns() - t0)
        Q.append(tss.q_ref.copy())
        st = tss.state[0]
        rest = rest + 1 if abs(st["s"] - L) < 1e-9 and abs(st["sd"]) < 1e-12 else 0
        if rest >= 5:
            break
    return np.array(Q), np.array(dt)


def cycle_cost(cfg, repeats=5):
    free, torque = _tss(cfg, []), _tss(cfg, [_constraint()])
    _step_to_end(free)
    _step_to_end(torque)        # compile both before timing
    times = {"free": [], "torque": []}
    runs = {}
    for _ in range(repeats):
        for name, tss in (("free", free), ("torque", torque)):
            q, dt = _step_to_end(tss)
            times[name].append(dt)
            runs[name] = q
    out = {}
    for name, chunks in times.items():
        d = np.concatenate(chunks) / 1e3
        out[name] = {"p50_us": float(np.percentile(d, 50)), "p99_us": float(np.percentile(d, 99)),
                     "cycles": int(d.size)}
    out["ratio_p50"] = out["torque"]["p50_us"] / out["free"]["p50_us"]
    out["ratio_p99"] = out["torque"]["p99_us"] / out["free"]["p99_us"]
    return out, runs


def planned_motion(runs, T):
    lim = np.asarray(TORQUE_LIMIT)
    res = {}
    for name, q in runs.items():
        moving = np.nonzero(np.any(np.abs(np.diff(q, axis=0)) > 0, axis=1))[0]
        tau = np.abs(fd_torques(q, T)) / lim
        res[name] = {"time_s": float((moving[-1] + 1 - moving[0]) * T),
                     "peak_tau_over_limit": np.round(np.max(tau, axis=0), 4).tolist(),
                     "samples_over_limit": int(np.sum(np.any(tau > 1.0, axis=1))),
                     "samples": int(tau.shape[0])}
    return res


def toppra_time(cfg, torque: bool, n_grid=1001):
    """TOPP-RA on q(s) of the line (7 coordinates: q and s itself, for the tool's speed and
    acceleration limits, which on a straight line with constant orientation are |s-dot|, |s-ddot|)."""
    import toppra as ta
    import toppra.algorithm as algo
    import toppra.constraint as tc

    tss = _tss(cfg, [])
    params = cfg.pipeline[0].params
    margin = float(params.get("margin", 1.0))
    L = tss.path.length
    ss = np.linspace(0.0, L, n_grid)
    q = tss.q_ref.copy()
    qs = []
    for s in ss:
        p, R, *_ = tss.path.evaluate(s)
        q = tss.kin.ik(p, R, q)
        qs.append(np.concatenate([q, [s]]))
    path = ta.SplineInterpolator(ss, np.array(qs))
    tgt = cfg.target
    vt = min(params["cartesian_limits"]["velocity"][0] * margin, params["longitudinal_limits"]["velocity"])
    at = min(params["cartesian_limits"]["acceleration"][0] * margin, params["longitudinal_limits"]["acceleration"])
    v = np.append(np.asarray(tgt.velocity_max) * margin, vt)
    a = np.append(np.asarray(tgt.acceleration_max) * margin, at)
    cons = [tc.JointVelocityConstraint(np.vstack([-v, v]).T),
            tc.JointAccelerationConstraint(np.vstack([-a, a]).T)]
    if torque:
        pin, model, data = _pin_model()

        def inv_dyn(q7, qd7, qdd7):
            return np.append(pin.rnea(model, data, q7[:6], qd7[:6], qdd7[:6]), 0.0)

        lim = np.append(np.asarray(TORQUE_LIMIT) * MARGIN, 1e9)
        cons.append(tc.JointTorqueConstraint(inv_dyn, np.vstack([-lim, lim]).T, np.zeros(7),
                                             discretization_scheme=tc.DiscretizationType.Interpolation))
    inst = algo.TOPPRA(cons, path, gridpoints=np.linspace(0.0, L, 501))
    traj = inst.compute_trajectory(0.0, 0.0)
    if traj is None:
        return float("nan")
    return float(traj.duration)


def plant_side_by_side(cfg, tmp: Path, seconds=2.2):
    from rtcore.runtime import Runtime

    res = {}
    cases = (("free", None), ("torque", [_constraint()]),
             ("torque_headroom", [_constraint(margin=SERVO_HEADROOM)]))
    for name, cons in cases:
        spec = cfg.pipeline[0]
        params = {**spec.params, "constraints": cons} if cons else dict(spec.params)
        plant = dataclasses.replace(cfg.plant, params={**cfg.plant.params, "torque_limit": TORQUE_LIMIT})
        c = dataclasses.replace(cfg, pipeline=[dataclasses.replace(spec, params=params)], plant=plant,
                                clock="sim")
        rt = Runtime(c, driver="none", duration=seconds, record_dir=str(tmp / name), record=True)
        out = rt.run()
        rec = np.load(out.record)
        planned = (rec["flags"].astype(int) & 1) == 0
        events = json.loads(bytes(rec["events_json"]).decode())
        faults = [e for e in events if e.get("type") == "tss_fault" or e.get("reason") == "limit violation"]
        if not planned.any() or faults:
            res[name] = {"failed": faults[:2] or "no planned sample recorded"}
            continue
        e_q = np.abs(rec["q_meas"][planned] - rec["q_ref"][planned])
        e_tcp = np.linalg.norm(rec["tcp_meas"][planned] - rec["tcp_ref"][planned], axis=1)
        res[name] = {"saturated_steps": rt.pipeline.plant.status()["saturated_steps"],
                     "max_joint_error_mrad": np.round(np.max(e_q, axis=0) * 1e3, 3).tolist(),
                     "max_tcp_error_mm": float(np.max(e_tcp) * 1e3),
                     "rms_tcp_error_mm": float(np.sqrt(np.mean(e_tcp ** 2)) * 1e3)}
    return res


def torque_section(out: Path) -> dict:
    from rtcore.config import load_config

    cfg = load_config(CONFIG)
    cost, runs = cycle_cost(cfg)
    motion = planned_motion(runs, cfg.period)
    topp = {"kinematic": toppra_time(cfg, torque=False), "torque": toppra_time(cfg, torque=True)}
    plant = plant_side_by_side(cfg, out / "plant")
    result = {"limits_Nm": TORQUE_LIMIT, "margin": MARGIN, "armature": ARMATURE,
              "cycle_cost": cost, "motion": motion, "toppra_time_s": topp,
              "tss_over_toppra": {"kinematic": motion["free"]["time_s"] / topp["kinematic"],
                                  "torque": motion["torque"]["time_s"] / topp["torque"]},
              "plant": plant}
    return result


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--section", default="torque", choices=["torque", "hybrid", "all"])
    ap.add_argument("--quick", action="store_true", help="hybrid: scan 0.4 and 0.1 m/s only")
    ap.add_argument("--out", default=str(ROOT / "runs" / "future"))
    ap.add_argument("--docs", type=Path, nargs="?", const=ROOT / "docs" / "future-work.md",
                    help="also write the tables into this page (default docs/future-work.md)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    tables = {}
    if args.section in ("torque", "all"):
        tables.update(torque_tables(torque_main(out)))
    if args.section in ("hybrid", "all"):
        from benchmarks.hybrid_experiments import hybrid_section

        result = hybrid_section(out, args.quick, log=lambda m: print(m, flush=True))
        (out / "hybrid.json").write_text(json.dumps(result, indent=2, default=float))
        print(f"written: {out / 'hybrid.json'}, {out / 'hybrid_singular_line.png'}")
        tables.update(hybrid_tables(result))
    if args.docs:
        from benchmarks.docs_block import replace_block

        for name, body in tables.items():
            replace_block(args.docs, name, body)
        print(f"tables written into {args.docs}")


def _cost_table(first: str, rows) -> str:
    """A p50/p99 table from (label, timings, ratio-to-the-first or None) rows of cycle_cost."""
    L = [f"| {first} | p50 | p99 |" if first else "| | p50 | p99 |", "|---|---|---|"]
    for label, t, ratio in rows:
        p50, p99 = f"{t['p50_us']:.1f} µs", f"{t['p99_us']:.1f} µs"
        if ratio is not None:
            p50, p99 = f"{p50} (× {ratio[0]:.2f})", f"{p99} (× {ratio[1]:.2f})"
        L.append(f"| {label} | {p50} | {p99} |")
    return "\n".join(L)


def _ratios(values) -> str:
    return ", ".join(f"{values[i]:.3g}" for i in (0, 1, 3))     # J1, J2, J4: the limited joints


def torque_tables(result) -> dict[str, str]:
    """The torque section's blocks of docs/future-work.md by name."""
    out = {}
    labels = {"free": "kinematic limits only", "torque": f"with `joint_torque` (margin {MARGIN})"}
    L = ["| run | traversal time | samples over a torque limit | peak \\|τ\\|/limit J1, J2, J4 |", "|---|---|---|---|"]
    for name, m in result["motion"].items():
        over = m["samples_over_limit"]
        L.append(f"| {labels.get(name, name)} | {m['time_s']:.3f} s | {f'**{over}**' if name != 'free' else over} "
                 f"of {m['samples']} | {_ratios(m['peak_tau_over_limit'])} |")
    out["future_torque_motion"] = "\n".join(L)
    t, r, mo = result["toppra_time_s"], result["tss_over_toppra"], result["motion"]
    out["future_torque_toppra"] = "\n".join([
        "| | TOPP-RA | TSS | TSS / TOPP-RA |", "|---|---|---|---|",
        f"| kinematic limits | {t['kinematic']:.3f} s | {mo['free']['time_s']:.3f} s | {r['kinematic']:.2f} |",
        f"| + torque limits | {t['torque']:.3f} s | {mo['torque']['time_s']:.3f} s | {r['torque']:.2f} |"])
    labels = {"free": "kinematic limits only", "torque": f"`joint_torque` at {MARGIN * 100:g} %",
              "torque_headroom": f"`joint_torque` at {SERVO_HEADROOM * 100:g} %"}
    L = ["| planner | saturated physics steps J1, J2, J4 | max joint error J1, J2, J4 (mrad) | TCP error max / rms (mm) |",
         "|---|---|---|---|"]
    for name, pl in result["plant"].items():
        if "failed" in pl:
            L.append(f"| {labels.get(name, name)} | failed: {pl['failed']} | | |")
            continue
        sat = pl["saturated_steps"]
        sat = ", ".join(str(sat[i]) for i in (0, 1, 3)) if isinstance(sat, (list, tuple)) else str(sat)
        L.append(f"| {labels.get(name, name)} | {sat} | {_ratios(pl['max_joint_error_mrad'])} | "
                 f"{pl['max_tcp_error_mm']:.3g} / {pl['rms_tcp_error_mm']:.3g} |")
    out["future_torque_plant"] = "\n".join(L)
    c = result["cycle_cost"]
    out["future_torque_cost"] = _cost_table("TSS cycle", [
        ("kinematic limits only", c["free"], None),
        ("with `joint_torque`", c["torque"], (c["ratio_p50"], c["ratio_p99"]))])
    return out


def hybrid_tables(result) -> dict[str, str]:
    """The hybrid section's blocks of docs/future-work.md by name (the scan's only from a full run)."""
    out = {}
    names = {"feasible": "feasible", "infeasible": "infeasible", "refused or infeasible": "path refused"}
    L = ["| programmed | nominal | JC-TSS | plain SAS | hybrid: FD violations | max \\|q̇\\|/limit | max \\|q̈\\|/limit "
         "| max deviation | path error | time lost | lowest speed | LP without solution |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for v, row in result["through_singular_point"].items():
        h = row["hybrid"]
        lost = "never arrived" if h["time_lost_s"] is None else f"{max(h['time_lost_s'], 0.0):.3f} s"
        L.append(f"| {v} m/s | {names.get(row['nominal'], row['nominal'])} | {names.get(row['tss'], row['tss'])} | "
                 f"{names.get(row['sas'], row['sas'])} | **{h['violations']}** | {h['qd_over_limit']:.2f} | "
                 f"{h['qdd_over_limit']:.2f} | {h['max_deviation_deg']:.2f}° | {h['line_distance_m']:.1e} m | {lost} | "
                 f"{h['min_speed_mid_path']:.2f} m/s | {h['lp_infeasible_samples']} |")
    out["future_hybrid_singular_line"] = "\n".join(L)
    if "lines" in result:
        heads = {0.0: "0", -0.5: "−½", -1.0: "−1", -2.0: "−2", -4.0: "−4", float("inf"): "∞", 4.0: "4",
                 2.0: "2", 1.0: "1", 0.5: "½"}
        L = ["| slope m | speed | samples beyond the limits | max \\|q̇\\|/limit | max \\|q̈\\|/limit | max deviation "
             "| path error | time lost | LP without solution |", "|---|---|---|---|---|---|---|---|---|"]
        for r in result["lines"]:
            head = f"| {heads.get(r['slope'], r['slope'])} | {r['speed']} m/s"
            if "failed" in r:
                L.append(f"{head} | **{r['failed']}** | | | | | | |")
                continue
            bad = r["violations"]
            lost = "never arrived" if r["time_lost_s"] is None else f"{max(r['time_lost_s'], 0.0):.3f} s"
            L.append(f"{head} | {f'**{bad}**' if bad else 0} | {r['qd_over_limit']:.2f} | {r['qdd_over_limit']:.2f} | "
                     f"{r['max_deviation_deg']:.2f}° | {r['line_distance_m']:.1e} m | {lost} | {r['lp_infeasible_samples']} |")
        out["future_hybrid_lines"] = "\n".join(L)
    if not result["quick"]:
        from benchmarks.hybrid_experiments import METHODS, SLOPES

        heads = {0.0: "m=0", -0.5: "−½", -1.0: "−1", -2.0: "−2", -4.0: "−4", float("inf"): "∞", 4.0: "4",
                 2.0: "2", 1.0: "1", 0.5: "½"}
        labels = {"nominal": "nominal (no TSS)", "tss": "JC-TSS", "sas": "SAS", "hybrid": "**hybrid**"}
        L = ["| v | method | " + " | ".join(heads.get(m, f"{m:g}") for m in SLOPES) + " |",
             "|---|---|" + "---|" * len(SLOPES)]
        for v in result["scan_settings"]["speeds"]:
            rows = {r["slope"]: r for r in result["scan"] if r["speed"] == v}
            for method in METHODS:
                vals = []
                for m in SLOPES:
                    d = rows[m][method]
                    vals.append("none" if d is None else ("**0**" if d == 0 else str(d)))
                L.append(f"| {v} | {labels[method]} | " + " | ".join(vals) + " |")
        out["future_hybrid_scan"] = "\n".join(L)
    c = result["cycle_cost"]
    out["future_hybrid_cost"] = _cost_table("", [
        ("plain SAS cycle", c["plain"], None),
        ("hybrid cycle (2.5 cm line)", c["hybrid"], (c["ratio_p50"], c["ratio_p99"])),
        ("hybrid cycle (through the singular point)", c["hybrid_singular_line"], None)])
    return out


def torque_main(out: Path):
    result = torque_section(out)
    (out / "torque.json").write_text(json.dumps(result, indent=2))
    c = result["cycle_cost"]
    print(f"TSS cycle (µs)   p50 {c['free']['p50_us']:.1f} -> {c['torque']['p50_us']:.1f} "
          f"(x{c['ratio_p50']:.2f})   p99 {c['free']['p99_us']:.1f} -> {c['torque']['p99_us']:.1f} "
          f"(x{c['ratio_p99']:.2f})")
    for name, m in result["motion"].items():
        print(f"{name:7s} time {m['time_s']:.3f} s  samples over the torque limit {m['samples_over_limit']}"
              f"/{m['samples']}  peak |tau|/limit {m['peak_tau_over_limit']}")
    t = result["toppra_time_s"]
    r = result["tss_over_toppra"]
    print(f"TOPP-RA time: kinematic {t['kinematic']:.3f} s, with torque {t['torque']:.3f} s;"
          f" TSS / TOPP-RA: {r['kinematic']:.3f}, {r['torque']:.3f}")
    for name, p in result["plant"].items():
        if "failed" in p:
            print(f"plant {name:7s} FAILED: {p['failed']}")
            continue
        print(f"plant {name:7s} saturated steps {p['saturated_steps']}  max joint error (mrad) "
              f"{p['max_joint_error_mrad']}  TCP error max {p['max_tcp_error_mm']:.3f} mm, "
              f"rms {p['rms_tcp_error_mm']:.3f} mm")
    print(f"written: {out / 'torque.json'}")
    return result




if __name__ == "__main__":
    main()
