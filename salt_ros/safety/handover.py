"""The signed, deadlined hand-over of a checked goal from the goal filter to the executor.

The filter attaches to every goal it hands over a deadline, the stamp of the state it checked
the goal against, and a token: the HMAC-SHA256 of all of these under a secret that only the
graph's processes can read (a file, mode 0600, named by the ``handover_secret_file``
parameter; there is no default secret). The executor refuses a goal whose token does not
verify (anyone else's goal), whose deadline has passed (a hand-over the filter gave up on and
answered "nothing executed"), or that it has run before (a replay). ROS-free.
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
    "path"
)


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

    def message(self) -> bytes:
        """A canonical encoding (floats by their exact repr)."""
        fields = [
            self.request_id,
            int(self.kind),
            [repr(float(v)) for v in self.position],
            self.object_id,
            int(self.deadline_ns),
            int(self.state_stamp_ns),
        ]
        return json.dumps(fields, separators=(",", ":")).encode()


def sign(secret: bytes, ticket: Ticket) -> str:
    """The token of ``ticket`` (hex HMAC-SHA256)."""
    return hmac.new(secret, ticket.message(), hashlib.sha256).hexdigest()


def verify(secret: bytes, ticket: Ticket, token: str) -> bool:
    """Whether ``token`` is the ticket's token (constant-time comparison)."""
    return bool(token) and hmac.compare_digest(sign(secret, ticket), str(token))


def main(argv: list[str] | None = None) -> None:
    """Command line: write a new hand-over secret file (mode 0600)."""
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("path", help="where to write the secret")
    args = ap.parse_args(argv)
    print(f"wrote {make_secret_file(args.path)} (mode 600)")


if __name__ == "__main__":
    main()
