# Quanser two-DoF closed-chain robot following a setpoint stream (docs/motion-server.md): any
# rough reference (steps, noise, a JointTrajectory) arriving on rtcore/quanser_2r/setpoint,
# /quanser_2r/joint_trajectory or /quanser_2r/position_commands is pursued by the chapter-1
# jerk-limited filter within the limits of seed §2.5; the MuJoCo plant (IDC + Kalman) closes the
# loop. A stream silent for 0.1 s brings the robot to rest. Demo sender:
#   .venv/bin/python benchmarks/stream_demo.py --robot quanser_2r     (a 20 Hz square wave)
target:
  name: quanser_2r
  joints:
    - {name: theta1, position: [-1.2, 1.2], velocity: 6.0, acceleration: 70.0, jerk: 3000.0, initial: 0.5759586531581288}
    - {name: theta2, position: [-1.2, 1.2], velocity: 6.0, acceleration: 70.0, jerk: 3000.0, initial: 0.05235987755982989}
period: 0.001
clock: realtime
scheduler: {margin: 0.001}
pipeline:
  - type: joint_stream
    params:
      timeout: 0.1            # s without a setpoint: brought to rest
      out_of_range: reject    # a setpoint beyond the position limits is dropped and reported (or: clip)
      bounds_scale: 0.9
plant:
  type: quanser_mujoco
  params:
    alpha_hat: 0.0180788
    beta_hat: 0.612516
    omega_c: 25.0
    v_saturation: 5.0
    voltage_rate_limit: 35.0
    encoder_counts: 4096
    encoder_noise_std: 0.0
    kalman_disturbance_psd: 100.0
    seed: 0
driver: {type: zenoh, listen: ["tcp/127.0.0.1:7447"], ros2: {domain: 0, every: 10}}
