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
4. With --elastic, Table 3.3 again on the elastic-joint plant (sim_backends/comau_mujoco.py,
   ``elastic``, its stiffness fitted so that the arm under its servo rings along x at 14 Hz as in
   Fig. 3.6), with the default servo and with a slower one that gives the seed's magnitudes; the
   true (link-side) flange error and x acceleration (cf. Fig. 3.6); a sweep of the mode frequency
   and of the plant; and a few scan lines of Fig. 3.8 run in that closed loop.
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
from sim_backends.comau_mujoco import DEFAULT_BANDWIDTH_HZ as DEFAULT_SERVO_HZ  # noqa: E402

PERIOD = 0.002
SEED_DISTANCE = 0.018          # §3.4: 1.8 cm above the singular point
HALF_LENGTH = 0.25
MARGIN = 0.97                  # estimator safety factor (joint and Cartesian limits)
R_TOOL = orientation_from_config({"approach": [0.0, 1.0, 0.0], "x_axis": [0.0, 0.0, -1.0]})
SLOPES = (0.0, 0.5, -0.5, 1.0, -1.0, 2.0, -2.0, 4.0, -4.0, math.inf)
SPEEDS = (0.4, 0.3, 0.2, 0.1)
METHODS = ("none", "accel", "jerk")
# the elastic plant (docs/comau.md, assumptions): equal single-joint frequencies, structural damping
# ratio 0.05; the locked-motor frequency is calibrated (calibrate_elastic) so that the arm under its
# servo at the line's start pose rings along x at Fig. 3.6's 14 Hz (first_ringing_mode)
SEED_MODE_HZ = 14.0
ELASTIC_DAMPING = 0.05
SEED_SERVO_HZ = [4.0, 4.0, 4.0, 10.0, 10.0, 10.0]   # gives the magnitudes of Table 3.3's JC column
# the seed's Table 3.3 (tracking errors from the encoders on the Smart SiX)
SEED_TABLE_3_3 = {"accel": {"e_z_max": 1.44e-3, "E|e_z|": 3.20e-4, "var(e_z)": 13.14e-8, "e_z_rms": 4.84e-4,
                            "sum|e_z|": 2.86e-1},
                  "jerk": {"e_z_max": 1.10e-3, "E|e_z|": 3.01e-4, "var(e_z)": 9.61e-8, "e_z_rms": 4.32e-4,
                           "sum|e_z|": 2.69e-1}}
SWEEP_HZ = (8.0, 14.0, 20.0, 28.0)
STIFF_WRIST = (1.0, 1.0, 1.0, 6.0, 6.0, 6.0)   # a sweep variant: wrist axes 6x the main axes' frequency
CL_SCAN_MM = (4, 5, 6, 7, 8, 10, 15, 20)
CL_SCAN_SLOPES = (0.0, math.inf)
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
def closed_loop(kin, res, **plant_params):
    """Feed the published references to ComauPlant sample by sample; tracking error from encoders."""
    cl = closed_loop_run(kin, res, **plant_params)
    return cl["err"], cl["q_meas"]


def closed_loop_run(kin, res, **plant_params):
    """closed_loop's error (Cartesian reference - FK of the encoders) and q_meas; on the elastic
    plant also the true flange's error (its static gravity sag at the start pose removed, a
    calibration offset) and its positions."""
    from sim_backends.comau_mujoco import ComauPlant

    plant = ComauPlant(period=res["period"], **plant_params)
    sig = {name: np.zeros(n) for name, n in {"q_ref": 6, "qd_ref": 6, "qdd_ref": 6, **plant.outputs}.items()}
    plant.bind(sig)
    plant.reset()
    n = len(res["q"])
    err = np.zeros((n - 1, 3))
    qm = np.zeros((n - 1, 6))
    link = "tcp_link" in sig
    flange = np.zeros((n - 1, 3))
    sag = None
    for k in range(n - 1):
        sig["q_ref"][:] = res["q"][k]
        sig["qd_ref"][:] = res["qd"][k]
        sig["qdd_ref"][:] = res["qdd"][k]
        plant.step(k)
        if link and sag is None:
            sag = plant.status()["elastic"]["sag"]
        qm[k] = sig["q_meas"]
        p_meas, _ = kin.fk_pin(sig["q_meas"])      # end effector from the encoders (as the seed)
        err[k] = res["p"][k + 1] - p_meas
        if link:
            flange[k] = sig["tcp_link"]
    out = {"err": err, "q_meas": qm, "status": plant.status()}
    if link:
        out["flange"] = flange
        out["err_link"] = res["p"][1:] - (flange - np.asarray(sag))
    return out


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


# ----------------------------------------------------------------------------- elastic plant (Table 3.3, Fig. 3.6)
def flange_vibration(cl, res):
    """The true flange's x acceleration minus the reference's (second differences, 2 ms): rms [m/s²]
    and the frequency of the largest peak of its amplitude spectrum (Hann window) [Hz]."""
    T = res["period"]
    a = np.diff(cl["flange"][:, 0], 2) / T**2 - np.diff(res["p"][1:, 0], 2) / T**2
    F = np.abs(np.fft.rfft(a * np.hanning(len(a))))
    fr = np.fft.rfftfreq(len(a), T)
    return a, {"a_x_dev_rms": float(np.sqrt(np.mean(a**2))), "a_x_dev_peak_hz": float(fr[1:][np.argmax(F[1:])])}


LIGHTLY_DAMPED = 0.3    # a closed-loop mode with a damping ratio below this rings (a "self-oscillation")
SEEN_ALONG_X = 0.02     # m/rad: a mode moving the flange along x by this per radian of its largest coordinate


def servo_modes(plant):
    """Modes of the elastic arm under its servo, linearised at its start pose (gravity's stiffness
    left out): eigenvalues of M x'' + C x' + K x = 0 in the model's coordinates (motor angles and
    deflections; K, C: the servo's kp, kd on the motors, the springs' K_j, D_j on the deflections).
    Returns (frequency [Hz], damping ratio, flange x motion [m/rad], joint of the largest deflection)
    of the oscillatory ones, by frequency."""
    import mujoco

    m, d = plant.model, plant.data
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    Ks, Cs = np.zeros(m.nv), np.zeros(m.nv)
    Ks[plant._dm], Cs[plant._dm] = plant.kp, plant.kd
    Ks[plant._dl], Cs[plant._dl] = plant.stiffness, plant.link_damping
    Mi = np.linalg.inv(M)
    n = m.nv
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Mi * Ks, -Mi * Cs]])
    ev, V = np.linalg.eig(A)
    jp = np.zeros((3, n))
    mujoco.mj_jacSite(m, d, jp, None, plant.site)
    out = []
    for i in np.flatnonzero(ev.imag > 1e-9):
        e, v = ev[i], V[:n, i] / np.abs(V[:n, i]).max()
        out.append((float(abs(e) / (2 * np.pi)), float(-e.real / abs(e)), float(abs(jp[0] @ v)),
                    int(np.argmax(np.abs(v[plant._dl]))) + 1))
    return sorted(out)


def first_ringing_mode(q0, plant_params):
    """(frequency, damping ratio, x motion, joint) of the lowest lightly damped mode under the servo that
    moves the flange along x (servo_modes): the one an accelerometer along x sees ringing (Fig. 3.6)."""
    from sim_backends.comau_mujoco import ComauPlant

    plant = ComauPlant(period=PERIOD, q0=q0, **plant_params)
    plant.reset()
    return next((m for m in servo_modes(plant) if m[1] < LIGHTLY_DAMPED and m[2] >= SEEN_ALONG_X),
                (math.nan, math.nan, math.nan, 0))


def calibrate_elastic(q0, bandwidth_hz, target_hz=SEED_MODE_HZ, damping=ELASTIC_DAMPING):
    """The locked-motor first-mode frequency (the plant's ``elastic.frequency_hz``) for which the arm
    under the servo rings along x first at target_hz (bisection; that frequency grows with it)."""
    lo, hi = 0.2 * target_hz, 1.5 * target_hz
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        f = first_ringing_mode(q0, {"elastic": {"frequency_hz": mid, "damping_ratio": damping},
                                    "bandwidth_hz": bandwidth_hz})[0]
        lo, hi = (mid, hi) if f < target_hz else (lo, mid)
    return round(0.5 * (lo + hi), 4)


def tap_response_peak(q0, plant_params, duration=4.0):
    """A measured check of first_ringing_mode: tap every link (deflection rate 0.01 rad/s) with the
    servo holding q0; the largest peak of the true flange's x-acceleration spectrum [Hz]."""
    from sim_backends.comau_mujoco import ComauPlant

    plant = ComauPlant(period=PERIOD, q0=q0, **plant_params)
    sig = {name: np.zeros(n) for name, n in {"q_ref": 6, "qd_ref": 6, "qdd_ref": 6, **plant.outputs}.items()}
    plant.bind(sig)
    plant.reset()
    sig["q_ref"][:] = q0
    plant.data.qvel[plant._dl] = 0.01
    n = int(round(duration / PERIOD))
    x = np.zeros((n, 3))
    for k in range(n):
        plant.step(k)
        x[k] = sig["tcp_link"]
    a = np.diff(x[:, 0], 2)
    F = np.abs(np.fft.rfft(a * np.hanning(len(a))))
    fr = np.fft.rfftfreq(len(a), PERIOD)
    return float(fr[1:][np.argmax(F[1:])])


def reference_bands(res, bands=((5.0, 30.0), (30.0, 250.0))):
    """rms of the reference joint accelerations (second differences of q_ref) within frequency
    bands [rad/s²], per joint: what the references put near a 5-30 Hz structural mode and above."""
    qdd = np.diff(res["q"], 2, axis=0) / res["period"] ** 2
    F = np.fft.rfft(qdd, axis=0)
    fr = np.fft.rfftfreq(len(qdd), res["period"])
    out = {}
    for lo, hi in bands:
        G = np.where(((fr >= lo) & (fr < hi))[:, None], F, 0.0)
        out[f"qdd_rms_{lo:g}_{hi:g}"] = np.sqrt(np.mean(np.fft.irfft(G, n=len(qdd), axis=0) ** 2, axis=0)).tolist()
    return out


def _perpendicular(err, path):
    d = path.position(path.length) - path.position(0.0)
    d = d / np.linalg.norm(d)
    return err - np.outer(err @ d, d)


def elastic_experiments(kin, p_sing, q_seed, results, limits):
    """Table 3.3 on the elastic plants, the mode-frequency sweep and the closed-loop scan points."""
    out = {"plants": {}, "traces": {}}
    q0 = results["jerk"]["q"][0]
    servos = {"default_servo": list(DEFAULT_SERVO_HZ), "seed_servo": SEED_SERVO_HZ}
    plants = {}
    for name, bw in servos.items():
        f = calibrate_elastic(q0, bw)
        plants[name] = {"elastic": {"frequency_hz": f, "damping_ratio": ELASTIC_DAMPING}, "bandwidth_hz": bw}
    for name, params in plants.items():
        row = {"params": params}
        for mode in ("accel", "jerk"):
            cl = closed_loop_run(kin, results[mode], **params)
            a, vib = flange_vibration(cl, results[mode])
            row[mode] = {**tracking_table(cl["err"], PERIOD), **reference_bands(results[mode]),
                         "x_at_e_z_max": float(results[mode]["p"][1 + np.argmax(np.abs(cl["err"][:, 2])), 0]),
                         "link_e_z_max": float(np.max(np.abs(cl["err_link"][:, 2]))),
                         "link_e_z_rms": float(np.sqrt(np.mean(cl["err_link"][:, 2] ** 2))),
                         "link_e_x_max": float(np.max(np.abs(cl["err_link"][:, 0]))), **vib}
            out["traces"][f"{name}|{mode}"] = {"a_x_dev": a}
        row["stiffness"] = cl["status"]["elastic"]["stiffness"]
        row["ringing_mode"] = first_ringing_mode(q0, params)
        row["tap_peak_hz"] = tap_response_peak(q0, params)
        out["plants"][name] = row
        print(f"{name} (locked-motor first mode {params['elastic']['frequency_hz']} Hz; under the servo "
              f"{row['ringing_mode'][0]:.2f} Hz, zeta {row['ringing_mode'][1]:.3f}, tap {row['tap_peak_hz']:.2f} Hz): "
              + "; ".join(f"{LABEL[m]} e_z,max {row[m]['e_z_max']:.3e} rms {row[m]['e_z_rms']:.3e} "
                          f"flange {row[m]['link_e_z_max']:.3e}" for m in ("accel", "jerk"))
              + f"; K {np.round(row['stiffness'], 1).tolist()}")
    sweep = []
    variants = [({"frequency_hz": calibrate_elastic(q0, SEED_SERVO_HZ, target_hz=t), "damping_ratio": ELASTIC_DAMPING}, {})
                for t in SWEEP_HZ]
    variants.append((plants["seed_servo"]["elastic"], {"accel_feedforward": True}))
    variants.append(({"frequency_hz": SEED_MODE_HZ, "damping_ratio": ELASTIC_DAMPING, "ratio": list(STIFF_WRIST)}, {}))
    for e, extra in variants:
        params = {"elastic": e, "bandwidth_hz": SEED_SERVO_HZ, **extra}
        t = {}
        for mode in ("accel", "jerk"):
            cl = closed_loop_run(kin, results[mode], **params)
            t[mode] = {**tracking_table(cl["err"], PERIOD), **flange_vibration(cl, results[mode])[1],
                       "link_e_z_max": float(np.max(np.abs(cl["err_link"][:, 2])))}
        sweep.append({"elastic": e, "extra": extra, "ringing_mode": first_ringing_mode(q0, params),
                      **{k: t["accel"][k] / t["jerk"][k] for k in ("e_z_max", "var(e_z)", "e_z_rms", "link_e_z_max",
                                                                   "a_x_dev_rms")}})
        print(f"sweep {e} {extra}: ringing {sweep[-1]['ringing_mode']}, AC/JC " + ", ".join(
            f"{k} {v:.3f}" for k, v in sweep[-1].items() if k not in ("elastic", "extra", "ringing_mode")))
    out["sweep"] = sweep
    scan = []
    lim = limits_for_speed(0.4)
    params = plants["seed_servo"]
    for slope in CL_SCAN_SLOPES:
        for mm in CL_SCAN_MM:
            path = scan_line(p_sing, slope, mm * 1e-3)
            row = {"slope": slope, "mm": mm}
            try:
                chk = check_path(kin, path, q_seed, ds=2e-3)
            except PathRefused:
                chk = None
            for mode in ("accel", "jerk"):
                if chk is None:
                    row[mode] = None
                    continue
                res = run(kin, path, mode, chk, lim, max_time=120.0)
                rep = check_references(kin, path, res, lim, check_jerk=(mode == "jerk"))
                ok = res["reached"] and rep["violations_total"] == 0 and rep["path_error_max"] <= 1e-9
                cl = closed_loop_run(kin, res, **params)
                mid = np.abs(res["state"][1:, 0] - 0.5 * path.length) <= 0.1   # the 0.2 m around the foot
                e, el = (np.linalg.norm(_perpendicular(x, path), axis=1) for x in (cl["err"], cl["err_link"]))
                row[mode] = {"feasible": bool(ok), "e_max": float(e.max()), "e_mid": float(e[mid].max()),
                             "link_e_max": float(el.max()), "link_e_mid": float(el[mid].max())}
            scan.append(row)
            print(f"closed-loop scan m={slope} {mm} mm: " + ", ".join(
                f"{LABEL[m]} " + ("refused" if row[m] is None else
                                  f"feasible={row[m]['feasible']} e⊥ max {row[m]['e_max']:.2e} mid {row[m]['e_mid']:.2e}"
                                  f" flange max {row[m]['link_e_max']:.2e} mid {row[m]['link_e_mid']:.2e}")
                for m in ("accel", "jerk")), flush=True)
    out["scan"] = scan
    return out


def elastic_figure(out, el):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 1, figsize=(8, 6))
    for mode in ("accel", "jerk"):
        a = el["traces"][f"seed_servo|{mode}"]["a_x_dev"]
        t = np.arange(len(a)) * PERIOD
        ax[0].plot(t, a, lw=0.8, label=LABEL[mode])
        F = np.abs(np.fft.rfft(a * np.hanning(len(a)))) * 2 / len(a)
        ax[1].plot(np.fft.rfftfreq(len(a), PERIOD), F, lw=0.9, label=LABEL[mode])
    ax[0].set_xlabel("t [s]"); ax[0].set_ylabel("a_x flange − a_x ref [m/s²]"); ax[0].legend()
    ax[1].set_xlim(0, 60); ax[1].set_xlabel("f [Hz]"); ax[1].set_ylabel("amplitude [m/s²]"); ax[1].legend()
    fig.suptitle("Elastic plant: true flange x acceleration minus the reference's (cf. seed Fig. 3.6)")
    fig.tight_layout(); fig.savefig(out / "fig3_6_elastic_accel.png", dpi=110); plt.close(fig)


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
    ap.add_argument("--elastic", action="store_true",
                    help="also Table 3.3 and a few scan lines on the elastic-joint plant")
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
    if args.elastic:
        el = elastic_experiments(kin, p_sing, q_seed, results, limits)
        elastic_figure(out, el)
        el.pop("traces")
        summary["elastic"] = el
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
    if "elastic" in summary:
        out.update(elastic_tables(summary["elastic"]))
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


def elastic_tables(el) -> dict[str, str]:
    """The blocks comau_tracking_elastic, comau_tracking_elastic_sweep, comau_scan_closed_loop."""
    out = {}
    P = el["plants"]
    names = ("default_servo", "seed_servo")
    cols = [(P[n][m]) for n in names for m in ("accel", "jerk")]
    seed = [SEED_TABLE_3_3["accel"], SEED_TABLE_3_3["jerk"]]
    bw = {n: "/".join(f"{b:g}" for b in (P[n]["params"]["bandwidth_hz"][0], P[n]["params"]["bandwidth_hz"][3]))
          for n in names}
    L = [f"| | servo {bw['default_servo']} Hz: AC-TSS | JC-TSS | servo {bw['seed_servo']} Hz: AC-TSS | JC-TSS | "
         "seed (Table 3.3): AC-TSS | JC-TSS |", "|---|---|---|---|---|---|---|"]
    rows = (("e_z_max", "e_z,max [m]"), ("E|e_z|", "E[abs e_z] [m]"), ("var(e_z)", "var(e_z) [m²]"),
            ("e_z_rms", "e_z,rms [m]"), ("sum|e_z|", "Σ abs e_z over samples [m] (the seed's ∫_T)"),
            ("e_x_max", "e_x,max (along the motion) [m]"))
    for k, label in rows:
        L.append(f"| encoders: {label} | " + " | ".join(f"{c[k]:.3g}" for c in cols) + " | "
                 + " | ".join(f"{x[k]:.3g}" if k in x else "–" for x in seed) + " |")
    ratio = lambda a, j: " / ".join(f"{a[k] / j[k]:.3f}" for k in ("e_z_max", "var(e_z)", "e_z_rms"))
    L.append("| encoders: AC/JC of e_z,max / var(e_z) / e_z,rms | " + " | | ".join(
        ratio(P[n]["accel"], P[n]["jerk"]) for n in names) + f" | | {ratio(*seed)} | |")
    L.append("| encoders: x where e_z,max occurs [m] (the line runs +0.25 → −0.25) | "
             + " | ".join(f"{c['x_at_e_z_max']:+.3f}" for c in cols) + " | – | – |")
    for band, label in (("qdd_rms_5_30", "5-30 Hz"), ("qdd_rms_30_250", "30-250 Hz")):
        L.append(f"| references: q̈ rms in {label}, joints 1-6 [rad/s²] | "
                 + " | ".join(" ".join(f"{v:.2g}" for v in c[band]) for c in cols) + " | – | – |")
    for k, label in (("link_e_z_max", "true flange: e_z,max [m]"), ("link_e_z_rms", "true flange: e_z,rms [m]"),
                     ("link_e_x_max", "true flange: e_x,max [m]"),
                     ("a_x_dev_rms", "true flange: x acceleration − reference's, rms [m/s²] (cf. Fig. 3.6)"),
                     ("a_x_dev_peak_hz", "its largest spectral peak [Hz]")):
        L.append(f"| {label} | " + " | ".join(f"{c[k]:.3g}" for c in cols) + " | – | – |")
    plant_rows = (("plant `elastic.frequency_hz` (first mode, motors held) [Hz]",
                   lambda r: f"{r['params']['elastic']['frequency_hz']:.2f}", "–"),
                  ("first mode ringing along x under the servo, linearised [Hz] (ζ, largest deflection)",
                   lambda r: f"{r['ringing_mode'][0]:.2f} ({r['ringing_mode'][1]:.2f}, joint {r['ringing_mode'][3]})",
                   "≈ 14 (Fig. 3.6)"),
                  ("the same measured: peak of the flange's x acceleration after a tap [Hz]",
                   lambda r: f"{r['tap_peak_hz']:.2f}", "–"),
                  ("joint stiffness K_1..K_6 [N m/rad]", lambda r: ", ".join(f"{k:.3g}" for k in r["stiffness"]), "–"))
    for label, fmt, seed_cell in plant_rows:
        L.append(f"| {label} | " + " | | ".join(fmt(P[n]) for n in names) + f" | | {seed_cell} | |")
    out["comau_tracking_elastic"] = "\n".join(L)
    L = ["| plant `elastic` (servo 4/10 Hz) | first mode ringing along x under the servo [Hz] (ζ, joint) | AC/JC e_z,max | "
         "AC/JC var(e_z) | AC/JC e_z,rms | AC/JC true flange e_z,max | AC/JC flange x-acceleration rms |",
         "|---|---|---|---|---|---|---|"]
    for r in el["sweep"]:
        e = r["elastic"]
        ratio_txt = "" if e.get("ratio", 1.0) == 1.0 else ", ratio " + "/".join(f"{x:g}" for x in e["ratio"])
        ratio_txt += "".join(f"; {k}: {str(v).lower()}" for k, v in r["extra"].items())
        L.append(f"| frequency_hz {e['frequency_hz']:.2f}{ratio_txt} | {r['ringing_mode'][0]:.1f} "
                 f"({r['ringing_mode'][1]:.2f}, joint {r['ringing_mode'][3]}) | {r['e_z_max']:.3f} | {r['var(e_z)']:.3f} | {r['e_z_rms']:.3f} | "
                 f"{r['link_e_z_max']:.3f} | {r['a_x_dev_rms']:.3f} |")
    L.append(f"| seed (Table 3.3) | ≈ 14 | {seed[0]['e_z_max'] / seed[1]['e_z_max']:.3f} | "
             f"{seed[0]['var(e_z)'] / seed[1]['var(e_z)']:.3f} | {seed[0]['e_z_rms'] / seed[1]['e_z_rms']:.3f} | | |")
    out["comau_tracking_elastic_sweep"] = "\n".join(L)
    heads = {0.0: "0", math.inf: "∞"}
    cell = lambda r: "refused" if r is None else (
        f"{'yes' if r['feasible'] else '**no**'} · {r['e_max'] * 1e3:.2f} / {r['e_mid'] * 1e3:.2f} / "
        f"{r['link_e_mid'] * 1e3:.2f}")
    L = ["| m | d [mm] | AC-TSS | JC-TSS |", "|---|---|---|---|"]
    for r in el["scan"]:
        L.append(f"| {heads.get(r['slope'], r['slope'])} | {r['mm']} | {cell(r['accel'])} | {cell(r['jerk'])} |")
    out["comau_scan_closed_loop"] = "\n".join(L)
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
    if "elastic" in summary:
        for name, body in elastic_tables(summary["elastic"]).items():
            L += ["", f"## {name}", "", body]
    return "\n".join(L) + "\n"


if __name__ == "__main__":
    sys.exit(main())
