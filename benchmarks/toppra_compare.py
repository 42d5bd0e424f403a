"""Peer comparison: TSS period time vs TOPP-RA time-optimal parametrization (seed ch. 2 paths).

TOPP-RA (`toppra`, offline, reachability analysis) on one period u in [0, 1] of each path,
rest to rest, with the same joint velocity / acceleration limits and the motor-voltage limit
through the same decoupled model v = alpha qdd + beta qd (eq. 2.17). TOPP-RA's constraints are
linear in (sddot, sdot^2); the back-EMF term beta f' sdot is not, so it is handled by a
fixed-point iteration (c(s) = beta f'(s) sdot_prev(s), re-solved until the duration settles) and
the final profile's voltage is checked. TOPP-RA bounds neither jerk nor voltage rate.

The TSS side runs in closed loop (MuJoCo plant) with the ramp time-law (one revolution
requested in 0.3 s, so the TSS goes as fast as its bounds let it) and reports the traversal time
of the last periods (rest to rest). Also with the jerk and voltage-rate limits relaxed x100.

    python benchmarks/toppra_compare.py [--periods 12] [--docs [PAGE]]
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import toppra.algorithm as ta  # noqa: E402
import toppra.constraint as tc  # noqa: E402
from toppra.constraint.linear_constraint import canlinear_colloc_to_interpolate  # noqa: E402
from toppra.interpolator import AbstractGeometricPath  # noqa: E402

from planners.paths.joint import make_path  # noqa: E402
from rtcore.quanser_loop import PATH_SETTINGS, QuanserLoop, load_config, summarize  # noqa: E402


class FourierGeometricPath(AbstractGeometricPath):
    """One period of a planners.paths.joint path with its analytic derivatives."""

    def __init__(self, path):
        self._path = path

    def __call__(self, path_positions, order=0):
        s = np.atleast_1d(np.asarray(path_positions, dtype=float))
        out = self._path.sample(s)[:, order, :]
        return out[0] if np.ndim(path_positions) == 0 else out

    @property
    def dof(self):
        return self._path.n_joints

    @property
    def path_interval(self):
        return np.array([0.0, 1.0])

    @property
    def waypoints(self):
        return None


class VoltageConstraint(tc.LinearConstraint):
    """vmin <= alpha (q' sddot + q'' sdot^2) + beta q' sdot_guess(s) <= vmax (eq. 2.17)."""

    def __init__(self, alpha, beta, vmax, n_dof, sd_guess=None):
        super().__init__()
        self.alpha, self.beta, self.vmax, self.dof = alpha, beta, vmax, n_dof
        self.sd_guess = sd_guess
        self.identical = True
        self.set_discretization_type(tc.DiscretizationType.Interpolation)

    def compute_constraint_params(self, path, gridpoints, *args, **kwargs):
        ps = path(gridpoints, 1)
        pss = path(gridpoints, 2)
        sd = np.zeros(len(gridpoints)) if self.sd_guess is None else self.sd_guess(gridpoints)
        a = self.alpha * ps
        b = self.alpha * pss
        c = self.beta * ps * sd[:, None]
        F = np.vstack([np.eye(self.dof), -np.eye(self.dof)])
        g = np.concatenate([self.vmax * np.ones(self.dof), self.vmax * np.ones(self.dof)])
        return canlinear_colloc_to_interpolate(a, b, c, F, g, None, None, gridpoints,
                                               identical=True)


def duration(grid, sd):
    ds = np.diff(grid)
    vel = sd[1:] + sd[:-1]
    return float(np.sum(2.0 * ds / np.maximum(vel, 1e-12)))


def toppra_time(path, qd, qdd, alpha, beta, vmax, n_grid=1001, voltage=True, iters=30):
    geo = FourierGeometricPath(path)
    grid = np.linspace(0.0, 1.0, n_grid)
    n = path.n_joints
    base = [tc.JointVelocityConstraint(np.array([[-qd, qd]] * n)),
            tc.JointAccelerationConstraint(np.array([[-qdd, qdd]] * n))]
    sd_prev = None
    t_prev = None
    for _ in range(iters if voltage else 1):
        cons = list(base)
        if voltage:
            guess = None if sd_prev is None else (lambda s, sp=sd_prev: np.interp(s, grid, sp))
            cons.append(VoltageConstraint(alpha, beta, vmax, n, guess))
        inst = ta.TOPPRA(cons, geo, gridpoints=grid, solver_wrapper="seidel")
        sdd, sd, _, _ = inst.compute_parameterization(0.0, 0.0, return_data=True)
        if sd is None:
            raise RuntimeError("TOPP-RA failed")
        # damped fixed point on the back-EMF velocity term
        sd_prev = sd if sd_prev is None else 0.5 * (sd + sd_prev)
        t = duration(grid, sd)
        if t_prev is not None and abs(t - t_prev) < 1e-6 * t:
            break
        t_prev = t
    # check the true voltage along the final profile
    sdd_full = np.gradient(0.5 * sd**2, grid)
    F = path.sample(grid)
    v = alpha * (F[:, 1] * sdd_full[:, None] + F[:, 2] * (sd**2)[:, None]) + beta * F[:, 1] * sd[:, None]
    return duration(grid, sd), float(np.abs(v).max())


def tss_time(path_name, periods, relax=False):
    cfg = load_config()
    own = {k: v for k, v in PATH_SETTINGS.get(path_name, {}).items() if k != "time_law"}
    cycle = PATH_SETTINGS.get(path_name, {}).get("time_law", {}).get("cycle_period", 2.0)
    tss = {"path": path_name, **own,
           "time_law": {"kind": "ramp", "cycle_period": cycle, "move_time": 0.3}}
    target = None
    if relax:
        tss["voltage_rate_limit"] = 100 * cfg["pipeline"][0]["params"]["voltage_rate_limit"]
        target = {"jerk": 100 * cfg["target"]["joints"][0]["jerk"]}
    loop = QuanserLoop(tss_params=tss, target_override=target)
    rec = loop.run_periods(periods)
    s = summarize(loop, rec)
    mt = np.array(s["move_times"][-4:])
    return float(np.nanmean(mt)), s["psi_final"], int(np.isnan(mt).sum())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--periods", type=int, default=12)
    ap.add_argument("--docs", type=Path, nargs="?", const=ROOT / "docs" / "quanser.md",
                    help="also write the table into this page (default docs/quanser.md)")
    args = ap.parse_args(argv)
    lines = []

    def out(line):
        print(line, flush=True)
        lines.append(line)

    cfg = load_config()
    j0 = cfg["target"]["joints"][0]
    pp = cfg["pipeline"][0]["params"]
    alpha, beta = pp["alpha_hat"], pp["beta_hat"]
    qd, qdd, vmax = float(j0["velocity"]), float(j0["acceleration"]), float(pp["voltage_limit"])
    out(f"limits: {qd} rad/s, {qdd} rad/s^2, {vmax} V (alpha {alpha}, beta {beta}); "
        f"TSS also {j0['jerk']} rad/s^3, {pp['voltage_rate_limit']} V/s\n")
    out("| path | TOPP-RA v,a,V [s] | max V | TOPP-RA v,a [s] | TSS [s] | psi | ratio | "
          "TSS jerk/Vrate x100 [s] | psi | ratio |")
    out("|---|---|---|---|---|---|---|---|---|---|")
    for name in ("path1", "path2", "path3"):
        path = make_path(name)
        t_top, vpk = toppra_time(path, qd, qdd, alpha, beta, vmax)
        t_kin, _ = toppra_time(path, qd, qdd, alpha, beta, vmax, voltage=False)
        t_tss, psi, miss = tss_time(name, args.periods)
        t_rel, psi_r, miss_r = tss_time(name, args.periods, relax=True)
        note = f" ({miss} periods unfinished)" if miss else ""
        out(f"| {name} | {t_top:.3f} | {vpk:.2f} | {t_kin:.3f} | {t_tss:.3f}{note} | {psi:.2f} | "
            f"{t_tss / t_top:.2f} | {t_rel:.3f} | {psi_r:.2f} | {t_rel / t_top:.2f} |")
    if args.docs:
        from docs_block import replace_block

        replace_block(args.docs, "toppra_compare", "\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
