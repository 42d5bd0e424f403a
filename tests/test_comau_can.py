"""The Comau JC-TSS line over CANopen CiA 402 to six emulated drives on the virtual bus."""
from pathlib import Path

import numpy as np

from rtcore.config import load_config
from rtcore.runtime import Runtime

CONFIG = Path(__file__).resolve().parent.parent / "configs" / "comau_smartsix_tss_can.yaml"


def test_comau_tss_over_can_follows_the_references(tmp_path):
    cfg = load_config(CONFIG)
    rt = Runtime(cfg, duration=1.2, record_dir=str(tmp_path), record=True, progress=False)
    s = rt.run().summary
    assert s["fault"] is None, s
    assert s["guard"]["violations"] == 0, s["guard"]
    rec = rt.recorder.arrays(cfg.period_ns)
    q_ref, q_meas = rec["q_ref"], rec["q_meas"]
    assert np.ptp(q_ref[:, 0]) > 0.05, "the line must move joint 1"
    # CSP: the drives report the previous cycle's target, quantised to their counts (read from
    # the config: each joint's counts_per_rad)
    counts = np.array([float(j["counts_per_rad"]) for j in cfg.driver_params["joints"]])
    err = np.abs(q_meas[2:] - q_ref[1:-1])
    assert np.all(err.max(axis=0) <= 1.0 / counts), err.max(axis=0)
