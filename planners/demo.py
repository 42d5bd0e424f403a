"""The seed's filter scenarios (§1.2 Fig. 1.3, §1.6 Table 1.1, §1.7 Table 1.2) run and plotted.

``main(out_dir)`` writes PNG figures (reference, output and bounds for position, velocity,
acceleration and jerk) into ``out_dir/filter_demo/`` and prints settling samples and the
largest bound violation of each run. The scenario definitions are shared with the tests
(tests/test_filter_scenarios.py).

The seed gives the bounds of each scenario but its reference signals only as plots; the
references here are chosen to exercise the same situations (a rest-to-rest step that
saturates velocity and acceleration; a step, a ramp and a parabola with a bound change in the
middle of the first transient; steps, ramps and parabolas with bound changes in the middle of
transients). See docs/filter_scenarios.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from planners.time_laws import piecewise as ltl

BOUND_FIELDS = ("v_min", "v_max", "a_min", "a_max", "j_min", "j_max")


def _bounds(R_minus, R_plus, S_minus, S_plus, U_minus, U_plus) -> dict:
    """Seed notation (R velocity, S acceleration, U jerk) to JerkBounds keyword arguments."""
    return dict(v_min=R_minus, v_max=R_plus, a_min=S_minus, a_max=S_plus, j_min=U_minus, j_max=U_plus)


@dataclass
class Scenario:
    name: str
    title: str
    period: float
    duration: float
    law: ltl.PiecewiseLaw
    bounds: list[tuple[float, dict]]  # (time, JerkBounds kwargs): set before the sample at t
    x0: tuple[float, float, float] = (0.0, 0.0, 0.0)
    surfaces: str = "all"
    notes: str = ""
    variants: list[str] = field(default_factory=list)

    @property
    def n(self) -> int:
        return int(round(self.duration / self.period))

    def refs(self) -> np.ndarray:
        return self.law.sample(self.period, self.n)

    def schedule(self) -> dict[int, dict]:
        """Sample index k -> bounds set before step k (first sample at or after t)."""
        return {int(math.ceil(t / self.period - 1e-9)): b for t, b in self.bounds}

    def events(self) -> list[int]:
        """Sample indices where the reference switches segment or the bounds change."""
        ev = set(int(k) for k in self.law.switch_samples(self.period)) | set(self.schedule())
        return sorted(k for k in ev if 0 <= k < self.n)


# Fig. 1.3: rest-to-rest, U- = -10, U+ = 20, S- = -3.9, S+ = 1.9, R- = -0.95, R+ = 1.4.
FIG_1_3_BOUNDS = _bounds(-0.95, 1.4, -3.9, 1.9, -10.0, 20.0)
FIG_1_3_SURFACES = ("3", "3,5,6", "3,4,5,6", "all")


def fig_1_3(distance: float = 2.0, period: float = 1e-3) -> Scenario:
    return Scenario(
        name="fig_1_3",
        title="Fig. 1.3: rest-to-rest, surface ablation",
        period=period,
        duration=4.0,
        law=ltl.step(distance),
        bounds=[(0.0, FIG_1_3_BOUNDS)],
        variants=list(FIG_1_3_SURFACES),
        notes=f"step of {distance} m from rest; sigma_3 only / +sigma_5,6 / +sigma_4 / all",
    )


# Table 1.1 (§1.6): symmetric jerk, bounds changed at t = 1.2 s during a transient.
TABLE_1_1_BOUNDS = [
    (0.0, _bounds(-1.0, 0.65, -2.0, 1.6, -5.0, 5.0)),
    (1.2, _bounds(-1.0, 0.56, -1.8, 1.3, -7.0, 7.0)),
]


def table_1_1(period: float = 1e-3) -> Scenario:
    law = ltl.sequence([
        (0.0, 1.0, 0.0, 0.0),  # step to 1 m: at R+ = 0.65 the transient spans t = 1.2 s
        (3.5, 0.5, 0.4, 0.0),  # step back by 0.5 m into a 0.4 m/s ramp
        (6.5, 2.2, 0.0, -0.15),  # step up into a parabola (r_ddot = -0.15 m/s^2)
    ])
    return Scenario(
        name="table_1_1",
        title="Table 1.1: step, ramp, parabola; bounds changed at t = 1.2 s",
        period=period,
        duration=10.0,
        law=law,
        bounds=TABLE_1_1_BOUNDS,
        notes="Fig. 1.16 sequence",
    )


# Table 1.2 (§1.7): asymmetric bounds, changed at 6.4 s, 12.5 s and 16 s.
TABLE_1_2_BOUNDS = [
    (0.0, _bounds(-3.0, 3.1, -5.1, 6.9, -25.0, 20.0)),
    (6.4, _bounds(-3.0, 2.75, -3.6, 5.4, -19.0, 19.0)),
    (12.5, _bounds(-3.0, 0.65, -2.6, 4.4, -19.0, 17.0)),
    (16.0, _bounds(-2.0, 0.65, -2.6, 4.4, -19.0, 17.0)),
]


def table_1_2(period: float = 1e-3) -> Scenario:
    law = ltl.sequence([
        (0.0, 6.0, 0.0, 0.0),  # step up 6 m (R+ = 3.1 reached)
        (3.0, 2.0, 1.5, 0.0),  # step down into a 1.5 m/s ramp
        (6.0, -4.0, 0.0, 0.0),  # large step down: braking at S- = -5.1 when S- becomes -3.6 at 6.4 s
        (11.0, -2.0, 0.0, 1.0),  # parabola: r_dot = 1.5 m/s at 12.5 s when R+ drops to 0.65
        (14.0, 0.0, -2.5, 0.0),  # ramp at -2.5 m/s: infeasible once R- = -2 at 16 s
        (18.0, -6.0, 0.0, 0.0),  # final step
    ])
    return Scenario(
        name="table_1_2",
        title="Table 1.2: test case, bounds changed at 6.4, 12.5 and 16 s",
        period=period,
        duration=22.0,
        law=law,
        bounds=TABLE_1_2_BOUNDS,
        notes="Fig. 1.17 test case",
    )


def seed_scenarios(period: float = 1e-3) -> list[Scenario]:
    return [fig_1_3(period=period), table_1_1(period), table_1_2(period)]


# ----------------------------------------------------------------------------------------------
# Running and plotting
# ----------------------------------------------------------------------------------------------


def run_scenario(sc: Scenario, surfaces: str | None = None) -> dict:
    """Run the jerk filter over a scenario (bounds set before the scheduled samples)."""
    from planners.filters import JerkBounds, JerkFilter

    sched = sc.schedule()
    refs = sc.refs()
    kw = {} if surfaces in (None, "all") else {"surfaces": surfaces}
    f = JerkFilter(period=sc.period, bounds=JerkBounds(**sched[0]), state=sc.x0, **kw)
    n = len(refs)
    states = np.empty((n, 3))
    jerks = np.empty(n)
    bps = np.empty((n, 6))
    edges = sorted(set(sched) | {n})
    for lo, hi in zip(edges[:-1], edges[1:]):
        f.bounds = JerkBounds(**sched[lo])
        bps[lo:hi] = [sched[lo][k] for k in BOUND_FIELDS]
        s, j = f.run(refs[lo:hi])
        states[lo:hi], jerks[lo:hi] = s, j
    return {"refs": refs, "states": states, "jerks": jerks, "bounds": bps, "x0": np.array(sc.x0, float)}


def summarize(sc: Scenario, out: dict) -> dict:
    """Settling samples per event and largest relative bound violation, computed from the
    output states (velocity/acceleration as published, jerk as (a' - a) / T)."""
    T = sc.period
    X = np.vstack([out["x0"], out["states"]])
    refs, bps = out["refs"], out["bounds"]
    A = np.array([[1.0, T, 0.5 * T * T], [0.0, 1.0, T], [0.0, 0.0, 1.0]])
    R = np.vstack([refs[:1], refs @ A.T])
    u = np.diff(X[:, 2]) / T
    vs = np.maximum(-bps[:, 0], bps[:, 1])
    as_ = np.maximum(-bps[:, 2], bps[:, 3])
    js = np.maximum(-bps[:, 4], bps[:, 5])
    v, a = X[1:, 1], X[1:, 2]
    per = {
        "v": np.maximum(np.maximum(v - bps[:, 1], bps[:, 0] - v), 0) / vs,
        "a": np.maximum(np.maximum(a - bps[:, 3], bps[:, 2] - a), 0) / as_,
        "j": np.maximum(np.maximum(u - bps[:, 5], bps[:, 4] - u), 0) / js,
    }
    viol = {k: float(x.max()) for k, x in per.items()}
    # Regain phases: from a bound change that leaves the state outside the new bounds until
    # the first sample back inside (the seed's case a); reported apart.
    outside = np.maximum(per["v"], per["a"]) > 1e-9
    in_regain = np.zeros(len(outside), dtype=bool)
    regains = []
    for k in sorted(sc.schedule()):
        if k < len(outside) and outside[k]:
            m = k
            while m < len(outside) and outside[m]:
                in_regain[m] = True
                m += 1
            regains.append(m - k)
    viol_out = {k: float(np.where(in_regain, 0.0, x).max()) for k, x in per.items()}
    err = np.abs(X - R)
    scale = np.column_stack([np.maximum(1, np.abs(R[:, 0])), np.full(len(R), max(1.0, vs.max())),
                             np.full(len(R), max(1.0, as_.max()))])
    e = (err / scale).max(axis=1)
    settle = []
    ev = [k for k in sorted(set(int(k) for k in sc.law.switch_samples(T))) if k < len(refs)] + [len(refs)]
    for lo, hi in zip(ev[:-1], ev[1:]):
        bad = np.nonzero(e[lo + 1:hi + 1] > 1e-9)[0]
        k = lo + 1 + (int(bad[-1]) + 1 if bad.size else 0)
        settle.append(None if k > hi else k - lo)
    return {"settle_samples": settle, "max_violation": viol, "max_violation_outside_regain": viol_out,
            "regain_samples": regains}


def plot_runs(sc: Scenario, runs: dict[str, dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    T = sc.period
    fig, axes = plt.subplots(4, 1, figsize=(10, 11), sharex=True)
    labels = ("position [m]", "velocity [m/s]", "acceleration [m/s²]", "jerk [m/s³]")
    styles = ["-", "--", ":", "-."]
    first = next(iter(runs.values()))
    n = len(first["refs"])
    t = T * np.arange(n + 1)
    refs = first["refs"]
    A = np.array([[1.0, T, 0.5 * T * T], [0.0, 1.0, T], [0.0, 0.0, 1.0]])
    R = np.vstack([refs[:1], refs @ A.T])
    for i in range(3):
        axes[i].plot(t, R[:, i], color="0.55", lw=1.0, ls="--", label="reference")
    bps = first["bounds"]
    tb = T * np.arange(1, n + 1)
    for i, (lo, hi) in enumerate(((0, 1), (0, 1), (2, 3), (4, 5))):
        if i == 0:
            continue
        for c in (lo, hi):
            axes[i].step(tb, bps[:, c], where="pre", color="tab:red", lw=0.8, ls=":",
                         label="bounds" if c == lo else None)
    for (label, out), ls in zip(runs.items(), styles):
        X = np.vstack([out["x0"], out["states"]])
        for i in range(3):
            axes[i].plot(t, X[:, i], ls=ls, lw=1.4, label=f"output ({label})" if len(runs) > 1 else "output")
        axes[3].step(t[:-1], out["jerks"], where="post", ls=ls, lw=1.0)
    for ax, lab in zip(axes, labels):
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    axes[1].legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(f"{sc.title}  (T = {T * 1e3:g} ms)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(out_dir: str | Path = "runs") -> int:
    """Run the seed's scenarios, write figures to out_dir/filter_demo/, print a summary."""
    out = Path(out_dir) / "filter_demo"
    out.mkdir(parents=True, exist_ok=True)
    for sc in seed_scenarios():
        variants = sc.variants or ["all"]
        runs = {v: run_scenario(sc, v) for v in variants}
        path = out / f"{sc.name}.png"
        plot_runs(sc, runs, path)
        print(f"{sc.title}")
        for v, r in runs.items():
            s = summarize(sc, r)
            mv, mo = s["max_violation"], s["max_violation_outside_regain"]
            print(f"  surfaces={v:8s} settling samples per reference segment: {s['settle_samples']}")
            print(f"    max bound violation (relative): v={mo['v']:.3g} a={mo['a']:.3g} j={mo['j']:.3g}"
                  + (f"; regains after tightening took {s['regain_samples']} samples "
                     f"(violation there up to v={mv['v']:.3g} a={mv['a']:.3g})" if s["regain_samples"] else ""))
        print(f"  -> {path}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
