"""The ``joint_ref`` payload (docs/wire-format.md) and the key expressions ``rtcore/<robot>/<topic>``.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

from rtcore.contracts.vocabulary import FLAG_LATE, FLAG_SAFE_STOP, FLAG_SCALED


MAGIC = b"RTJR"
VERSION = 1
HEADER = struct.Struct("<4sHHQqII")
HEADER_SIZE = HEADER.size  # 32


def joint_ref_size(n: int) -> int:
    return HEADER_SIZE + 24 * n


def key(robot: str, topic: str) -> str:
    return f"rtcore/{robot}/{topic}"


class JointRefEncoder:
    """Packs joint_ref payloads into one preallocated bytearray (hot path, no allocation).

    The header goes through ``struct.pack_into``; the three float64 vectors are copied into
    little-endian numpy views of the same buffer, which is the same bytes without building a
    tuple of 3 n Python floats each cycle.
    """

    def __init__(self, n: int):
        self.n = n
        self.buffer = bytearray(joint_ref_size(n))
        body = np.frombuffer(self.buffer, dtype="<f8", offset=HEADER_SIZE, count=3 * n)
        self._q = body[0:n]
        self._qd = body[n:2 * n]
        self._qdd = body[2 * n:3 * n]

    def pack(self, seq: int, t_ns: int, flags: int, q, qd, qdd) -> bytearray:
        HEADER.pack_into(self.buffer, 0, MAGIC, VERSION, self.n, seq, t_ns, flags, 0)
        np.copyto(self._q, q)
        np.copyto(self._qd, qd)
        np.copyto(self._qdd, qdd)
        return self.buffer


@dataclass(frozen=True)
class JointRef:
    seq: int
    t_ns: int
    flags: int
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray

    @property
    def n(self) -> int:
        return len(self.q)

    @property
    def safe_stop(self) -> bool:
        return bool(self.flags & FLAG_SAFE_STOP)

    @property
    def scaled(self) -> bool:
        return bool(self.flags & FLAG_SCALED)

    @property
    def late(self) -> bool:
        return bool(self.flags & FLAG_LATE)


def decode_joint_ref(data: bytes | bytearray | memoryview) -> JointRef:
    """Decode a ``joint_ref`` payload; raises ValueError naming what is wrong."""
    data = bytes(data)
    if len(data) < HEADER_SIZE:
        raise ValueError(f"joint_ref payload of {len(data)} bytes is shorter than the {HEADER_SIZE}-byte header")
    magic, version, n, seq, t_ns, flags, _reserved = HEADER.unpack_from(data, 0)
    if magic != MAGIC:
        raise ValueError(f"bad magic {magic!r} (expected {MAGIC!r})")
    if version != VERSION:
        raise ValueError(f"unsupported joint_ref version {version} (this decoder reads {VERSION})")
    if len(data) != joint_ref_size(n):
        raise ValueError(f"payload of {len(data)} bytes for n = {n} joints (expected {joint_ref_size(n)})")
    body = np.frombuffer(data, dtype="<f8", offset=HEADER_SIZE, count=3 * n).astype(np.float64)
    return JointRef(seq=seq, t_ns=t_ns, flags=flags, q=body[:n], qd=body[n:2 * n], qdd=body[2 * n:])
