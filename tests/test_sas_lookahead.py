"""The hybrid's look-ahead direction score (planners.sas.lookahead, module doc):

    score(d̂) = min_i [ j_i + ∇_Φ j_i · (c d̂ − Φ) ],   i = 0 … K (poses whose IK succeeded),

with c the probe amplitude ``PROBE_AMPLITUDE`` (not the OM's capped amplitude: the module doc
says why). Recomputed here in numpy from the look-ahead's own j_i and ∇j_i at a pose on the
singular line where the alarm is on, for two caps of the OM: the scores follow the formula with
the probe and do not move with the cap; the direction taken is the best score.
"""
from __future__ import annotations

import math

import numpy as np

from planners.records import view
from planners.sas.hybrid import hybrid_prepare
from planners.sas.lookahead import PROBE_AMPLITUDE
from tests.sas_helpers import PERIOD, make_sas, scan_line


def _alarmed_hybrid():
    line = scan_line(0.0, 0.0)  # through the singular point
    sas = make_sas(path=line, solver="custom", hybrid={"max_deviation_deg": 6.0})
    sas.set_programmed_speed(0.4)
    sas.state.target[0] = line.length
    for _ in range(int(2.0 / PERIOD)):
        sas.step()
        if sas.state.alarm[0] > 0 and sas.state.direction[0] >= 0:
            return sas
    raise AssertionError("the alarm never came on along the singular line")


def test_scores_follow_the_formula_at_the_probe_amplitude():
    sas = _alarmed_hybrid()
    tun, sc, la, st = view(sas.tuning), view(sas.sc), view(sas.la), sas.state
    c = PROBE_AMPLITUDE
    for cap in (math.radians(0.5), math.radians(6.0)):
        tun.max_dev = cap
        status = hybrid_prepare(sas.chain, sas.P, sas.tuning, sas.limits, sas.hybrid, sas.st, sas.sc, sas.lp, sas.la)
        assert status == 0
        valid = la.j >= 0.0
        assert valid.sum() >= 2  # the current pose and at least one ahead
        expected = np.array([min(la.j[i] + la.grad[i, :3] @ (c * d - st.phi[:3])
                                 for i in range(len(la.j)) if valid[i]) for d in sc.dirs])
        np.testing.assert_allclose(sc.scores, expected, rtol=0, atol=1e-12)
        assert int(st.direction[0]) == int(np.argmax(expected))
