"""A run record as MCAP (Foxglove, PlotJuggler) and as CSV.

Channels of ``record.mcap``; log and publish times (:func:`log_time_ns`) are the wall-clock times
of the cycles for a paced or real-time run (the record's ``wall_start_ns`` plus k periods), so a
record lines up with other bags; a lockstep simulation keeps sample time from 0 (its cycles have
no wall-clock time), and the same record always gives the same file. The metadata ``time_base``
says which:

- ``/<robot>/joint_states``: ``sensor_msgs/msg/JointState`` (ros2msg schema, CDR), the published
  reference: joint names, position, velocity; one message per cycle;
- ``/<robot>/joint_states_measured``: the measured state, when something measured it (a plant or
  drives; without either the runtime copies the reference and the channel is left out);
- ``/<robot>/signals/<name>``: every other recorded signal (TSS time law and bounds, ψ, plant
  signals, qdd_ref ...) as a ROS 2 message ``rtcore_msgs/msg/<Name>`` whose ros2msg schema (in
  the file) has one named float64 field per column, so a plot names ``u_dot`` or ``theta1``;
- ``/<robot>/events``: the run's events; ``/<robot>/status``: 10 Hz flags and timing; both JSON,
  without a schema (schema id 0): a ``jsonschema`` schema makes ROS bag readers (rosbags) refuse
  the whole file, and Foxglove / PlotJuggler read schemaless JSON;
- metadata ``rtcore``: the record's meta (robot, period, config hash ...).

ROS 2 messages go through ``mcap_ros2``'s writer (its CDR encoder, from the schema text rosbags
generates for JointState); the JSON channels share the file through that writer's MCAP writer.
"""
from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from rtcore.recording import load_record


def log_time_ns(paced: bool, wall_start_ns: int | None, k: int, period_ns: int) -> int:
    """The log time of cycle k: its wall-clock time in a paced run, sample time otherwise."""
    base = wall_start_ns if paced and wall_start_ns is not None else 0
    return int(base) + k * period_ns


def time_base(meta: dict) -> str:
    if meta.get("paced") and meta.get("wall_start_ns") is not None:
        return "wall clock: cycle k at wall_start_ns + k periods (a paced run)"
    return "sample time from 0: a lockstep simulation has no wall-clock time"

JOINT_STATE = "sensor_msgs/msg/JointState"
STATUS_EVERY_S = 0.1
_KIN = ("sdot", "sddot", "sdddot")
# columns of the joint TSS bound signal, in the order of planners.tss.joint_block's B_* constants
_TSS_BOUNDS_20 = ([f"{d}_{m}_raw" for d in _KIN for m in ("min", "max")]
                  + [f"{d}_{m}" for d in _KIN for m in ("min", "max")] + ["infeasible", "local_cut"]
                  + [f"{d}_{m}_kinematic" for d in _KIN for m in ("min", "max")])
COLUMNS = {
    ("tss_u", 5): ["u_d", "u", "u_dot", "u_ddot", "u_dddot"],
    ("tss_bounds", 20): _TSS_BOUNDS_20,
    ("tss_state", 3): ["s", "s_dot", "s_ddot"],
    ("tss_psi", 1): ["psi"],
    ("scaling", 1): ["scaling"],
    ("flags", 1): ["flags"],
    ("ee_pos", 2): ["x", "y"],
    ("ee_pos", 3): ["x", "y", "z"],
    ("tcp_ref", 3): ["x", "y", "z"],
    ("tcp_meas", 3): ["x", "y", "z"],
}


def column_names(signal: str, width: int, joints: list[str]) -> list[str]:
    """Names of a signal's columns: known layouts, the joint names for n-wide signals, else 0..m-1."""
    if (signal, width) in COLUMNS:
        return COLUMNS[(signal, width)]
    if width == len(joints):
        return list(joints)
    return [str(i) for i in range(width)]


def signal_type(signal: str) -> str:
    """``tss_u`` -> ``rtcore_msgs/msg/TssU`` (a ROS 2 message name: CamelCase, letters and digits)."""
    camel = "".join(p[:1].upper() + p[1:] for p in signal.replace("-", "_").split("_") if p)
    return f"rtcore_msgs/msg/{camel or 'Signal'}"


def field_name(column: str) -> str:
    """A ROS 2 field name (lower case, starts with a letter): ``0`` -> ``c0``, ``Theta1`` -> ``theta1``."""
    name = "".join(c if c.isalnum() else "_" for c in column.lower()).strip("_")
    return name if name[:1].isalpha() else f"c{name}"


def signal_msgdef(fields: list[str]) -> str:
    return "float64 t\n" + "".join(f"float64 {f}\n" for f in fields)


def _joint_state_msgdef() -> str:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY).generate_msgdef(JOINT_STATE, ros_version=2)[0]


def measured_is_recorded(rec: dict) -> bool:
    """False when the runtime copied the reference into q_meas (nothing measured the joints)."""
    return "q_meas" in rec and not (np.array_equal(rec["q_meas"], rec["q_ref"])
                                    and np.array_equal(rec["qd_meas"], rec["qd_ref"]))


def export_mcap(record: str | Path, out: str | Path) -> Path:
    """Write ``out`` (.mcap) from a record (record.npz or its run directory); returns the path."""
    from mcap.writer import CompressionType
    from mcap_ros2.writer import Writer

    rec = load_record(record)
    meta = rec["meta"]
    robot = meta["robot"]
    joints = [str(x) for x in rec["joint_names"]]
    period_ns = int(round(float(meta["period"]) * 1e9))
    t_ns = log_time_ns(bool(meta.get("paced")), meta.get("wall_start_ns"), 0, period_ns) + \
        rec["seq"].astype(np.int64) * np.int64(period_ns)
    t = rec["t"]
    out = Path(out)
    tmp = out.with_suffix(out.suffix + ".tmp")
    with open(tmp, "wb") as fh:
        writer = Writer(fh, compression=CompressionType.ZSTD)
        mcap = writer._writer  # the same file's MCAP writer, for the JSON channels
        schema = writer.register_msgdef(JOINT_STATE, _joint_state_msgdef())
        pairs = [(f"/{robot}/joint_states", "q_ref", "qd_ref")]
        if measured_is_recorded(rec):
            pairs.append((f"/{robot}/joint_states_measured", "q_meas", "qd_meas"))
        for topic, qk, qdk in pairs:
            q, qd = rec[qk], rec[qdk]
            for i in range(len(t_ns)):
                ns = int(t_ns[i])
                msg = {"header": {"stamp": {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000},
                                  "frame_id": ""},
                       "name": joints, "position": q[i].tolist(), "velocity": qd[i].tolist(), "effort": []}
                writer.write_message(topic, schema, msg, log_time=ns, publish_time=ns, sequence=int(rec["seq"][i]))
        done = {"q_ref", "qd_ref"} | ({"q_meas", "qd_meas"} if len(pairs) == 2 else set())
        for name in meta.get("signals", []):
            key = "pipeline_flags" if name == "flags" else name
            if name in done or key not in rec:
                continue
            data = np.asarray(rec[key], dtype=np.float64).reshape(len(t_ns), -1)
            fields = [field_name(c) for c in column_names(name, data.shape[1], joints)]
            sschema = writer.register_msgdef(signal_type(name), signal_msgdef(fields))
            topic = f"/{robot}/signals/{name}"
            for i in range(len(t_ns)):
                row = {"t": float(t[i]), **dict(zip(fields, data[i].tolist()))}
                writer.write_message(topic, sschema, row, log_time=int(t_ns[i]), publish_time=int(t_ns[i]),
                                     sequence=int(rec["seq"][i]))
        cid = mcap.register_channel(f"/{robot}/events", "json", 0)
        for ev in rec["events"]:
            ns = log_time_ns(bool(meta.get("paced")), meta.get("wall_start_ns"), int(ev.get("k", 0)), period_ns)
            mcap.add_message(cid, log_time=ns, data=json.dumps(ev, sort_keys=True).encode(), publish_time=ns,
                             sequence=int(ev.get("seq", 0)))
        _write_status(mcap, rec, robot, t_ns)
        writer.add_metadata("rtcore", {k: json.dumps(v) if not isinstance(v, str) else v for k, v in meta.items()}
                            | {"time_base": time_base(meta)})
        writer.finish()
    tmp.replace(out)
    return out


def _write_status(mcap, rec: dict, robot: str, t_ns: np.ndarray) -> None:
    timing = "compute_ns" in rec and len(rec["compute_ns"]) == len(rec["seq"])
    cid = mcap.register_channel(f"/{robot}/status", "json", 0)
    period_ns = int(round(float(rec["meta"]["period"]) * 1e9))
    every = max(1, int(round(STATUS_EVERY_S * 1e9 / period_ns)))
    flags = rec["flags"].astype(np.int64)
    for i in range(0, len(flags), every):
        row = {"t": float(rec["t"][i]), "seq": int(rec["seq"][i]), "safe_stop": int(flags[i] & 1),
               "scaled": int((flags[i] >> 1) & 1), "late": int((flags[i] >> 2) & 1)}
        if timing:
            row["lateness_us"] = float(rec["lateness_ns"][i]) / 1e3
            row["compute_us"] = float(rec["compute_ns"][i]) / 1e3
        ns = int(t_ns[i])
        mcap.add_message(cid, log_time=ns, data=json.dumps(row).encode(), publish_time=ns, sequence=int(rec["seq"][i]))


def export_csv(record: str | Path, out: str | Path) -> Path:
    """One row per cycle: seq, t, flags, then ``<signal>_<column>`` for every recorded signal."""
    rec = load_record(record)
    joints = [str(x) for x in rec["joint_names"]]
    cols: list[tuple[str, np.ndarray]] = []
    for name in rec["meta"].get("signals", []):
        key = "pipeline_flags" if name == "flags" else name
        if key not in rec:
            continue
        data = np.asarray(rec[key], dtype=np.float64).reshape(len(rec["seq"]), -1)
        for j, f in enumerate(column_names(name, data.shape[1], joints)):
            cols.append((f"{key}_{f}", data[:, j]))
    out = Path(out)
    with open(out, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["seq", "t", "flags"] + [c for c, _ in cols])
        for i in range(len(rec["seq"])):
            w.writerow([int(rec["seq"][i]), repr(float(rec["t"][i])), int(rec["flags"][i])]
                       + [repr(float(v[i])) for _, v in cols])
    return out
