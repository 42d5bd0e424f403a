"""Controlled stops of the path pipelines (category 2, on the path) and their resume.

The stop brakes the time-law within the active bounds (R+- = 0: the filter's own braking): every
published sample stays within the joint limits (finite differences of q, independent of the
engine), the flange stays on the programmed line, and resume continues from the same filter
state, so q, q-dot, q-ddot are continuous across the handover.
"""
from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import yaml

from planners.tss.cartesian_block import CartesianTSSBlock
from planners.tss.cartesian_tss import ScalingLimits
from rtcore.quanser_loop import QuanserLoop
from rtcore.contracts.signals import lay_out

ROOT = Path(__file__).resolve().parent.parent
_spec = importlib.util.spec_from_file_location("comau_experiments", ROOT / "benchmarks" / "comau_experiments.py")
X = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(X)


def _fd_ratios(q, T, lim):
    """Max |k-th difference| / limit for k = 1, 2, 3 (lim: (6, n) rows v-, v+, a-, a+, j-, j+)."""
    out = []
    for k in (1, 2, 3):
        d = np.diff(q, k, axis=0) / T**k
        out.append(float(np.max(np.maximum(d / lim[2 * k - 1], d / lim[2 * k - 2]))))
    return out


def test_joint_tss_stop_on_the_path_and_resume(tmp_path):
    loop = QuanserLoop()
    blk = loop.tss
    T = loop.period
    rec_a = loop.run(700, record=("q_ref", "tss_u"))             # well into the first move
    assert rec_a["tss_u"][-1, 2] > 0.2, "test premise: u is moving when the stop comes"
    assert blk.controlled_stop("test")
    rec_b = loop.run(600, record=("q_ref", "tss_u"))
    assert blk.at_rest(), "u must come to rest within 0.6 s"
    u_rest = rec_b["tss_u"][-1, 1]
    assert abs(rec_b["tss_u"][-1, 2]) < 1e-12
    # the filter lands on zero speed from a jerk-limited braking: it may creep back a hair
    # (along the path) before it rests
    assert np.min(np.diff(rec_b["tss_u"][:, 1])) > -1e-4
    assert blk.resume() is None
    rec_c = loop.run(700, record=("q_ref", "tss_u"))
    assert rec_c["tss_u"][-1, 1] > u_rest + 0.05, "resume moves on along the path"
    q = np.vstack([rec_a["q_ref"], rec_b["q_ref"], rec_c["q_ref"]])
    u = np.concatenate([rec_a["tss_u"][:, 1], rec_b["tss_u"][:, 1], rec_c["tss_u"][:, 1]])
    # on the path: q is f(u) at every sample
    f = loop.tss.tss.path
    assert max(float(np.max(np.abs(f.evaluate(x)[0] - qk))) for x, qk in zip(u, q)) < 1e-12
    t = loop.target
    lim = np.vstack([t.velocity_min, t.velocity_max, t.acceleration_min, t.acceleration_max,
                     t.jerk_min, t.jerk_max])
    v, a, j = _fd_ratios(q, T, lim)
    assert v <= 1.0 and a <= 1.0 + 1e-9 and j <= 1.0 + 1e-9, (v, a, j)


def test_cartesian_tss_stop_keeps_the_flange_on_the_line():
    cfg = yaml.safe_load((ROOT / "configs" / "comau_smartsix_tss.yaml").read_text())
    params = {**cfg["pipeline"][0]["params"], "time_law": {"type": "step"}}
    blk = CartesianTSSBlock.from_config(params, None, 0.002)
    _, sig = lay_out(blk.outputs)
    blk.bind(sig)
    blk.reset()
    q, s, p = [], [], []

    def run(n):
        for k in range(n):
            blk.step(k)
            q.append(sig["q_ref"].copy())
            p.append(sig["tcp_ref"].copy())
            s.append(sig["tss_state"].copy())
    run(400)                                     # mid-line, at speed, near the singular point
    assert s[-1][1] > 0.1, "test premise: moving along the line"
    assert blk.controlled_stop("SIGTERM")
    run(400)
    assert blk.at_rest(), "the time-law must come to rest within 0.8 s"
    stop_s = s[-1][0]
    assert stop_s < blk.tss.path.length - 1e-3, "stopped before the end of the line"
    assert blk.resume() is None
    run(1500)
    assert abs(s[-1][0] - blk.tss.path.length) < 1e-9, "resume reaches the end of the line"
    q = np.array(q)
    kin = blk.tss.kin
    line = blk.tss.path
    # the flange on the programmed line at every sample (FK of the published q, pinocchio)
    err = max(float(np.linalg.norm(kin.fk_pin(qk)[0] - line.position(float(sk[0] - 0.0))))
              for qk, sk in zip(q[1:], s[:-1]))
    assert err <= 1e-6, f"flange {err:.2e} m off the line"
    lim = ScalingLimits.table_3_2().joint
    v, a, j = _fd_ratios(q, 0.002, lim)
    assert v <= 1.0 and a <= 1.0 and j <= 1.0, (v, a, j)
