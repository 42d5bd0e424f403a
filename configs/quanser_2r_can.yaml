# The Quanser 2R program over CANopen CiA 402 (CSP): on python-can's in-process `virtual` bus
# with emulated drives, or on SocketCAN (interface: socketcan, channel: vcan0 / can0) with
# `python -m sim_backends.can_drives` or real drives on the other side. Bus load at 1 kHz for
# two drives on 1 Mbit/s: ~52 % worst case (see `rtcore check`).
description: Quanser 2R over CAN (CiA 402 CSP), emulated drives on the virtual bus
target:
  name: quanser_2r
  joints:
    - {name: theta1, position: [-1.5, 1.5], velocity: 6.0, acceleration: 70.0, jerk: 3000.0, initial: 0.0}
    - {name: theta2, position: [-1.5, 1.5], velocity: 6.0, acceleration: 70.0, jerk: 3000.0, initial: 0.0}
period: 0.001
clock: sim
duration: 5.0
pipeline:
  - type: joint_filter
    params:
      bounds_scale: 0.9
      waypoints:
        - {q: [0.8, -0.6], dwell: 0.2}
        - {q: [-0.7, 0.9], duration: 0.8, dwell: 0.2}
        - {q: [0.0, 0.0], dwell: 0.3}
driver:
  type: can
  interface: virtual
  channel: rtcore_quanser
  bitrate: 1000000
  emulated_drives: true
  joints:
    - {node_id: 1, counts_per_rad: 166886.05, offset: 0, direction: 1}
    - {node_id: 2, counts_per_rad: 166886.05, offset: 0, direction: -1}
  tpdo_timeout_cycles: 5
  # drive-side watchdogs and reactions (docs/runtime.md): the drives watch the master's heartbeat
  # and fault (6007h = 1, then the 605Eh quick-stop ramp) if the daemon dies or hangs
  heartbeat_period: 0.05
  # heartbeat_timeout: 0.3  (the default; 2 s in an unpaced simulation, where wall-clock gaps mean nothing)
  abort_connection: 1
  fault_reaction: 2
  stop_category: 2          # 1: a safe stop is a CiA 402 quick stop (605Ah), then the drives disable
  telemetry: {listen: ["tcp/127.0.0.1:7447"]}
