# Quanser two-DoF closed-chain robot, seed chapter 2: Path 1 (eq. 2.37) scaled online by the
# joint-space TSS in closed loop with the MuJoCo plant (IDC + Kalman), references on Zenoh.
# Limits of seed §2.5: 6 rad/s, 70 rad/s^2, 3000 rad/s^3, 5 V, 35 V/s.
# alpha_hat / beta_hat: identified by benchmarks/identify_quanser.py (least squares on a
# simulated closed-loop run, as the seed did on the hardware); see docs/quanser.md.
target:
  name: quanser_2r
  joints:
    - {name: theta1, position: [-1.2, 1.2], velocity: 6.0, acceleration: 70.0, jerk: 3000.0, initial: 0.5759586531581288}
    - {name: theta2, position: [-1.2, 1.2], velocity: 6.0, acceleration: 70.0, jerk: 3000.0, initial: 0.05235987755982989}
period: 0.001
clock: sim
# paced runs (--realtime) spin the whole period instead of sleeping: on this class of machine a
# sleeping core comes back cold (compute p50 37 -> 180-250 us), and 60 s at 1 kHz then overruns
# ~600 times; spinning: 3 overruns, compute p99 283 us. Costs one busy core.
scheduler: {margin: 0.001}
pipeline:
  - type: joint_tss
    params:
      path: path1
      time_law: {kind: bump, cycle_period: 2.0, move_time: 1.0}  # 1 rev in 1 s, peak 2/s: unfeasible
      voltage_limit: 5.0
      voltage_rate_limit: 35.0
      alpha_hat: 0.0180788
      beta_hat: 0.612516
      omega_c: 25.0                                    # must equal the plant controller's
      thresholds: {S_bar: 15.0, U_bar: 300.0, U_tilde: 20.0}  # seed: U_bar 500, see docs/quanser.md
      local_scaling: true
      global_scaling: true
      psi0: 0.35                                       # psi settles at 0.41 (Path 1), see docs/quanser.md
      pi: {kp: 0.01, ki: 0.02}
plant:
  type: quanser_mujoco
  params:
    alpha_hat: 0.0180788
    beta_hat: 0.612516
    omega_c: 25.0
    v_saturation: 5.0
    voltage_rate_limit: 35.0                            # counted for the run summary only
    encoder_counts: 4096
    encoder_noise_std: 0.0
    kalman_disturbance_psd: 100.0
    seed: 0
# ROS 2 (rmw_zenoh, domain 0): sensor_msgs/JointState on /quanser_2r/joint_states (reference) and
# /quanser_2r/joint_states_measured (plant) at 100 Hz (every 10th cycle). Every cycle (every: 1)
# adds ~40 us p50 to a cycle on this 2-core machine (Zenoh's I/O threads), every 10th +3 us:
# benchmarks/ros2_bench.py. The full-rate stream is rtcore/quanser_2r/joint_ref.
driver: {type: zenoh, listen: ["tcp/127.0.0.1:7447"], ros2: {domain: 0, every: 10}}
