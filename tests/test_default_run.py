"""The embedded default (`make run`): the Quanser TSS in closed loop must run without the
LimitGuard ever refusing a reference, and every published sample within the hard limits."""
import numpy as np

from rtcore.config import default_config_path, load_config
from rtcore.runtime import Runtime


def test_default_config_runs_without_guard_stop(tmp_path):
    cfg = load_config(default_config_path())
    rt = Runtime(cfg, driver="none", duration=3.0, record_dir=str(tmp_path), record=True, progress=False)
    result = rt.run()
    s = result.summary
    assert s["guard"]["violations"] == 0, s["guard"]
    assert s["exit"] == "duration"
    tss = s["blocks"]["joint_tss"]
    assert 0.1 <= tss["psi"] <= 1.0
    plant = s["blocks"]["quanser_plant"]
    assert plant["nonfinite_refs"] == 0
    assert plant["v_cmd_peak"] <= 5.0 + 1e-9
    # every published sample, checked independently of the guard
    rec = rt.recorder.arrays(cfg.period_ns)
    tg = cfg.target
    tol = 1e-9
    for name, lo, hi in (("q_ref", tg.position_min, tg.position_max), ("qd_ref", tg.velocity_min, tg.velocity_max),
                         ("qdd_ref", tg.acceleration_min, tg.acceleration_max)):
        x = rec[name]
        assert x.shape[0] >= 2900
        assert np.all(np.isfinite(x))
        assert np.all(x >= lo - tol * np.abs(lo)) and np.all(x <= hi + tol * np.abs(hi)), name
    jerk = np.diff(rec["qdd_ref"], axis=0) / cfg.period
    assert np.all(jerk >= tg.jerk_min * (1 + tol)) and np.all(jerk <= tg.jerk_max * (1 + tol))
