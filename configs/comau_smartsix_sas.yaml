# Comau Smart SiX 6-1.4: seed §4.5 first test with the Singularity Avoidance System (seed ch. 4).
# The line y = 0.83 from x = 0.65 to x = -0.2 runs 4.3 cm above the MODEL's wrist singular point
# (0, 0.83, 1.166726) -> z = 1.209726 (docs/comau.md, docs/sas.md), at 0.4 m/s, constant tool
# orientation (approach +y), back and forth with a 0.5 s dwell, closed loop with MuJoCo at 2 ms.
# Joint limits of seed §4.5: +-10 rad/s, +-100 rad/s^2. The SAS bounds velocity and acceleration
# only (its NFS is second order, so the joint acceleration may step from one sample to the next):
# the jerk limit is set to 2 * 100 rad/s^2 / 2 ms = 1e5 rad/s^3, so the LimitGuard's jerk check
# admits any step between two admissible accelerations and still checks everything else.
target:
  name: comau_smartsix
  joints:                        # initial = IK of the path start (the block checks it)
    - {name: joint_1, position: [-2.967060, 2.967060], velocity: 10.0, acceleration: 100.0, jerk: 100000.0, initial: -0.846693130}
    - {name: joint_2, position: [-1.483530, 2.705260], velocity: 10.0, acceleration: 100.0, jerk: 100000.0, initial: 0.353454550}
    - {name: joint_3, position: [-2.967060, 2.967060], velocity: 10.0, acceleration: 100.0, jerk: 100000.0, initial: -1.097866590}
    - {name: joint_4, position: [-3.665191, 3.665191], velocity: 10.0, acceleration: 100.0, jerk: 100000.0, initial: -1.436825930}
    - {name: joint_5, position: [-2.268928, 2.268928], velocity: 10.0, acceleration: 100.0, jerk: 100000.0, initial: 0.732127770}
    - {name: joint_6, position: [-12.566371, 12.566371], velocity: 10.0, acceleration: 100.0, jerk: 100000.0, initial: 1.391528910}
period: 0.002
clock: realtime
# spin the whole 2 ms period instead of sleeping to 0.5 ms before the deadline: a core that sleeps
# comes back with cold caches (compute p50 ~4x, p99 ~2x here; docs/runtime.md); no SCHED_FIFO
# priority with it (the kernel's RT throttling stops a task that never sleeps)
scheduler: {margin: 0.002}
pipeline:
  - type: sas
    params:
      path:
        segments:
          - line: {start: [0.65, 0.83, 1.209726], end: [-0.2, 0.83, 1.209726]}
        orientation: {approach: [0.0, 1.0, 0.0], x_axis: [0.0, 0.0, -1.0]}
      q_seed: [-0.847, 0.353, -1.098, -1.437, 0.732, 1.392]
      time_law: {type: cycle, dwell: 0.5}
      longitudinal_limits: {velocity: 0.4, acceleration: 15.0, jerk: 1000.0}
      sas: {a_bar: 20.0, b_bar: 7.5, lambda1: 0.0058333333, lambda2: 0.00016666667, r: 0.001, k: 10.0, hold: 0.25}
      margin: 0.97                  # EBE safety factor on the joint limits (the checks use the full ones)
      cross_check: {solver: osqp, every: 250}
plant:
  type: comau_mujoco
  params:
    bandwidth_hz: [6.0, 6.0, 6.0, 10.0, 10.0, 10.0]
    damping_ratio: 1.0
driver:
  type: zenoh
  listen: ["tcp/127.0.0.1:7447"]
