"""OSQP cross-check worker: agrees with the EBE's λ off the loop, reports a disagreement as an event."""
import time

import pytest

from planners.sas.cross_check import OSQPCrossCheck
from planners.sas.cycle import sas_finish, sas_prepare
from planners.sas.equivalent_bounds import N_ROWS, N_VARS
from planners.sas.solver import OPTIMAL
from tests.sas_helpers import make_sas
from planners.records import view


def _wait(cc, n, timeout=15.0):
    t0 = time.monotonic()
    while cc.status()["checked"] < n and time.monotonic() - t0 < timeout:
        time.sleep(0.01)
    assert cc.status()["checked"] >= n, "the worker did not finish in time"


def test_osqp_agrees_with_the_lp_and_flags_a_wrong_lambda():
    sas = make_sas(0.025)
    st, lp = view(sas.st), view(sas.lp)
    st.target[0] = sas.path.length
    cc = OSQPCrossCheck(N_VARS, N_ROWS, every=1, tolerance=1e-3)
    try:
        checked = 0
        for k in range(900):
            sas_prepare(sas.chain, sas.P, sas.tuning, sas.limits, sas.st, sas.sc, sas.lp)
            status = sas.solver.solve(lp.c, lp.A, lp.b)
            lp.x[:] = sas.solver.x
            sas_finish(sas.tuning, sas.ll, sas.true_limits, sas.st, sas.sc, sas.lp, status == OPTIMAL)
            if k in (300, 600, 850) and status == OPTIMAL:
                cc.offer(k, lp.c, lp.A, lp.b, float(lp.c @ lp.x))
                checked += 1
                _wait(cc, checked)
        assert checked == 3
        st_cc = cc.status()
        assert st_cc["failed"] == 0 and st_cc["max_disagreement"] < 1e-4
        assert cc.drain() == []
        # a wrong λ (as a broken solver would report) becomes an event
        cc.offer(900, lp.c, lp.A, lp.b, float(lp.c @ lp.x) * 1.5 + 1.0)
        _wait(cc, checked + 1)
        ev = cc.drain()
        assert len(ev) == 1 and ev[0]["type"] == "sas_cross_check" and ev[0]["disagreement"] > 1e-3
    finally:
        cc.close()


def test_every_must_be_positive():
    with pytest.raises(ValueError, match="every"):
        OSQPCrossCheck(N_VARS, N_ROWS, every=0)
