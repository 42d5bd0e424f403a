# Comau Smart SiX 6-1.4: seed §3.4 line (1.8 cm above the model's wrist singular point),
# traversed back and forth by the JC-TSS with a 0.5 s dwell at each end, closed loop with MuJoCo.
# Singular point of this model (approach +y): (0, 0.83, 1.166726) -> line at z = 1.184726 (docs/comau.md).
target:
  name: comau_smartsix
  joints:                        # initial = IK of the path start (the block checks it)
    - {name: joint_1, position: [-2.967060, 2.967060], velocity: 10.0, acceleration: 100.0, jerk: 4000.0, initial: -1.242935869}
    - {name: joint_2, position: [-1.483530, 2.705260], velocity: 10.0, acceleration: 100.0, jerk: 4000.0, initial: -0.029706221}
    - {name: joint_3, position: [-2.967060, 2.967060], velocity: 10.0, acceleration: 100.0, jerk: 4000.0, initial: -1.577286065}
    - {name: joint_4, position: [-3.665191, 3.665191], velocity: 7.5, acceleration: 100.0, jerk: 4000.0, initial: -1.502651675}
    - {name: joint_5, position: [-2.268928, 2.268928], velocity: 10.0, acceleration: 100.0, jerk: 4000.0, initial: 0.328651839}
    - {name: joint_6, position: [-12.566371, 12.566371], velocity: 9.0, acceleration: 100.0, jerk: 4000.0, initial: 1.498811162}
period: 0.002
clock: realtime
# spin the whole 2 ms period instead of sleeping to 0.5 ms before the deadline: a core that sleeps
# comes back with cold caches (compute p50 ~4x, p99 ~2x here; docs/runtime.md); no SCHED_FIFO
# priority with it (the kernel's RT throttling stops a task that never sleeps)
scheduler: {margin: 0.002}
pipeline:
  - type: cartesian_tss
    params:
      mode: jerk                      # jerk = JC-TSS, accel = AC-TSS, none = nominal time-law
      path:
        segments:
          - line: {start: [0.25, 0.83, 1.184726], end: [-0.25, 0.83, 1.184726]}
        orientation: {approach: [0.0, 1.0, 0.0], x_axis: [0.0, 0.0, -1.0]}
      q_seed: [-1.243, -0.030, -1.577, -1.503, 0.329, 1.499]
      cartesian_limits:               # seed Table 3.2
        velocity: [0.4, 0.4, 0.4, 10.0, 10.0, 10.0]
        acceleration: [5.0, 5.0, 5.0, 100.0, 100.0, 100.0]
        jerk: [400.0, 400.0, 400.0, 1000.0, 1000.0, 1000.0]
      longitudinal_limits: {velocity: 0.4, acceleration: 15.0, jerk: 1000.0}   # seed §3.4
      singularity: {joint: 5, q_bar: 0.1, v_R: 0.4}                           # eqs. 3.48-3.49
      margin: 0.97                    # estimator safety factor on joint/Cartesian limits
      time_law: {type: cycle, dwell: 0.5}
plant:
  type: comau_mujoco
  params:
    bandwidth_hz: [6.0, 6.0, 6.0, 10.0, 10.0, 10.0]
    damping_ratio: 1.0
driver:
  type: zenoh
  listen: ["tcp/127.0.0.1:7447"]
