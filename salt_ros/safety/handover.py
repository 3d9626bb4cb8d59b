"""The signed, deadlined hand-over of a checked goal from the goal filter to the executor.

The filter attaches to every goal it hands over a deadline, the stamp of the state it checked
the goal against, and a token: the HMAC-SHA256 of all of these under a secret that only the
graph's processes can read: a file, mode 0600, named by the ``handover_secret_file``
parameter or, where that is empty, the user's default secret (``default_secret_path``), made on
first use and shared by every node of that user on that host. The executor refuses a goal whose
token does not verify (anyone else's goal), whose deadline has passed (a hand-over the filter
gave up on and answered "nothing executed"), or that it has run before (a replay).

A goal may be handed over *held* (``Ticket.held``): admitted with the same checks, but run
only once a ``Release`` signed with the same secret names it. The filter holds the goal it was
asked for while it computes that goal's value, and releases it once approved, so the
executor's checks and the round trip to it overlap the decision. ROS-free.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import os
import secrets
import stat
from dataclasses import dataclass
from pathlib import Path

SECRET_MIN_BYTES = 16
HOW_TO_MAKE = (
    "create one with `python -m salt_ros.safety.handover <path>` (or `head -c 32 /dev/urandom "
    "| xxd -p > <path> && chmod 600 <path>`) and give both goal_filter and policy_executor its "
    "path, or leave it empty for the per-user default"
)
#: The default secret's place under ``$ROS_HOME`` (``~/.ros`` when unset), as ROS keeps logs.
DEFAULT_SECRET = Path("salt_ros") / "handover.secret"


class HandoverSecretError(ValueError):
    """The hand-over secret is missing, unreadable, too short or readable by others."""


def load_secret(path: str | os.PathLike | None) -> bytes:
    """The secret in ``path``: at least 16 bytes, readable by its owner only."""
    if not path:
        raise HandoverSecretError(f"handover_secret_file is not set: {HOW_TO_MAKE}")
    p = Path(path)
    try:
        mode = p.stat().st_mode
        data = p.read_bytes().strip()
    except OSError as exc:
        raise HandoverSecretError(f"cannot read handover secret {p}: {exc.strerror}") from exc
    if mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise HandoverSecretError(
            f"handover secret {p} is accessible to others (mode {stat.S_IMODE(mode):o}): "
            "chmod 600 it"
        )
    if len(data) < SECRET_MIN_BYTES:
        raise HandoverSecretError(
            f"handover secret {p} holds {len(data)} bytes; at least {SECRET_MIN_BYTES} needed"
        )
    return data


def default_secret_path(environ: dict | None = None) -> Path:
    """The user's default secret file: ``$ROS_HOME/salt_ros/handover.secret``.

    ``ROS_HOME`` defaults to ``~/.ros`` as in rcl's logging, so every node of one user on one
    host finds the same file, and another user (another home) a different one.
    """
    env = os.environ if environ is None else environ
    home = env.get("ROS_HOME") or os.path.join(os.path.expanduser("~"), ".ros")
    return Path(home) / DEFAULT_SECRET


def ensure_default_secret(path: str | os.PathLike | None = None) -> Path:
    """The default secret file, created on first use; every caller gets the same file.

    Made atomically: a complete private file is written beside it and hard-linked into place,
    which fails if the file exists. Two nodes starting at the same moment therefore never see a
    half-written file or two different secrets: the loser of the race removes its own and reads
    the winner's. An existing file is left as it is (``load_secret`` then checks it).
    """
    p = Path(path) if path else default_secret_path()
    if p.exists():
        return p
    try:
        p.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
        tmp = make_secret_file(p.with_name(f".{p.name}.{os.getpid()}.{secrets.token_hex(4)}"))
    except OSError as exc:
        raise HandoverSecretError(
            f"cannot create the default handover secret {p}: {exc.strerror}; {HOW_TO_MAKE}"
        ) from exc
    try:
        os.link(tmp, p)
    except FileExistsError:
        pass  # another node made it first: use theirs
    except OSError as exc:
        raise HandoverSecretError(
            f"cannot create the default handover secret {p} ({exc.strerror}; the folder "
            f"must allow hard links); {HOW_TO_MAKE}"
        ) from exc
    finally:
        tmp.unlink(missing_ok=True)
    return p


def resolve_secret(path: str | os.PathLike | None) -> tuple[bytes, Path, bool]:
    """The secret a node signs or verifies with: ``path``'s, else the default's.

    Returns the secret, its file, and whether that is the per-user default. Both are checked
    alike by ``load_secret`` (owner-only, at least 16 bytes).
    """
    if path:
        return load_secret(path), Path(path), False
    p = ensure_default_secret()
    return load_secret(p), p, True


def make_secret_file(path: str | os.PathLike) -> Path:
    """Write a fresh random secret (32 bytes, hex) to ``path`` with mode 0600."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(p, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(secrets.token_hex(32) + "\n")
    os.chmod(p, 0o600)
    return p


@dataclass(frozen=True)
class Ticket:
    """What the token covers: the goal as sent, its deadline and the state it was checked at."""

    request_id: str
    kind: int
    position: tuple[float, float, float]
    object_id: str
    deadline_ns: int
    state_stamp_ns: int
    #: Admitted, but run only on a signed ``Release`` (signed: a held goal's token never
    #: verifies for the same goal unheld).
    held: bool = False

    def message(self) -> bytes:
        """A canonical encoding (floats by their exact repr)."""
        fields = [
            self.request_id,
            int(self.kind),
            [repr(float(v)) for v in self.position],
            self.object_id,
            int(self.deadline_ns),
            int(self.state_stamp_ns),
            bool(self.held),
        ]
        return json.dumps(fields, separators=(",", ":")).encode()


@dataclass(frozen=True)
class Release:
    """What a release's token covers: the held goal's action id, its request, the value."""

    goal_id: bytes  # the action goal id (16 bytes)
    request_id: str
    approved_value: float

    def message(self) -> bytes:
        """A canonical encoding, distinct from any ticket's (it starts with "release")."""
        fields = [
            "release",
            bytes(self.goal_id).hex(),
            self.request_id,
            repr(float(self.approved_value)),
        ]
        return json.dumps(fields, separators=(",", ":")).encode()


def sign(secret: bytes, ticket: Ticket | Release) -> str:
    """The token of ``ticket`` or a release (hex HMAC-SHA256)."""
    return hmac.new(secret, ticket.message(), hashlib.sha256).hexdigest()


def verify(secret: bytes, ticket: Ticket | Release, token: str) -> bool:
    """Whether ``token`` is the ticket's token (constant-time comparison)."""
    return bool(token) and hmac.compare_digest(sign(secret, ticket), str(token))


def main(argv: list[str] | None = None) -> None:
    """Command line: write a new hand-over secret file (mode 0600)."""
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument(
        "path",
        nargs="?",
        help=f"where to write the secret (default: make the per-user one, {default_secret_path()},"
        " if it does not exist, and print its path)",
    )
    args = ap.parse_args(argv)
    if args.path:
        print(f"wrote {make_secret_file(args.path)} (mode 600)")
    else:
        print(ensure_default_secret())


if __name__ == "__main__":
    main()
