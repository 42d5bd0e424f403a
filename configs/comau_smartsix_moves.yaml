# Comau Smart SiX 6-1.4: commanded moves (move_l, move_c, move_j; docs/motion-server.md "Cartesian
# moves") executed by the hybrid SAS + TSS, the target, limits and tuning of comau_smartsix_hybrid.yaml.
# The demo program's first move_l crosses the model's wrist singular point (0, 0.83, 1.166726) at
# 0.4 m/s (the orientation deviates by at most 6 degrees and returns); then an arc, a line with a
# re-orientation and a joint move back to the start. More moves: `rtcore send comau_smartsix
# '{"type": "move_l", "position": [0.2, 0.83, 1.1]}'` or `rtcore run CONFIG --program FILE`.
target:
  name: comau_smartsix
  joints:                        # initial = IK of the path start (the block checks it)
    - {name: joint_1, position: [-2.967060, 2.967060], velocity: 10.0, acceleration: 100.0, jerk: 100000.0, initial: -1.242935869}
    - {name: joint_2, position: [-1.483530, 2.705260], velocity: 10.0, acceleration: 100.0, jerk: 100000.0, initial: -0.036092925}
    - {name: joint_3, position: [-2.967060, 2.967060], velocity: 10.0, acceleration: 100.0, jerk: 100000.0, initial: -1.611353158}
    - {name: joint_4, position: [-3.665191, 3.665191], velocity: 10.0, acceleration: 100.0, jerk: 100000.0, initial: -1.583919414}
    - {name: joint_5, position: [-2.268928, 2.268928], velocity: 10.0, acceleration: 100.0, jerk: 100000.0, initial: 0.327889749}
    - {name: joint_6, position: [-12.566371, 12.566371], velocity: 10.0, acceleration: 100.0, jerk: 100000.0, initial: 1.584657811}
period: 0.002
clock: realtime
# spin the whole 2 ms period instead of sleeping to 0.5 ms before the deadline: a core that sleeps
# comes back with cold caches (compute p50 ~4x, p99 ~2x here; docs/runtime.md); no SCHED_FIFO
# priority with it (the kernel's RT throttling stops a task that never sleeps)
scheduler: {margin: 0.002}
pipeline:
  - type: sas
    params:
      path:                     # with a program: the robot starts at rest at this path's start
        segments:
          - line: {start: [0.25, 0.83, 1.166726], end: [0.2, 0.83, 1.166726]}
        orientation: {approach: [0.0, 1.0, 0.0], x_axis: [0.0, 0.0, -1.0]}
      q_seed: [-1.243, -0.036, -1.611, -1.584, 0.328, 1.585]
      program:                  # executed from the start, each move from rest to rest
        - move_l: {position: [-0.25, 0.83, 1.166726]}          # through the wrist singular point
        - move_c: {via: [-0.32, 0.83, 1.08], position: [-0.25, 0.83, 0.99], speed: 0.25}
        - move_l: {position: [-0.4, 0.7, 1.05], orientation: {approach: [0.0, 1.0, -0.2], x_axis: [0.0, 0.0, -1.0]}, speed: 0.3}
        - move_j: {q: [-1.242935869, -0.036092925, -1.611353158, -1.583919414, 0.327889749, 1.584657811], speed: 0.5}
      longitudinal_limits: {velocity: 0.4, acceleration: 15.0, jerk: 1000.0}
      sas: {a_bar: 20.0, b_bar: 7.5, lambda1: 0.0038888889, lambda2: 0.00011111111, r: 0.001, k: 10.0, hold: 0.25}
      hybrid: {max_deviation_deg: 6.0}
      margin: 0.97
plant:
  type: comau_mujoco
  params:
    bandwidth_hz: [6.0, 6.0, 6.0, 10.0, 10.0, 10.0]
    damping_ratio: 1.0
driver:
  type: zenoh
  listen: ["tcp/127.0.0.1:7447"]
