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


def test_speed_override_slows_the_scaled_time_law(tmp_path):
    """A `speed` command scales the TSS's velocity bound: u advances slower, no rejection."""
    from rtcore.config import load_config_text

    text = default_config_path().read_text()
    u_end = {}
    for factor in (None, 0.5):
        extra = "" if factor is None else f"commands:\n  - {{at: 0.0, cmd: {{type: speed, factor: {factor}}}}}\n"
        cfg = load_config_text(text + "\n" + extra, source="<speed test>")
        rt = Runtime(cfg, driver="none", duration=1.5, record_dir=str(tmp_path / str(factor)), record=True,
                     progress=False)
        s = rt.run().summary
        assert "command_rejected" not in s["events"], s["events"]
        rec = rt.recorder.arrays(cfg.period_ns)
        u = rec["tss_u"]
        k = int(round(1.0 / cfg.period))
        u_end[factor] = float(u[k, 1])
        if factor is not None:
            assert s["blocks"]["joint_tss"]["speed"] == factor
            # the filter's velocity bound for u is the override times psi times the estimate
            assert np.max(u[:k, 2]) <= factor * 1.0 * np.max(rec["tss_bounds"][:k, 1]) + 1e-9
    assert 0.0 < u_end[0.5] < 0.75 * u_end[None], u_end
