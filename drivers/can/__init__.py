"""CAN driver: CANopen CiA 402 drives in cyclic synchronous position (CSP) mode.

Start-up (canopen package for NMT and SDO): NMT pre-operational -> mode of operation 8 (CSP),
interpolation period, RPDO1 = controlword 0x6040 + target position 0x607A and TPDO1 = statusword
0x6041 + position actual value 0x6064 mapped by SDO (PDO disabled while mapping, CiA 301) ->
initial position read by SDO -> NMT operational -> CiA 402 enable sequence (shutdown, switch on,
enable operation) through the PDOs. Each cycle: one RPDO per drive, then SYNC; the drives answer
SYNC with their TPDO, read at the start of the next cycle as the measured joint state.

Faults (bus error on send, missing TPDO for N consecutive cycles, fault bit in a statusword,
EMCY frame) are reported once each through ``poll_faults``; the runtime makes them a safe stop.
A silent drive costs the cycle's feedback wait once: from then on the cycle waits for the drives
that answer and at most 5 ms more for it, so a simulated-time run declares it lost within
``tpdo_timeout_cycles`` cycles instead of stalling 1 s per cycle.

Drive-side watchdogs, written by SDO at start-up: the master produces a heartbeat (COB-ID
700h + ``master_node_id``, state operational) from the cycle itself, and each drive consumes it
(1016h) with ``heartbeat_timeout``; on a loss the drive acts as 6007h (abort connection option)
says, a fault runs the 605Eh fault reaction, a quick stop the 605Ah option with 6085h. A killed
or hung daemon therefore stops the drives within the consumer time.

``request_reset`` (the ``reset`` command) clears latched faults over the next cycles: rising edge
of controlword bit 7, then shutdown -> switch on -> enable operation, with every target position
held at the drive's measured position; the outcome is a ``fault_reset`` or ``fault_reset_failed``
event. ``stop_category: 1`` makes a safe stop a CiA 402 quick stop (the drive brakes on its
605Ah/6085h ramp, then disables); ``reset`` re-enables afterwards.

Bus load (``rtcore check``): bits per cycle of n RPDOs (6 data bytes), one SYNC (0 bytes) and n
TPDOs (6 bytes), standard 11-bit frames with worst-case bit stuffing, over the period.

Modules: ``cia402`` (objects, controlwords, the state machine's next controlword), ``sdo`` (the
drives' start-up configuration), ``settings`` (``CanSettings``), ``bus_load``, ``telemetry`` (the
Zenoh link), ``recovery`` (quick stop, fault reset), ``driver`` (``CanDriver``); the names below
are the package's API.
"""
from __future__ import annotations

from drivers.can.bus_load import BUS_LOAD_REFUSE, BUS_LOAD_WARN, bus_load, check_bus_load, frame_bits
from drivers.can.driver import HEARTBEAT_TIMEOUT, LOCKSTEP_HEARTBEAT_TIMEOUT, STRAGGLER_WAIT_S, CanDriver
from drivers.can.settings import DEFAULT_COUNTS_PER_RAD, CanSettings, JointMapping

__all__ = ["BUS_LOAD_REFUSE", "BUS_LOAD_WARN", "DEFAULT_COUNTS_PER_RAD", "HEARTBEAT_TIMEOUT",
           "LOCKSTEP_HEARTBEAT_TIMEOUT", "STRAGGLER_WAIT_S", "CanDriver", "CanSettings", "JointMapping",
           "bus_load", "check_bus_load", "frame_bits"]
