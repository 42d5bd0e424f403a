"""The Cartesian TSS's IK warm start (planners/tss/cartesian_path.py, ``_solve_ik``): the last
sample's q predicted along the path, chord steps with its factored Jacobian, Newton when they do
not converge, and nothing predicted from a sample that is not the last one solved."""
import importlib.util
from pathlib import Path as FsPath

import numpy as np
import pinocchio as pin
import pytest

from planners.tss.cartesian_tss import CartesianTSS, ScalingLimits
from planners.tss.path_check import check_path

ROOT = FsPath(__file__).resolve().parent.parent
_spec = importlib.util.spec_from_file_location("comau_experiments", ROOT / "benchmarks" / "comau_experiments.py")
X = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(X)
URDF = ROOT / "sim_backends" / "models" / "comau_smartsix.urdf"


@pytest.fixture(scope="module")
def setting():
    kin, p_sing, _q_sing, q_seed = X.setup()
    path = X.seed_line(p_sing)
    return kin, path, check_path(kin, path, q_seed)


def _flange(model, data, fid, q):
    """The flange position by pinocchio (not the planner's chain)."""
    pin.framesForwardKinematics(model, data, np.asarray(q, dtype=float))
    return data.oMf[fid].translation.copy()


def _tss(setting):
    kin, path, chk = setting
    tss = CartesianTSS(kin, path, ScalingLimits.table_3_2(), X.PERIOD, mode="jerk", check=chk)
    tss.reset(0.0)
    return tss, path


def _pinocchio():
    model = pin.buildModelFromUrdf(str(URDF))
    return model, model.createData(), model.getFrameId("flange")


def test_every_sample_is_the_path_point_by_an_independent_fk(setting):
    """A prediction or a chord step that returned before converging (or converged on another
    branch) would put the published q off the path: checked by pinocchio at every sample."""
    tss, path = _tss(setting)
    model, data, fid = _pinocchio()
    off = 0.0
    for _ in range(900):
        s = float(tss.state["s"][0])     # the published q is the sample's, at s before the step
        assert tss.step(path.length) == 0
        p_path, *_ = path.evaluate(s)
        off = max(off, float(np.linalg.norm(_flange(model, data, fid, tss.q_ref) - p_path)))
    assert float(tss.state["s"][0]) > 0.5 * path.length
    assert off <= 1e-9, f"flange {off:.3g} m off the path"


def test_a_wrong_kept_jacobian_falls_back_to_newton(setting):
    """The chord steps use the last sample's factors as given: with factors that are not J's
    (here of 1000 I) they cannot converge, and the sample must still be solved (by Newton) —
    a fallback that kept the chord's last iterate would publish a q off the path."""
    tss, path = _tss(setting)
    model, data, fid = _pinocchio()
    for _ in range(300):
        assert tss.step(path.length) == 0
    sample = tss.sample
    sample["LU"][0] = 1000.0 * np.eye(6)
    sample["piv"][0] = np.arange(6)
    s = float(tss.state["s"][0])
    assert tss.step(path.length) == 0
    p_path, *_ = path.evaluate(s)
    assert np.linalg.norm(_flange(model, data, fid, tss.q_ref) - p_path) <= 1e-9


def test_nothing_is_predicted_from_a_sample_that_was_not_the_last_solved(setting):
    """After a reset far along the path the last sample's q, a, b and Jacobian belong to another
    point: predicting from them (a reset that left s_at, a q check that was skipped) would start
    the IK 0.5 m away, where Newton's step guard refuses it (IK_FAILED)."""
    tss, path = _tss(setting)
    for _ in range(200):
        assert tss.step(path.length) == 0
    for s0 in (0.6 * path.length, 0.1 * path.length, 0.6 * path.length):
        tss.reset(s0)
        assert np.isnan(tss.sample["s_at"][0])
        assert tss.step(path.length) == 0
        assert tss.sample["s_at"][0] == pytest.approx(s0, abs=1e-6)
