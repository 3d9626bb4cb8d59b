"""The hand-over token and secret: what only the filter can sign, and refusals of bad secrets."""

import multiprocessing
import os
from pathlib import Path

import pytest

from salt_ros.safety.handover import (
    HandoverSecretError,
    Release,
    Ticket,
    default_secret_path,
    load_secret,
    make_secret_file,
    resolve_secret,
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


def test_a_held_goal_and_its_release_verify_only_as_signed():
    """A held goal's token is not a token of the same goal unheld, and a release names one goal."""
    secret = b"0123456789abcdef0123456789abcdef"
    held = Ticket(*list(T.__dict__.values())[:6], held=True)
    token = sign(secret, held)
    assert verify(secret, held, token) and not verify(secret, T, token)
    assert not verify(secret, held, sign(secret, T))
    gid = bytes(range(16))
    r = Release(gid, "req-1", -0.25)
    token = sign(secret, r)
    assert verify(secret, r, token)
    for changed in (
        Release(bytes(range(1, 17)), "req-1", -0.25),
        Release(gid, "req-2", -0.25),
        Release(gid, "req-1", -0.2500001),
    ):
        assert not verify(secret, changed, token), changed
    assert r.message() != held.message() and not verify(secret, held, token)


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


def test_the_default_secret_lives_under_ros_home(tmp_path, monkeypatch):
    assert default_secret_path({"ROS_HOME": "/x/y"}) == Path("/x/y/salt_ros/handover.secret")
    monkeypatch.setenv("HOME", str(tmp_path))
    assert default_secret_path({}) == tmp_path / ".ros" / "salt_ros" / "handover.secret"
    assert default_secret_path({"ROS_HOME": ""}) == tmp_path / ".ros/salt_ros/handover.secret"


def test_the_default_secret_is_made_once_private_and_then_kept(tmp_path, monkeypatch):
    monkeypatch.setenv("ROS_HOME", str(tmp_path / "home"))
    secret, where, default = resolve_secret("")
    assert default and where == tmp_path / "home" / "salt_ros" / "handover.secret"
    assert oct(os.stat(where).st_mode & 0o777) == "0o600"
    assert oct(os.stat(where.parent).st_mode & 0o777) == "0o700"
    assert len(secret) == 64
    assert resolve_secret(None)[0] == secret  # the next node gets the same one
    assert sorted(p.name for p in where.parent.iterdir()) == ["handover.secret"]  # no debris
    # An explicit file wins over the default.
    other = make_secret_file(tmp_path / "explicit")
    assert resolve_secret(other) == (load_secret(other), other, False)
    # An existing default is checked like any secret, never replaced.
    os.chmod(where, 0o644)
    with pytest.raises(HandoverSecretError, match="accessible to others"):
        resolve_secret("")
    assert os.stat(where).st_mode & 0o777 == 0o644


def _race(home: str, barrier, out) -> None:
    os.environ["ROS_HOME"] = home
    barrier.wait()
    out.put(resolve_secret("")[0])


def test_nodes_starting_at_the_same_moment_get_the_same_secret(tmp_path):
    """Eight processes race to make the default: one file, one secret, read complete by all."""
    ctx = multiprocessing.get_context("spawn")
    n = 8
    for trial in range(3):
        home = str(tmp_path / f"home{trial}")
        barrier, out = ctx.Barrier(n), ctx.Queue()
        procs = [ctx.Process(target=_race, args=(home, barrier, out)) for _ in range(n)]
        for p in procs:
            p.start()
        got = [out.get(timeout=60) for _ in procs]
        for p in procs:
            p.join(timeout=60)
            assert p.exitcode == 0
        assert len(set(got)) == 1 and len(got[0]) == 64, got
        assert os.listdir(Path(home) / "salt_ros") == ["handover.secret"]


def test_an_unwritable_ros_home_is_refused_with_the_reason(tmp_path, monkeypatch):
    if os.geteuid() == 0:
        # root writes anywhere: a file where the folder should be blocks it for everyone
        (tmp_path / "home").write_text("not a folder")
    else:
        (tmp_path / "home").mkdir(mode=0o500)
    monkeypatch.setenv("ROS_HOME", str(tmp_path / "home"))
    with pytest.raises(HandoverSecretError, match="cannot create the default handover secret"):
        resolve_secret("")
