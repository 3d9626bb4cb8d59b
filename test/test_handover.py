"""The hand-over token and secret: what only the filter can sign, and refusals of bad secrets."""

import os

import pytest

from salt_ros.safety.handover import (
    HandoverSecretError,
    Ticket,
    load_secret,
    make_secret_file,
    sign,
    verify,
)

T = Ticket("req-1", 0, (3.0, 0.25, 0.0), "", 2_000_000_000, 1_900_000_000)


def test_a_token_verifies_only_for_its_own_ticket_and_secret():
    secret = b"0123456789abcdef0123456789abcdef"
    token = sign(secret, T)
    assert len(token) == 64 and verify(secret, T, token)
    assert not verify(b"another secret, 32 bytes long...", T, token)
    assert not verify(secret, T, "")
    assert not verify(secret, T, token[:-1] + ("0" if token[-1] != "0" else "1"))
    for changed in (
        Ticket("req-2", *list(T.__dict__.values())[1:]),
        Ticket(T.request_id, 1, T.position, T.object_id, T.deadline_ns, T.state_stamp_ns),
        Ticket(T.request_id, 0, (3.0, 0.2500001, 0.0), "", T.deadline_ns, T.state_stamp_ns),
        Ticket(T.request_id, 0, T.position, "x", T.deadline_ns, T.state_stamp_ns),
        Ticket(T.request_id, 0, T.position, "", T.deadline_ns + 1, T.state_stamp_ns),
        Ticket(T.request_id, 0, T.position, "", T.deadline_ns, T.state_stamp_ns - 1),
    ):
        assert not verify(secret, changed, token), changed


def test_secret_files_are_private_random_and_checked(tmp_path):
    p = make_secret_file(tmp_path / "s")
    assert oct(os.stat(p).st_mode & 0o777) == "0o600"
    a = load_secret(p)
    assert len(a) == 64 and a != load_secret(make_secret_file(tmp_path / "t"))
    with pytest.raises(HandoverSecretError, match="is not set"):
        load_secret("")
    with pytest.raises(HandoverSecretError, match="cannot read"):
        load_secret(tmp_path / "missing")
    os.chmod(p, 0o640)
    with pytest.raises(HandoverSecretError, match="accessible to others"):
        load_secret(p)
    short = tmp_path / "short"
    short.write_text("x" * 15)
    short.chmod(0o600)
    with pytest.raises(HandoverSecretError, match="holds 15 bytes"):
        load_secret(short)
