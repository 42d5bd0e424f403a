# Comau Smart SiX 6-1.4: the joint jerk filter on all six axes at 2 ms.
# Position and velocity limits are rounded from the public Smart SiX data sheet (axis ranges
# +-170, -85..+155, -170..0 (+0.2 rad margin), +-210, +-130 deg; axis 6 (+-2700 deg) restricted to
# +-2 pi here; speeds 140, 160, 170, 450, 375, 550 deg/s); acceleration and jerk limits are assumptions.
description: Comau Smart SiX, joint jerk filter program, Zenoh on loopback
target:
  name: comau_smartsix
  joints:
    - {name: q1, position: [-2.96, 2.96], velocity: 2.44, acceleration: 10.0, jerk: 100.0}
    - {name: q2, position: [-1.48, 2.70], velocity: 2.79, acceleration: 10.0, jerk: 100.0}
    - {name: q3, position: [-2.96, 0.20], velocity: 2.96, acceleration: 10.0, jerk: 100.0}
    - {name: q4, position: [-3.66, 3.66], velocity: 7.85, acceleration: 20.0, jerk: 200.0}
    - {name: q5, position: [-2.26, 2.26], velocity: 6.54, acceleration: 20.0, jerk: 200.0}
    - {name: q6, position: [-6.28, 6.28], velocity: 9.59, acceleration: 20.0, jerk: 200.0}
period: 0.002
clock: sim
duration: 12.0
pipeline:
  - type: joint_filter
    params:
      bounds_scale: 0.9
      waypoints:
        - {q: [0.5, 0.3, -0.8, 1.0, 0.6, 1.5], dwell: 0.5}
        - {q: [-0.5, 0.6, -1.2, -1.0, -0.6, -1.5], duration: 3.0, dwell: 0.5}
        - {q: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0], dwell: 0.5}
driver:
  type: zenoh
  listen: ["tcp/127.0.0.1:7447"]
