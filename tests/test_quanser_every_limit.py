"""Issue 18 §2: the joint TSS keeps every limit of seed §2.5 at every sample of Paths 1-3.

Checked on the plant's side, independently of the planner's estimator: the voltage is the one
the plant's controller commanded and applied to the MuJoCo actuators (``v_cmd``, ``v_applied``),
re-derived here from eq. 2.19 with the plant's own Kalman state; its rate is the 1 ms difference
of those voltages; the joint limits are checked on finite differences of the published positions.
Before the jerk projection (docs/derivations.md, chapter 2) the stop at the end of each move
passed the rate limit by up to 10 % on 2-4 samples per period.
"""
from __future__ import annotations

import numpy as np
import pytest

from rtcore.quanser_loop import PATH_SETTINGS, QuanserLoop

T = 1e-3
QD, QDD, QDDD, V, VD = 6.0, 70.0, 3000.0, 5.0, 35.0
RECORD = ("q_ref", "qd_ref", "qdd_ref", "v_cmd", "v_applied", "q_hat", "qd_meas", "e_int")


def _idc(loop, rec):
    """v_k of eq. 2.19 from the references of sample k and the plant's Kalman state published
    after sample k-1 (what the controller read), e_int after its update at k."""
    p = loop.plant
    g = p.gains
    q_hat, qd_hat = rec["q_hat"][:-1], rec["qd_meas"][:-1]
    e = rec["q_ref"][1:] - q_hat
    ed = rec["qd_ref"][1:] - qd_hat
    return p.alpha_hat * (rec["qdd_ref"][1:] + g.kp * e + g.kv * ed + g.ki * rec["e_int"][1:]) + p.beta_hat * qd_hat


@pytest.mark.parametrize("path", ["path1", "path2", "path3"])
def test_every_tss_limit_at_every_sample(path):
    loop = QuanserLoop(tss_params={"path": path, **PATH_SETTINGS.get(path, {})})
    rec = loop.run_periods(3, record=RECORD)
    # the plant's voltage is eq. 2.19 on its own state (not a copy of the TSS's prediction) ...
    assert np.allclose(_idc(loop, rec), rec["v_cmd"][1:], rtol=0, atol=1e-9)
    # ... and reached the motors unclipped
    assert np.array_equal(rec["v_applied"], rec["v_cmd"])
    for v in (rec["v_cmd"], rec["v_applied"]):
        assert np.max(np.abs(v)) <= V
        rate = np.abs(np.diff(v, axis=0)) / T
        over = rate > VD
        assert not over.any(), (int(over.sum()), float(rate.max()))
    q = rec["q_ref"]
    fd_v = np.abs(np.diff(q, 1, axis=0)) / T
    fd_a = np.abs(np.diff(q, 2, axis=0)) / T**2
    fd_j = np.abs(np.diff(q, 3, axis=0)) / T**3
    # rounding for the first two differences; the third averages the jerk over three intervals
    assert fd_v.max() <= QD * (1 + 1e-9)
    assert fd_a.max() <= QDD * (1 + 1e-6)
    assert fd_j.max() <= QDDD * (1 + 1e-3)
    # the limits were approached: the test would see a violation
    assert np.abs(np.diff(rec["v_cmd"], axis=0)).max() / T > 0.99 * VD
    assert np.max(rec["q_ref"][:, 0]) - np.min(rec["q_ref"][:, 0]) > 0.5
