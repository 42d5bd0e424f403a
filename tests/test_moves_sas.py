"""A program on the plain SAS (comau_smartsix_sas with a program, the seed's SAS with no hybrid
time-law): move_l, move_c, move_j and move_l each on its path, every limit kept, and every segment
ended, also the first, whose end 4.3 cm above the wrist singular point keeps the SD alarm raised."""
from __future__ import annotations

import pytest

from planners.sas.block import END_WAIT_S
from test_moves import check_program, check_sound, config, run, segments

#: from the config's line start: the seed line to its end (alarm raised there), an arc below it,
#: a joint move, a line
PROGRAM = [
    {"move_l": {"position": [-0.2, 0.83, 1.209726]}},
    {"move_c": {"via": [-0.29, 0.83, 1.12], "position": [-0.2, 0.83, 1.03], "speed": 0.25}},
    {"move_j": {"q": [-1.3, -0.05, -1.6, -1.55, 0.4, 1.55], "speed": 0.5}},
    {"move_l": {"position": [0.1, 0.85, 1.05], "speed": 0.3}},
]


def test_plain_sas_program_ends_every_segment():
    """Catches a segment that never ends where the alarm stays raised at rest (before the block held
    the orientation there, the OM's Φ̂ kept moving at its zero-speed amplitude, Φ̇ never came to rest
    and the program stopped after its first segment), and a hold that leaks into the next segment
    (off its path, or a limit broken: finite differences)."""
    cfg = config("sas", PROGRAM)
    rec, rt = run(cfg, 9.0)
    check_sound(rec)
    worst = check_program(rec, PROGRAM, [0.65, 0.83, 1.209726])
    segs = segments(rec)
    # the first segment ends within the end wait (and the NFS's few cycles to rest) of its line's time
    k0, k_end = segs[0][2], segs[0][3]
    line_time = 0.85 / 0.4 + 0.1                     # 0.85 m at 0.4 m/s, with its jerk-limited ends
    assert (k_end - k0) * cfg.period <= line_time + END_WAIT_S + 0.2, (k0, k_end)
    assert rt.pipeline.status()["sas"]["max_deviation_deg"] < 10.0
    print(f"plain SAS program: max off-path {worst * 1e9:.3g} nm, first segment "
          f"{(k_end - k0) * cfg.period:.3f} s")


#: the first move as above (it ends holding the orientation), then down to 2.5 cm above the singular
#: point and along it: a line the SAS crosses only by tilting (without the tilt joints 4 and 6 leave
#: their limits there)
HELD_THEN_TILT = [
    {"move_l": {"position": [-0.2, 0.83, 1.209726]}},
    {"move_l": {"position": [-0.2, 0.83, 1.191726]}},
    {"move_l": {"position": [0.65, 0.83, 1.191726]}},
]


def test_the_orientation_hold_ends_with_its_segment():
    """Catches a hold that outlives the segment it ended: with Φ̂ = Φ on the next moves the OM
    cannot tilt, and on the 2.5 cm line the EBE LP loses its solution (a path stop, sas_lp_infeasible)."""
    cfg = config("sas", HELD_THEN_TILT)
    rec, rt = run(cfg, 7.0)
    check_sound(rec)
    check_program(rec, HELD_THEN_TILT, [0.65, 0.83, 1.209726])
    assert rt.pipeline.blocks[0].sas.tuning["hold_now"][0] == 0.0


@pytest.mark.parametrize("xe,dy", [(-0.15, 0.0), (-0.15, 1e-15), (-0.15, -1e-6), (-0.15, -1e-4)])
def test_hybrid_line_through_the_singular_point_whatever_the_rounding(xe, dy):
    """One move_l of the moves config (the hybrid) from its start through the wrist singular point
    to x = -0.15, its end as given and moved by 1e-15 to 1e-4 m: on the line, every limit kept, no
    joint-space stop. Before the EBE bounded the drift's response to Φ̇ (sas.drift_response) the
    moved ends failed: near q4 = 0 the LP handed out a wide box in β (cheap for joints 4 and 6),
    the NFS took Φ̈β = -90 rad/s² for one cycle, and q̈₀ of joint 4 moved by 33 rad/s² in that
    period, beyond the EBE's one-step model: the guard's velocity-step check refused the sample
    (docs/sas.md, "The drift's response to Φ̇")."""
    program = [{"move_l": {"position": [xe, 0.83 + dy, 1.166726]}}]
    rec, _ = run(config("moves", program), 3.5)
    check_sound(rec)
    check_program(rec, program, [0.25, 0.83, 1.166726])


def test_the_speed_override_scales_a_joint_move_also_while_it_moves():
    """``speed`` 0.5 during a move_j at half the joint velocity limits (the moves config, ±10
    rad/s, the 0.97 margin): from 50 ms after the command on, no joint faster than a quarter of
    its limit (2.425 rad/s by finite differences), and the move still ends at its q. Catches an
    override that a joint move ignores (it would reach 4.85 rad/s), or one applied only at the
    next move's start."""
    import numpy as np

    q1 = [-0.2, 0.4, -1.0, -0.5, 1.0, 0.5]
    program = [{"move_j": {"q": q1, "speed": 0.5}}]
    rec, _ = run(config("moves", program, [(0.1, {"type": "speed", "factor": 0.5})]), 4.0)
    check_sound(rec)
    T = 0.002
    v = np.abs(np.diff(rec["q_ref"], axis=0)) / T
    assert v[:int(0.1 / T)].max() > 2.6, v[:int(0.1 / T)].max()        # faster before the override
    assert v[int(0.15 / T):].max() <= 0.25 * 10.0 * 0.97 + 1e-6, v[int(0.15 / T):].max()
    assert np.abs(rec["q_ref"][-1] - q1).max() < 1e-9
