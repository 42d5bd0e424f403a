# The Quanser 2R program behind mutual TLS and Zenoh access control: only the "operator"
# identity may put on rtcore/quanser_2r/cmd, "viewer" and "operator" read joint_ref, status and
# events. Make the TEST-ONLY certificates first (python configs/zenoh/make_test_certs.py), then
#   rtcore run configs/quanser_2r_secure.yaml --realtime
#   rtcore echo quanser_2r --zenoh-config configs/zenoh/viewer.json5
#   rtcore send quanser_2r '{"type": "stop"}' --zenoh-config configs/zenoh/operator.json5
# See docs/security.md.
description: Quanser 2R, joint jerk filter program, Zenoh over mutual TLS with access control
target:
  name: quanser_2r
  joints:
    - {name: theta1, position: [-1.5, 1.5], velocity: 6.0, acceleration: 70.0, jerk: 3000.0, initial: 0.0}
    - {name: theta2, position: [-1.5, 1.5], velocity: 6.0, acceleration: 70.0, jerk: 3000.0, initial: 0.0}
period: 0.001
clock: sim
pipeline:
  - type: joint_filter
    params:
      bounds_scale: 0.9
      loop: true
      waypoints:
        - {q: [0.8, -0.6], dwell: 0.2}
        - {q: [-0.7, 0.9], duration: 0.8, dwell: 0.2}
        - {q: [0.0, 0.0], dwell: 0.3}
driver:
  type: zenoh
  config_file: zenoh/daemon.json5   # relative to this file; its endpoints (tls/...) stand
restart: {tolerance: 0.02}
