"""joint_ref wire format: the documented byte layout, checked with plain struct offsets."""
from __future__ import annotations

import struct

import numpy as np
import pytest

from drivers.zenoh import (FLAG_LATE, FLAG_SAFE_STOP, FLAG_SCALED, JointRefEncoder, decode_joint_ref,
                           joint_ref_size)


@pytest.mark.parametrize("n", [1, 2, 6])
def test_layout_matches_docs(n):
    rng = np.random.default_rng(n)
    q, qd, qdd = rng.normal(size=(3, n))
    enc = JointRefEncoder(n)
    buf = bytes(enc.pack(41, 41_000_000, FLAG_SAFE_STOP | FLAG_LATE, q, qd, qdd))
    assert len(buf) == 32 + 24 * n == joint_ref_size(n)
    assert buf[0:4] == b"RTJR"
    assert struct.unpack_from("<H", buf, 4)[0] == 1
    assert struct.unpack_from("<H", buf, 6)[0] == n
    assert struct.unpack_from("<Q", buf, 8)[0] == 41
    assert struct.unpack_from("<q", buf, 16)[0] == 41_000_000
    assert struct.unpack_from("<I", buf, 24)[0] == 0b101
    assert struct.unpack_from("<I", buf, 28)[0] == 0
    for j in range(n):
        assert struct.unpack_from("<d", buf, 32 + 8 * j)[0] == q[j]
        assert struct.unpack_from("<d", buf, 32 + 8 * (n + j))[0] == qd[j]
        assert struct.unpack_from("<d", buf, 32 + 8 * (2 * n + j))[0] == qdd[j]
    ref = decode_joint_ref(buf)
    assert (ref.seq, ref.t_ns, ref.n) == (41, 41_000_000, n)
    assert ref.safe_stop and ref.late and not ref.scaled
    np.testing.assert_array_equal(ref.q, q)
    np.testing.assert_array_equal(ref.qd, qd)
    np.testing.assert_array_equal(ref.qdd, qdd)


def test_encoder_reuses_one_buffer():
    enc = JointRefEncoder(2)
    a = enc.pack(0, 0, 0, np.zeros(2), np.zeros(2), np.zeros(2))
    b = enc.pack(1, 1000, FLAG_SCALED, np.ones(2), np.ones(2), np.ones(2))
    assert a is b and decode_joint_ref(b).seq == 1 and decode_joint_ref(b).scaled


@pytest.mark.parametrize("mutate, words", [
    (lambda b: b[:20], "shorter than"),
    (lambda b: b"XXXX" + b[4:], "bad magic"),
    (lambda b: b[:4] + struct.pack("<H", 2) + b[6:], "version 2"),
    (lambda b: b[:-8], "expected 80"),
    (lambda b: b[:6] + struct.pack("<H", 3) + b[8:], "n = 3"),
])
def test_decode_rejects_malformed(mutate, words):
    good = bytes(JointRefEncoder(2).pack(0, 0, 0, np.zeros(2), np.zeros(2), np.zeros(2)))
    with pytest.raises(ValueError, match=words.replace("(", r"\(")):
        decode_joint_ref(mutate(good))


@pytest.mark.parametrize("header_n, body_n", [(1, 2), (0, 2), (3, 2), (2, 3), (2, 1), (6, 2)])
def test_header_joint_count_must_match_the_body(header_n, body_n):
    """A frame whose header claims fewer (or more) joints than its body carries is refused, never
    decoded with the body cut or padded to the header's count."""
    frame = bytearray(JointRefEncoder(body_n).pack(7, 7000, 0, np.arange(body_n), np.zeros(body_n),
                                                   np.zeros(body_n)))
    struct.pack_into("<H", frame, 6, header_n)
    with pytest.raises(ValueError, match=f"n = {header_n} joints"):
        decode_joint_ref(bytes(frame))


def test_the_size_alone_fixes_n_so_no_frame_of_the_right_size_carries_a_wrong_n():
    """32 + 24 n is one-to-one: for every length a frame may have, exactly one header n is accepted
    (any other n, fewer joints than the body as well as more, is refused by the size check)."""
    for n_body in range(0, 9):
        frame = bytearray(JointRefEncoder(n_body).pack(1, 1000, 0, np.arange(n_body), np.zeros(n_body),
                                                       np.zeros(n_body)))
        accepted = []
        for n_header in range(0, 64):
            struct.pack_into("<H", frame, 6, n_header)
            try:
                ref = decode_joint_ref(bytes(frame))
            except ValueError as exc:
                assert f"n = {n_header} joints" in str(exc)
                continue
            accepted.append(n_header)
            np.testing.assert_array_equal(ref.q, np.arange(n_body))
        assert accepted == [n_body]


class _Reply:
    def __init__(self, payload):
        self.ok = type("Ok", (), {"payload": type("P", (), {"to_bytes": lambda s, p=payload: p})()})()


class _Session:
    def __init__(self, payload):
        self.payload = payload

    def get(self, key, timeout):
        return [_Reply(self.payload)]


def test_a_well_formed_joint_state_for_another_joint_count_is_refused_at_start():
    """A frame that decodes (its header n matches its size) but carries a different number of joints
    than the robot has is never taken as the robot's measured state."""
    from drivers.zenoh.link import ZenohLink
    from drivers.zenoh.session import ZenohSettings
    from rtcore.contracts.driver import StartRefused

    link = ZenohLink("r", 2, ZenohSettings())
    for n in (1, 3):
        link.session = _Session(bytes(JointRefEncoder(n).pack(0, 0, 0, np.zeros(n), np.zeros(n), np.zeros(n))))
        with pytest.raises(StartRefused, match=f"has {n} joints"):
            link.query_joint_state(1.0)
    link.session = _Session(bytes(JointRefEncoder(2).pack(0, 0, 0, [0.1, 0.2], np.zeros(2), np.zeros(2))))
    state = link.query_joint_state(1.0)
    np.testing.assert_array_equal(state.q, [0.1, 0.2])
    link.session = None


@pytest.mark.parametrize("flags", [0, FLAG_SAFE_STOP, FLAG_SCALED, FLAG_LATE, FLAG_SAFE_STOP | FLAG_SCALED | FLAG_LATE,
                                   0b1000])
def test_each_flag_property_reads_its_own_bit_only(flags):
    ref = decode_joint_ref(bytes(JointRefEncoder(1).pack(0, 0, flags, [0.0], [0.0], [0.0])))
    assert ref.flags == flags
    assert ref.safe_stop is bool(flags & FLAG_SAFE_STOP)
    assert ref.scaled is bool(flags & FLAG_SCALED)
    assert ref.late is bool(flags & FLAG_LATE)


def test_a_decoded_reference_is_immutable():
    import dataclasses

    ref = decode_joint_ref(bytes(JointRefEncoder(1).pack(3, 0, 0, [0.0], [0.0], [0.0])))
    with pytest.raises(dataclasses.FrozenInstanceError):
        ref.seq = 4


@pytest.mark.parametrize("magic, version, words", [(b"AAAA", 1, "bad magic"), (b"RTJQ", 1, "bad magic"),
                                                   (b"RTJR", 0, "version 0")])
def test_any_other_magic_or_version_is_refused(magic, version, words):
    frame = bytearray(JointRefEncoder(2).pack(0, 0, 0, np.zeros(2), np.zeros(2), np.zeros(2)))
    struct.pack_into("<4sH", frame, 0, magic, version)
    with pytest.raises(ValueError, match=words):
        decode_joint_ref(bytes(frame))


def test_a_large_robot_round_trips():
    n = 40   # a payload past 256 bytes
    q = np.linspace(-1, 1, n)
    ref = decode_joint_ref(bytes(JointRefEncoder(n).pack(5, 5, 0, q, -q, 2 * q)))
    assert ref.n == n
    np.testing.assert_array_equal(ref.qdd, 2 * q)
