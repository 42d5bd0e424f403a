"""The memory-mapped state record (rtcore.restart) byte by byte: every sample reads back exactly
from either slot, any single-bit flip of the newest slot falls back to the one before, a header
of the longest length reads, a record closed before its first sample holds no position, and a
checksum whose bits spell a NaN as a float64 is not taken for a non-finite value. Written
against the survivors of a mutation run of rtcore/restart.py (docs/mutation.md)."""
from __future__ import annotations

import numpy as np
import pytest

from rtcore.config import load_config_text
from rtcore.restart import HEADER_BYTES, StartRefused, StateRecord, _checksum, read_state, slot_words
from runtime_helpers import QUANSER_TARGET

TARGET = load_config_text(QUANSER_TARGET.format(name="st") + "period: 0.001\npipeline: [{type: joint_filter}]\n").target
WORDS = slot_words(2)


def samples(k: int):
    rng = np.random.default_rng(k)
    return rng.uniform(-1, 1, 2), rng.uniform(-5, 5, 2), rng.uniform(-50, 50, 2)


def test_every_sample_reads_back_exactly_from_either_slot(tmp_path):
    path = tmp_path / "st.state"
    rec = StateRecord(path, TARGET, 0.001)
    for k in range(6):   # slots 0, 1, 0, 1 ...
        q, qd, qdd = samples(k)
        rec.write(k, q, qd, qdd)
        st = read_state(path, TARGET)
        np.testing.assert_array_equal(st.q, q)
        np.testing.assert_array_equal(st.qd, qd)
        assert f"seq {k}," in st.source
        raw = np.frombuffer(path.read_bytes(), dtype="<f8", offset=HEADER_BYTES, count=2 * WORDS)
        slot = raw[(k % 2) * WORDS:(k % 2 + 1) * WORDS]
        np.testing.assert_array_equal(slot[2:8], np.concatenate([q, qd, qdd]))   # qdd too, in its place
    rec.close(clean=False)


def test_every_single_bit_flip_of_the_newest_slot_falls_back_to_the_sample_before(tmp_path):
    """A write torn anywhere (one bit wrong in any word of the newest slot, checksum included) is
    detected: the start takes the sample before it, never the flipped one."""
    path = tmp_path / "st.state"
    rec = StateRecord(path, TARGET, 0.001)
    for k in range(4):
        rec.write(k, *samples(k))
    rec.close(clean=False)
    good = bytearray(path.read_bytes())
    newest = HEADER_BYTES + 1 * WORDS * 8         # seq 3 is in slot 1
    q2, qd2, _ = samples(2)
    for word in range(WORDS):
        for bit in range(64):
            torn = bytearray(good)
            torn[newest + 8 * word + bit // 8] ^= 1 << (bit % 8)
            path.write_bytes(bytes(torn))
            st = read_state(path, TARGET)
            assert "seq 2," in st.source, (word, bit)
            np.testing.assert_array_equal(st.q, q2)


def test_a_header_of_the_longest_length_reads_back(tmp_path):
    """Joint names that make the header exactly HEADER_BYTES - 12 long: nothing of the slots is
    read as header."""
    probe = StateRecord(tmp_path / "probe.state", TARGET, 0.001)
    probe.close(clean=False)
    data = (tmp_path / "probe.state").read_bytes()
    base = int.from_bytes(data[8:12], "little")
    name = "a" * (len(TARGET.joint_names[0]) + HEADER_BYTES - 12 - base)
    text = QUANSER_TARGET.format(name="st").replace(f"name: {TARGET.joint_names[0]}", f"name: {name}", 1)
    long_target = load_config_text(text + "period: 0.001\npipeline: [{type: joint_filter}]\n").target
    assert long_target.joint_names[0] == name
    path = tmp_path / "long.state"
    rec = StateRecord(path, long_target, 0.001)
    assert int.from_bytes(path.read_bytes()[8:12], "little") == HEADER_BYTES - 12
    q, qd, qdd = samples(0)
    rec.write(0, q, qd, qdd)
    rec.close(clean=True)
    st = read_state(path, long_target)
    np.testing.assert_array_equal(st.q, q)
    assert "a clean exit" in st.source


@pytest.mark.parametrize("samples_written", [1, 2, 3, 4])
def test_a_clean_exit_is_read_as_one_whichever_slot_its_copy_went_to(tmp_path, samples_written):
    """The clean-exit copy repeats the last sample's seq in the other slot. The old code took the
    first slot on the tie: every run that wrote an odd number of samples was reported as killed."""
    path = tmp_path / "st.state"
    rec = StateRecord(path, TARGET, 0.001)
    for k in range(samples_written):
        rec.write(k, *samples(k))
    rec.close(clean=True)
    st = read_state(path, TARGET)
    assert f"seq {samples_written - 1}, a clean exit" in st.source, st.source
    np.testing.assert_array_equal(st.q, samples(samples_written - 1)[0])


def test_a_record_closed_before_its_first_sample_holds_no_position(tmp_path):
    path = tmp_path / "st.state"
    StateRecord(path, TARGET, 0.001).close(clean=True)
    with pytest.raises(StartRefused, match="corrupt"):
        read_state(path, TARGET)


def test_a_checksum_whose_bits_spell_a_nan_is_not_a_non_finite_value(tmp_path):
    """The checksum word is an integer: only the samples' words are checked for finiteness (1 in
    2048 checksums reads as a NaN or an infinity when taken for a float64)."""
    path = tmp_path / "st.state"
    rec = StateRecord(path, TARGET, 0.001)
    for k in range(100_000):
        q = np.array([1e-3 * k, 0.0])
        words = np.zeros(WORDS, dtype="<f8")
        words[0], words[2:4] = 0.0, q
        h = int(_checksum(words.view("<u8"), 0, WORDS - 1))
        if (h >> 52) & 0x7FF == 0x7FF:
            break
    else:
        pytest.fail("no such sample found")
    rec.write(0, q, np.zeros(2), np.zeros(2))
    rec.close(clean=False)
    raw = np.frombuffer(path.read_bytes(), dtype="<f8", offset=HEADER_BYTES, count=2 * WORDS)
    assert not np.isfinite(raw[WORDS - 1])            # the checksum, read as a float64
    np.testing.assert_array_equal(read_state(path, TARGET).q, q)


def test_at_rest_means_zero_to_within_1e_9_of_the_velocity_range():
    """theta1's range 12 rad/s, theta2's 10: rest within 1.2e-8 and 1.0e-8 (plus 1e-12)."""
    from rtcore.contracts.driver import RobotState
    from rtcore.restart import at_rest

    def state(qd):
        return RobotState(np.zeros(2), "test", qd=np.array(qd), measured=False)
    assert at_rest(state([5e-9, -5e-9]), TARGET)            # a clean stop's numerical rest
    assert at_rest(state([1.2e-8, 1.0e-8]), TARGET)
    assert not at_rest(state([1.3e-8, 0.0]), TARGET) and not at_rest(state([0.0, -1.1e-8]), TARGET)
    assert not at_rest(state([1e-6, 0.0]), TARGET)


def test_a_clean_exit_copies_the_last_sample_word_for_word(tmp_path):
    path = tmp_path / "st.state"
    rec = StateRecord(path, TARGET, 0.001)
    for k in range(3):
        rec.write(k, *samples(k))
    rec.close(clean=True)
    raw = np.frombuffer(path.read_bytes(), dtype="<f8", offset=HEADER_BYTES, count=2 * WORDS)
    last, copy = raw[0:WORDS], raw[WORDS:2 * WORDS]          # seq 2 in slot 0, its copy in slot 1
    assert copy[0] == last[0] == 2.0 and copy[1] == 1.0 and last[1] == 0.0
    np.testing.assert_array_equal(copy[2:WORDS - 1], last[2:WORDS - 1])


def test_a_truncated_record_says_how_long_it_should_be(tmp_path):
    path = tmp_path / "st.state"
    rec = StateRecord(path, TARGET, 0.001)
    rec.write(0, *samples(0))
    rec.close(clean=False)
    path.write_bytes(path.read_bytes()[:-5])
    with pytest.raises(StartRefused, match=f"expected {HEADER_BYTES + 2 * WORDS * 8} "):
        read_state(path, TARGET)


@pytest.mark.parametrize("n", [1, 3, 6])
def test_the_documented_layout_for_any_number_of_joints(tmp_path, n):
    """docs/runtime.md's layout, read by a reader of this test's own: for 1, 3 and 6 joints (the
    2-joint tests cannot tell 2 + 2n from 2 + 2 + n), every word in its place, the checksum the
    documented FNV-1a on 64-bit words computed with Python integers, and a clean exit's copy
    read back exactly."""
    import json

    joints = "\n".join(f"    - {{name: j{i}, position: [-3, 3], velocity: 2, acceleration: 20, jerk: 200}}"
                       for i in range(n))
    target = load_config_text(f"target:\n  name: st{n}\n  joints:\n{joints}\nperiod: 0.001\n"
                              "pipeline: [{type: joint_filter}]\n").target
    words = 3 + 3 * n
    assert slot_words(n) == words
    path = tmp_path / "st.state"
    rec = StateRecord(path, target, 0.001)
    rng = np.random.default_rng(n)
    last = None
    for k in range(3):
        last = rng.uniform(-1, 1, n), rng.uniform(-2, 2, n), rng.uniform(-20, 20, n)
        rec.write(k, *last)
    rec.close(clean=True)
    data = path.read_bytes()
    assert data[:8] == b"RTSTATE1"
    hlen = int.from_bytes(data[8:12], "little")
    head = json.loads(data[12:12 + hlen])
    assert head["robot"] == f"st{n}" and head["joints"] == [f"j{i}" for i in range(n)]
    assert len(data) == HEADER_BYTES + 2 * words * 8
    f64 = np.frombuffer(data, dtype="<f8", offset=HEADER_BYTES, count=2 * words)
    u64 = np.frombuffer(data, dtype="<u8", offset=HEADER_BYTES, count=2 * words)
    for s in (0, 1):
        h = 14695981039346656037
        for w in u64[s * words:(s + 1) * words - 1]:
            h = ((h ^ int(w)) * 1099511628211) % 2 ** 64
        assert int(u64[(s + 1) * words - 1]) == h, s
    # seq 2 went to slot 0, its clean copy to slot 1: q, qd, qdd in their places in both
    for s, exit_word in ((0, 0.0), (1, 1.0)):
        slot = f64[s * words:(s + 1) * words]
        assert slot[0] == 2.0 and slot[1] == exit_word
        np.testing.assert_array_equal(slot[2:2 + n], last[0])
        np.testing.assert_array_equal(slot[2 + n:2 + 2 * n], last[1])
        np.testing.assert_array_equal(slot[2 + 2 * n:2 + 3 * n], last[2])
    st = read_state(path, target)
    np.testing.assert_array_equal(st.q, last[0])
    np.testing.assert_array_equal(st.qd, last[1])
