"""What an operator can type: every input is a rejection with a reason or a valid command.

Numbers no float can hold, a ``tss_set`` naming nothing, JSON values that are not objects (refused
by ``rtcore send`` before it opens a session) and integer ids beyond 2^53 (which a double, i.e.
most JSON readers, would change on the way back)."""
from __future__ import annotations

from pathlib import Path

import pytest

from rtcore.cli import main as cli_main
from rtcore.command_queue import CommandDispatcher
from rtcore.commands import CommandDecoder, decode_command
from rtcore.config import load_config, load_config_text
from rtcore.event_log import EventLog, Rejections
from runtime_helpers import QUANSER_TARGET

ROOT = Path(__file__).resolve().parent.parent
CFG = load_config_text(QUANSER_TARGET.format(name="inputs") + "period: 0.001\npipeline: [{type: joint_filter}]\n",
                       "inputs")
BIG = "1" + "0" * 400


class _NoSupervisor:
    def request_stop(self, reason, k):
        pass


class _NoPipeline:
    def handle_command(self, cmd):
        return None


def dispatch(payload: bytes, decoder: CommandDecoder | None = None, pipeline=None) -> dict:
    """The event the loop's dispatcher emits for ``payload`` (its decoder plus its last resort)."""
    log = EventLog(0.001)
    d = CommandDispatcher(decoder or CommandDecoder(CFG.target), _NoSupervisor(), pipeline or _NoPipeline(), log,
                          Rejections(log, 0.001))
    return d.apply(payload, "test")


@pytest.mark.parametrize("payload", [
    f'{{"type": "speed", "factor": {BIG}}}',
    f'{{"type": "speed", "factor": -{BIG}}}',
    '{"type": "speed", "factor": -1e400}',
    '{"type": "speed", "factor": 1e999999999}',
    f'{{"type": "target", "q": [{BIG}, 0]}}',
    f'{{"type": "bounds", "velocity": [[-1, {BIG}], null]}}',
    f'{{"type": "bounds", "jerk": {{"min": -{BIG}, "max": 1}}}}',
    f'{{"type": "target", "q": [0, 0], "params": {{"s": {BIG}}}}}',
    '{"type": "speed", "factor": ' + "9" * 5000 + "}",  # beyond Python's 4300-digit limit as well
])
def test_numbers_beyond_a_float_are_rejections_with_a_reason(payload):
    ev = dispatch(payload.encode())
    assert ev["type"] == "command_rejected"
    assert "internal decoder error" not in ev["reason"] and "Overflow" not in ev["reason"], ev["reason"]
    assert "beyond the range of a float" in ev["reason"], ev["reason"]


def test_integer_ids_beyond_2_53_are_refused_with_a_reason():
    for cid in (2**53, -(2**53), 2**63, 10**30):
        cmd, reason = decode_command(f'{{"type": "stop", "id": {cid}}}', CFG.target)
        assert cmd is None and "2^53" in reason, (cid, reason)
    cmd, reason = decode_command(f'{{"type": "stop", "id": {2**53 - 1}}}', CFG.target)
    assert reason is None and cmd["id"] == 2**53 - 1


def test_tss_set_without_fields_is_rejected():
    from rtcore.runtime import build_pipeline

    cfg = load_config(ROOT / "configs" / "quanser_2r_tss.yaml")
    pipeline = build_pipeline(cfg)
    decoder = CommandDecoder(cfg.target, pipeline.command_specs())
    ev = dispatch(b'{"type": "tss_set", "id": "empty"}', decoder, pipeline)
    assert ev["type"] == "command_rejected" and "names none" in ev["reason"], ev
    ev = dispatch(f'{{"type": "tss_set", "psi": {BIG}}}'.encode(), decoder, pipeline)
    assert ev["type"] == "command_rejected" and "beyond the range of a float" in ev["reason"], ev
    assert dispatch(b'{"type": "tss_set", "local_scaling": true}', decoder, pipeline)["type"] == "command_accepted"


@pytest.mark.parametrize("text, words", [
    ("[1]", "got an array"),
    ('"x"', "got a string"),
    ("3", "got a number"),
    ("null", "got null"),
    ('{"type": "stop", "id": 9007199254740993}', "beyond 2^53"),
    ("{", "not JSON"),
])
def test_rtcore_send_refuses_what_is_not_a_command_itself(text, words, capsys):
    # no daemon anywhere: a refusal before the session is opened is exit code 2, not 3
    rc = cli_main(["send", "nobody", text, "--connect", "tcp/127.0.0.1:9", "--timeout", "0.2"])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert words in err, err


# --- edges the mutation run of rtcore/commands.py found untested ---------------------------------

def test_ids_are_kept_up_to_2_to_the_53_and_dropped_beyond_in_every_path():
    """The id of an accepted command, of a rejected one (its event) and command_id's best effort
    agree: integers of magnitude below 2**53 (exact in a JSON double) are kept, others are not."""
    from rtcore.commands import command_id

    dec = CommandDecoder(CFG.target)
    for cid in (0, 7, 1000, 2**53 - 1, -(2**53 - 1)):
        ok = dec.decoded(f'{{"type": "stop", "id": {cid}}}')
        assert ok.cmd is not None and ok.id == cid, (cid, ok)
        bad = dec.decoded(f'{{"type": "no_such", "id": {cid}}}')
        assert bad.cmd is None and bad.id == cid, (cid, bad)
        assert command_id(f'{{"id": {cid}}}'.encode()) == cid
    for cid in (2**53, -(2**53), 2**60):
        assert dec.decoded(f'{{"type": "stop", "id": {cid}}}').cmd is None      # refused
        assert dec.decoded(f'{{"type": "no_such", "id": {cid}}}').id is None
        assert command_id(f'{{"id": {cid}}}'.encode()) is None


def test_a_rejected_command_keeps_its_string_id_up_to_the_length_limit():
    """A rejected command's event carries its string id (the operator matches the answer to the
    request) up to MAX_ID_LENGTH characters, and none beyond. Catches the rejection dropping string
    ids (a surviving mutant of the decoder's length test)."""
    import json

    from rtcore.commands import MAX_ID_LENGTH

    dec = CommandDecoder(CFG.target)
    for cid in ("a", "x" * MAX_ID_LENGTH):
        bad = dec.decoded(json.dumps({"type": "no_such", "id": cid}))
        assert bad.cmd is None and bad.id == cid, bad
    assert dec.decoded(json.dumps({"type": "no_such", "id": "x" * (MAX_ID_LENGTH + 1)})).id is None


def test_command_id_reads_payloads_up_to_the_size_limit_only():
    from rtcore.commands import MAX_PAYLOAD_BYTES, command_id

    head = b'{"id": "x", "pad": "'
    for size, want in ((MAX_PAYLOAD_BYTES - 1, "x"), (MAX_PAYLOAD_BYTES, "x"), (MAX_PAYLOAD_BYTES + 1, None)):
        payload = head + b"a" * (size - len(head) - 2) + b'"}'
        assert len(payload) == size
        assert command_id(payload) == want, size
    assert MAX_PAYLOAD_BYTES == 16 * 1024   # the documented limit (docs/operations.md: 16 KiB)


def test_bound_forms_at_their_edges():
    """A velocity bound may have 0 as an end (min 0: never backwards), not exclude 0; a single
    number s means [-s, s] and must be > 0."""
    dec = CommandDecoder(CFG.target)

    def bounds(v):
        return dec.decode('{"type": "bounds", "velocity": [%s, [-1.0, 1.0]]}' % v)

    assert bounds("[0.0, 2.0]")[1] is None and bounds("[-2.0, 0.0]")[1] is None
    for v in ("[0.5, 2.0]", "[-2.0, -0.5]", "[0.0, 0.0]"):
        cmd, reason = bounds(v)
        assert cmd is None and "min <= 0 <= max" in reason, (v, reason)
    assert bounds("0.5")[1] is None and bounds("0.5")[0]["velocity"][0] == [-0.5, 0.5]
    for v in ("0", "-1.0"):
        cmd, reason = bounds(v)
        assert cmd is None and "must be > 0" in reason, (v, reason)
    assert dec.decode('{"type": "bounds", "acceleration": [1.0, [-1.0, 1.0]]}')[1] is None  # 1 is > 0
