"""Least-squares identification of alpha-hat, beta-hat (eq. 2.17) from simulated runs.

As the seed did on the hardware: drive the robot in closed loop (the IDC of eq. 2.19 with rough
datasheet-level guesses of alpha, beta) along an exciting multi-sine joint trajectory, record the
applied voltages and the encoder positions, differentiate the positions offline with a zero-phase
Savitzky-Golay filter, and fit v = alpha qdd + beta qd by least squares over both joints (the
model has one alpha and one beta for the two equal motors). Samples with a saturated voltage are
left out. The plant is the MuJoCo linkage, so coupling and Coriolis terms the model ignores end up
in the residual.

    python benchmarks/identify_quanser.py [--seconds 20] [--write-config configs/quanser_2r_tss.yaml]
"""
from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

import numpy as np
from scipy.signal import savgol_filter

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rtcore.contracts.quanser import IDCGains, QuanserParameters  # noqa: E402
from sim_backends.quanser_mujoco import QuanserPlant, make_signals  # noqa: E402

# Rough a-priori guesses (what a datasheet without load data gives): half the true inertia.
ALPHA_GUESS = 0.010
BETA_GUESS = 0.55


def excitation(t: np.ndarray, seed: int = 1):
    """Multi-sine joint references around the workspace of Paths 1-3 (|theta| <~ 30 deg)."""
    rng = np.random.default_rng(seed)
    freqs = np.array([0.4, 0.9, 1.7, 2.9, 4.3])
    q = np.zeros((t.size, 2))
    qd = np.zeros_like(q)
    qdd = np.zeros_like(q)
    offsets = np.deg2rad([8.0, 3.0])
    for j in range(2):
        amps = np.deg2rad(np.array([12.0, 6.0, 3.0, 1.5, 0.8]))
        phases = rng.uniform(0, 2 * np.pi, freqs.size)
        w = 2 * np.pi * freqs
        arg = np.outer(t, w) + phases
        q[:, j] = offsets[j] + (amps * np.sin(arg)).sum(axis=1)
        qd[:, j] = (amps * w * np.cos(arg)).sum(axis=1)
        qdd[:, j] = -(amps * w * w * np.sin(arg)).sum(axis=1)
    # Smooth start from rest: ramp the whole excitation in over 1 s.
    ramp = np.clip(t / 1.0, 0.0, 1.0)
    s = ramp * ramp * (3 - 2 * ramp)
    return offsets + (q - offsets) * s[:, None], qd * s[:, None], qdd * s[:, None]


def simulate(seconds: float, period: float = 1e-3, seed: int = 0, omega_c: float = 25.0):
    n = int(round(seconds / period))
    t = (np.arange(n) + 1) * period
    q_r, qd_r, qdd_r = excitation(t)
    plant = QuanserPlant(period, ALPHA_GUESS, BETA_GUESS, IDCGains.triple_pole(omega_c),
                         q0=q_r[0], seed=seed)
    sig = make_signals([plant], {"q_ref": 2, "qd_ref": 2, "qdd_ref": 2})
    plant.bind(sig)
    plant.reset()
    y = np.zeros((n, 2))
    v = np.zeros((n, 2))
    sat = np.zeros(n, dtype=bool)
    for k in range(n):
        sig["q_ref"][:] = q_r[k]
        sig["qd_ref"][:] = qd_r[k]
        sig["qdd_ref"][:] = qdd_r[k]
        plant.step(k)
        v[k] = sig["v_applied"]  # applied over [k, k+1]
        y[k] = sig["q_meas"]  # encoder at k+1
        sat[k] = np.any(np.abs(sig["v_cmd"]) > plant.v_saturation)
    return period, y, v, sat


def least_squares(period, y, v, sat, window: int = 41, discard: int = 1500):
    """Fit v = alpha qdd + beta qd. Positions y[k] are at t_{k+1}; voltage v[k] acts on
    [t_k, t_{k+1}]: compare v[k] with the derivatives at the middle of that interval."""
    qd = savgol_filter(y, window, 3, deriv=1, delta=period, axis=0)
    qdd = savgol_filter(y, window, 3, deriv=2, delta=period, axis=0)
    # derivatives at t_{k+1/2}: average of samples k-1 and k (y index k is time k+1)
    qd_m = 0.5 * (qd[1:] + qd[:-1])
    qdd_m = 0.5 * (qdd[1:] + qdd[:-1])
    vm = v[1:]
    ok = ~(sat[1:] | sat[:-1])
    ok[:discard] = False
    ok[-window:] = False
    rows_a = np.concatenate([qdd_m[ok, 0], qdd_m[ok, 1]])
    rows_b = np.concatenate([qd_m[ok, 0], qd_m[ok, 1]])
    rhs = np.concatenate([vm[ok, 0], vm[ok, 1]])
    A = np.column_stack([rows_a, rows_b])
    coef, *_ = np.linalg.lstsq(A, rhs, rcond=None)
    resid = rhs - A @ coef
    per_joint = []
    for j in range(2):
        Aj = np.column_stack([qdd_m[ok, j], qd_m[ok, j]])
        cj, *_ = np.linalg.lstsq(Aj, vm[ok, j], rcond=None)
        per_joint.append([float(cj[0]), float(cj[1])])
    r2 = 1.0 - resid.var() / rhs.var()
    return float(coef[0]), float(coef[1]), per_joint, float(np.sqrt(np.mean(resid**2))), float(r2), int(ok.sum())


def identify(seconds: float = 20.0, seed: int = 0) -> dict:
    period, y, v, sat = simulate(seconds, seed=seed)
    alpha, beta, per_joint, rms, r2, used = least_squares(period, y, v, sat)
    p = QuanserParameters()
    return {"alpha_hat": alpha, "beta_hat": beta, "per_joint": per_joint,
            "residual_rms_V": rms, "r2": r2, "samples_used_per_joint": used,
            "saturated_samples": int(sat.sum()), "seconds": seconds, "seed": seed,
            "alpha_nominal": p.alpha_nominal, "beta_nominal": p.beta_nominal,
            "guess": {"alpha": ALPHA_GUESS, "beta": BETA_GUESS}}


def write_config(path: Path, alpha: float, beta: float) -> None:
    text = path.read_text()
    new = re.sub(r"(alpha_hat:\s*)[-+0-9.eE]+", rf"\g<1>{alpha:.6g}", text)
    new = re.sub(r"(beta_hat:\s*)[-+0-9.eE]+", rf"\g<1>{beta:.6g}", new)
    path.write_text(new)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--write-config", type=Path, default=None)
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "identification.json")
    args = ap.parse_args(argv)
    res = identify(args.seconds, args.seed)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(res, indent=2))
    print(json.dumps(res, indent=2))
    if args.write_config is not None:
        write_config(args.write_config, res["alpha_hat"], res["beta_hat"])
        print(f"wrote alpha_hat={res['alpha_hat']:.6g}, beta_hat={res['beta_hat']:.6g} into {args.write_config}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
