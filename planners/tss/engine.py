"""The trajectory scaling engine: one cycle for any path and any list of constraints.

One cycle at sample k (seed Figs 2.1, 3.1):

1. the time-law gives the reference (s_d, s-dot_d, s-ddot_d); at the end of one of its periods
   Algorithm 2 updates the global factor psi (eq. 2.36);
2. the path is evaluated at the state the filter will reach (``path_sample``);
3. every constraint intersects its interval into [R-, R+], [S-, S+], [U-, U+] (Tables 2.1/3.1);
4. Algorithms 1-2 and the filter's sign requirements shape the bounds (``scaling.filter_bounds``);
5. the chapter-1 filter moves s (jerk-limited, or the second-order filter of the AC-TSS);
6. the path turns the new time-law state into joint references (``path_publish``).

Everything is a record (``kernel_data``): ``cfg`` (settings, read-only), ``st`` (time-law state,
psi and counters), ``bnd`` (bounds and flags of the sample), the path, its sample scratch, the
constraint tuple and the joint references ``out``. Nothing is allocated per cycle.
"""
from __future__ import annotations

import math

import numpy as np
from numba import literal_unroll

from rtcore.contracts.kernels import bound_to, kernel
from planners.filters.kernels import JERK_OUT_LEN, accel_filter_step, jerk_advance, jerk_filter_step
from planners.records import (apply_constraint, field, law_reference, new_record,
                                      path_publish, path_sample)
from planners.tss.scaling import (filter_bounds, global_scaling_update, period_error, period_error_seed,
                                    projected_jerk)
from planners.tss.constraints import ordered
from planners.tss import flags as F

MODE_NONE, MODE_ACCEL, MODE_JERK = 0, 1, 2
MODES = {"none": MODE_NONE, "accel": MODE_ACCEL, "ac": MODE_ACCEL, "jerk": MODE_JERK, "jc": MODE_JERK}

#: Algorithm 2 variants: the project's (signed margins, samples psi acts on, normalised min
#: error) and the seed's as printed (every sample, |U-|, |S-|, sign-and product).
ALGORITHM_2 = ("project", "seed")

OK, IK_FAILED, SINGULAR, NONFINITE = 0, 1, 2, 3
STATUS_TEXT = {IK_FAILED: "inverse kinematics failed", SINGULAR: "singular Jacobian",
               NONFINITE: "non-finite value"}


def config_record():
    """Settings of one engine (seed §2.4 thresholds and PI, filter kind, floors)."""
    return new_record([
        ("T", "f8"), ("mode", "i8"), ("predict", "i8"),
        ("long", "f8", (6,)),        # longitudinal limits sd-, sd+, sdd-, sdd+, sddd-, sddd+
        ("local", "i8"), ("s_bar", "f8"), ("u_bar", "f8"), ("u_tilde", "f8"),      # Algorithm 1
        ("global_", "i8"), ("k_p", "f8"), ("k_i", "f8"), ("psi_min", "f8"),        # Algorithm 2
        ("psi_max", "f8"), ("psi_active", "f8"), ("pi_period", "f8"),
        ("monotonic", "i8"),         # eq. 2.7: a stop of Algorithm 1 does not reverse
        ("floor_s", "f8"), ("floor_u", "f8"),  # smallest |S|, |U| handed to the filter
        ("overrun", "f8"),           # how far dynamic constraints may push a stop past its target
        ("project_jerk", "i8"),      # apply the filter's jerk projected on the constraints' interval
        ("alg2_seed", "i8"),         # Algorithm 2 as printed (every sample, |U-|, |S-|, product)
    ])


def state_record():
    """Time-law state (s, s-dot, s-ddot at sample k, last jerk), reference, psi and counters."""
    return new_record([
        ("s", "f8"), ("sd", "f8"), ("sdd", "f8"), ("jerk", "f8"), ("ref", "f8", (3,)),
        ("psi", "f8"), ("speed", "f8"), ("e_prev", "f8"), ("e_tilde", "f8"), ("e_bar", "f8"),
        ("period", "f8"), ("n_periods", "f8"), ("n_infeasible", "f8"), ("n_local", "f8"),
        ("fout", "f8", (JERK_OUT_LEN,)),  # filter output s', sd', sdd', jerk; [4:] warm start
        ("hold", "i8"),                   # a controlled stop: R+- = 0, the reference waits
    ])


def bounds_record():
    """Bounds of one sample: all constraints (raw), path-only ones, the kinematic ones (hard: joint
    and Cartesian limits with the longitudinal ones), those given to the filter."""
    return new_record([("raw", "f8", (6,)), ("path", "f8", (6,)), ("hard", "f8", (6,)), ("filt", "f8", (6,)),
                       ("flags", "i8"), ("psi_sing", "f8"), ("cut", "i8"), ("infeasible", "i8")])


@kernel
def _period_update(c, s, period):
    """End of a time-law period: Algorithm 2 + eq. 2.36 on the margins of the period."""
    if c.global_ != 0:
        if c.alg2_seed != 0:
            e_j = period_error_seed(s.e_tilde, s.e_bar)
        else:
            e_j = period_error(s.e_tilde, s.e_bar, c.s_bar, c.u_bar)
        s.psi = global_scaling_update(s.psi, e_j, s.e_prev, c.k_p, c.k_i, c.pi_period, c.psi_min,
                                      c.psi_max)
        s.e_prev = e_j
    s.e_tilde = np.inf
    s.e_bar = np.inf
    s.period = period
    s.n_periods += 1.0


@kernel
def evaluate_bounds(path, constraints, cfg, st, sample, bnd):
    """Steps 2-3: the path at the state the filter will reach, every constraint's interval
    intersected into bnd.raw (path-only constraints also into bnd.path). Returns the status."""
    c = cfg[0]
    s = st[0]
    b = bnd[0]
    b.flags = 0
    b.psi_sing = 1.0
    status = path_sample(path[0], c, s, sample[0], b)
    if status != OK:
        return status
    for i in range(6):
        b.raw[i] = c.long[i]
        b.path[i] = c.long[i]
        b.hard[i] = c.long[i]
    if c.mode != MODE_NONE:
        for con in literal_unroll(constraints):
            apply_constraint(con[0], sample[0], c, s, b)
    return OK


@kernel
def scaling_step(k, law, path, constraints, cfg, st, sample, bnd, out):
    """One engine cycle at sample k (steps 1-6 above). Returns (status, period_ended); on a
    failure nothing is published and the time-law state is unchanged."""
    c = cfg[0]
    s = st[0]
    b = bnd[0]
    ended = False
    if s.hold == 0:
        # during a controlled stop the reference waits where it is (Algorithm 2 with it)
        period = law_reference(law[0], k * c.T, s)
        if period != s.period:
            _period_update(c, s, period)
            ended = True
    status = evaluate_bounds(path, constraints, cfg, st, sample, bnd)
    if status != OK:
        return status, ended
    if c.mode == MODE_NONE:
        for i in range(6):
            b.filt[i] = c.long[i]
    else:
        filter_bounds(c, s, b)
    f = b.filt
    if c.mode == MODE_ACCEL:
        accel_filter_step(s.s, s.sd, s.ref[0], s.ref[1], c.T, f[0], f[1], f[2], f[3], s.fout)
        s.fout[3] = 0.0
    else:
        # the low words jerk_filter_step continues from (see there), for a re-applied jerk
        xlo = s.fout[7] if s.s == s.fout[0] else 0.0
        vlo = s.fout[8] if s.sd == s.fout[1] else 0.0
        alo = s.fout[9] if s.sdd == s.fout[2] else 0.0
        jerk_filter_step(s.s, s.sd, s.sdd, s.ref[0], s.ref[1], s.ref[2], c.T, f[0], f[1], f[2], f[3],
                         f[4], f[5], s.fout[:])
        if c.project_jerk != 0:
            j = s.fout[3]
            jp = projected_jerk(c, b, s.sdd, j)
            if jp != j:
                # the filter was given U widened to contain zero: apply the nearest jerk the
                # constraints admit (docs/derivations.md, chapter 2)
                jerk_advance(s.s, s.sd, s.sdd, xlo, vlo, alo, c.T, jp, s.fout)
                b.flags |= F.PROJECTED
    if not (math.isfinite(s.fout[0]) and math.isfinite(s.fout[1]) and math.isfinite(s.fout[2])):
        return NONFINITE, ended
    status = path_publish(path[0], c, s, sample[0], out[0])
    if status != OK:
        return status, ended
    s.s = s.fout[0]
    s.sd = s.fout[1]
    s.sdd = s.fout[2]
    s.jerk = s.fout[3]
    return OK, ended


@kernel
def copy_references(out, q, qd, qdd):
    """The cycle's joint references (the ``out`` record) into a block's q, qd, qdd signals."""
    o = out[0]
    for i in range(q.shape[0]):
        q[i] = o.q[i]
        qd[i] = o.qd[i]
        qdd[i] = o.qdd[i]


@kernel
def run_until_rest(law, path, constraints, cfg, st, sample, bnd, out, n_max, settle, Q, QD, QDD,
                   S, BND, FLG):
    """scaling_step from sample 0 until the time-law state rests at its reference for `settle`
    samples (or n_max samples), recording per sample the references, (s, s-dot, s-ddot) of the
    sample, the filter bounds and the flags. Returns (samples written, last status)."""
    s = st[0]
    b = bnd[0]
    o = out[0]
    rest = 0
    for k in range(n_max):
        s0 = s.s
        sd0 = s.sd
        sdd0 = s.sdd
        status, _ = scaling_step(k, law, path, constraints, cfg, st, sample, bnd, out)
        if status != OK:
            return k, status
        for i in range(o.q.shape[0]):
            Q[k, i] = o.q[i]
            QD[k, i] = o.qd[i]
            QDD[k, i] = o.qdd[i]
        S[k, 0] = s0
        S[k, 1] = sd0
        S[k, 2] = sdd0 if cfg[0].mode != MODE_ACCEL else s.sdd
        for i in range(6):
            BND[k, i] = b.filt[i]
        FLG[k] = b.flags
        if abs(s0 - s.ref[0]) < 1e-12 and abs(sd0) < 1e-12 and abs(sdd0) < 1e-12:
            rest += 1
            if rest >= settle:
                return k + 1, OK
        else:
            rest = 0
    return n_max, OK


class TrajectoryScaler:
    """A path, a time-law and a list of constraints, scaled by the engine (one per pipeline).

    ``step(k)`` runs one cycle; the references are in ``q_ref``, ``qd_ref``, ``qdd_ref``; the
    time-law state, reference and psi in the ``state`` record, the bounds in ``bounds``.
    Records are built once; a cycle allocates nothing.
    """

    def __init__(self, period: float, n_joints: int, mode: str, law: np.ndarray, path: np.ndarray,
                 sample: np.ndarray, constraints, *, longitudinal=None, predict: bool = True,
                 local: dict | None = None, global_: dict | None = None, monotonic: bool = False,
                 floors: tuple[float, float] = (1e-6, 1e-6), overrun: float = 0.0,
                 project_jerk: bool = False, algorithm_2: str = "project"):
        if mode not in MODES:
            raise ValueError(f"mode {mode!r}: expected one of jerk, accel, none")
        if not period > 0.0:
            raise ValueError("period must be > 0")
        self.period = float(period)
        self.mode = mode
        self.law_record = law
        self.path_record = path
        self.sample = sample
        # the intervals first, then the constraints that read the bounds they accumulated
        self.constraints = ordered(constraints)
        cfg = config_record()
        c = cfg[0]
        c["T"] = self.period
        c["mode"] = MODES[mode]
        c["predict"] = 1 if predict else 0
        big = 1.0e12
        cfg["long"][0] = longitudinal if longitudinal is not None else (-big, big, -big, big, -big, big)
        if local:
            c["local"] = 1
            c["s_bar"], c["u_bar"], c["u_tilde"] = local["s_bar"], local["u_bar"], local["u_tilde"]
        if global_:
            c["global_"] = 1
            for key in ("k_p", "k_i", "psi_min", "psi_max", "pi_period"):
                c[key] = global_[key]
        c["psi_active"] = 0.9  # Algorithm 2 counts a sample when s-dot >= 0.9 psi R+
        c["monotonic"] = 1 if monotonic else 0
        c["floor_s"], c["floor_u"] = floors
        if not overrun >= 0.0:
            raise ValueError(f"overrun must be >= 0, got {overrun!r}")
        c["overrun"] = overrun
        c["project_jerk"] = 1 if project_jerk else 0
        if algorithm_2 not in ALGORITHM_2:
            raise ValueError(f"algorithm_2 {algorithm_2!r}: expected one of {', '.join(ALGORITHM_2)}")
        c["alg2_seed"] = 1 if algorithm_2 == "seed" else 0
        self.cfg = cfg
        self._step = None  # scaling_step bound to these records' types (first step)
        self.state = state_record()
        self.bounds = bounds_record()
        self.out = new_record([("q", "f8", (n_joints,)), ("qd", "f8", (n_joints,)),
                               ("qdd", "f8", (n_joints,))])
        self.q_ref = field(self.out, "q")
        self.qd_ref = field(self.out, "qd")
        self.qdd_ref = field(self.out, "qdd")
        self.ref = field(self.state, "ref")
        self._psi0 = 1.0

    @property
    def longitudinal(self) -> np.ndarray:
        """The longitudinal limits (sd-, sd+, sdd-, sdd+, sddd-, sddd+), writable."""
        return field(self.cfg, "long")

    def reset(self, s0: float = 0.0, psi0: float | None = None) -> None:
        if psi0 is not None:
            self._psi0 = float(psi0)
        st = self.state
        st[0] = np.zeros((), dtype=st.dtype)
        st["s"] = s0
        st["psi"] = self._psi0
        st["speed"] = 1.0
        st["e_tilde"] = np.inf
        st["e_bar"] = np.inf
        self.bounds[0] = np.zeros((), dtype=self.bounds.dtype)

    def evaluate_bounds(self, s: float, sd: float, sdd: float, jerk: float = 0.0) -> np.ndarray:
        """The constraints' bounds (R-, R+, S-, S+, U-, U+) for the time-law state (s, sd, sdd) and
        the last jerk, leaving the engine's state as it was (tests, rest-target bounds)."""
        saved = self.state.copy()
        st = self.state
        st["s"], st["sd"], st["sdd"], st["jerk"] = s, sd, sdd, jerk
        status = evaluate_bounds(self.path_record, self.constraints, self.cfg, st, self.sample, self.bounds)
        raw = self.bounds["raw"][0].copy()
        self.state[:] = saved
        if status != OK:
            raise ValueError(f"bounds not available at s = {s}: {STATUS_TEXT.get(status, status)}")
        return raw

    def step(self, k: int) -> tuple[int, bool]:
        """One cycle at sample k: (status, a time-law period ended)."""
        if self._step is None:
            self._step = bound_to(scaling_step, k, *self._records())
        return self._step(k, *self._records())

    def _records(self) -> tuple:
        return (self.law_record, self.path_record, self.constraints, self.cfg, self.state, self.sample,
                self.bounds, self.out)

    def run_until_rest(self, n_max: int, settle: int = 5) -> dict:
        """Offline: scaling_step from sample 0 until rest at the reference (experiments)."""
        n = self.q_ref.shape[0]
        Q, QD, QDD = np.zeros((n_max, n)), np.zeros((n_max, n)), np.zeros((n_max, n))
        S, BND, FLG = np.zeros((n_max, 3)), np.zeros((n_max, 6)), np.zeros(n_max, dtype=np.int64)
        k, status = run_until_rest(self.law_record, self.path_record, self.constraints, self.cfg, self.state,
                                   self.sample, self.bounds, self.out, n_max, settle, Q, QD, QDD,
                                   S, BND, FLG)
        return {"q": Q[:k], "qd": QD[:k], "qdd": QDD[:k], "state": S[:k], "bounds": BND[:k],
                "flags": FLG[:k], "status": int(status)}
