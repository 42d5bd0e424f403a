# Quanser two-DoF closed-chain planar robot (seed ch. 2, section 2.5): joint limits of the
# experiments (6 rad/s, 70 rad/s^2, 3e3 rad/s^3). Position range and start are assumptions.
# The pipeline is only the joint jerk filter playing a small program (the embedded default,
# configs/quanser_2r_tss.yaml, runs the TSS with the MuJoCo plant on the same target).
description: Quanser 2R, joint jerk filter program, Zenoh on loopback
target:
  name: quanser_2r
  joints:
    - {name: theta1, position: [-1.5, 1.5], velocity: 6.0, acceleration: 70.0, jerk: 3000.0, initial: 0.0}
    - {name: theta2, position: [-1.5, 1.5], velocity: 6.0, acceleration: 70.0, jerk: 3000.0, initial: 0.0}
period: 0.001
clock: sim
duration: 10.0
pipeline:
  - type: joint_filter
    params:
      bounds_scale: 0.9          # keep a margin below the hard limits the LimitGuard enforces
      loop: true
      waypoints:
        - {q: [0.8, -0.6], dwell: 0.2}                 # time-optimal within the bounds
        - {q: [-0.7, 0.9], duration: 0.8, dwell: 0.2}  # quintic time law, filtered
        - {q: [0.0, 0.0], dwell: 0.3}
driver:
  type: zenoh
  listen: ["tcp/127.0.0.1:7447"]
