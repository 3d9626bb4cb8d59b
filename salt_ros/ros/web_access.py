"""Who may reach the operator page: the Host allowlist, the Origin check and the token.

The page commands the robot, so every request is checked before it is served:

- **Host** must name an allowed host (loopback names and the bound address by default): a
  DNS-rebinding page, whose name resolves to this machine, sends its own name as Host and is
  refused, although its Origin then matches its Host.
- **Origin**, where a browser sends one (every WebSocket from a page), must be the page's own
  host: another site's page open in the operator's browser cannot command the robot.
- **Token**, whenever the page is served beyond loopback: the page and its WebSocket need
  ``?token=<secret>`` (the URL the node logs at start); compared in constant time.

Pure functions over header and query mappings, so they are tested without a server.
"""

from __future__ import annotations

import hmac
import ipaddress
from urllib.parse import urlsplit

#: The names a loopback-only page answers to by default.
LOOPBACK_NAMES = ("localhost", "127.0.0.1", "::1")


def is_loopback(address: str) -> bool:
    """Whether a bind address serves this machine only (a wildcard address does not)."""
    if address.strip().lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(address.strip().strip("[]")).is_loopback
    except ValueError:
        return False  # a host name other than localhost: assume it is reachable from outside


def allowed_hosts(extra: list[str], bind_address: str) -> frozenset[str]:
    """The allowlist: loopback names, the bound address (unless a wildcard) and ``extra``."""
    names = {*LOOPBACK_NAMES, *(h.strip().lower().strip("[]") for h in extra if h.strip())}
    bound = bind_address.strip().lower().strip("[]")
    if bound not in ("0.0.0.0", "::", ""):
        names.add(bound)
    return frozenset(names)


def host_name(host_header: str) -> str:
    """The host of a Host header, lower case, without port or IPv6 brackets."""
    h = host_header.strip().lower()
    if h.startswith("["):  # [::1]:8080
        return h[1:].split("]", 1)[0]
    if h.count(":") == 1:
        return h.split(":", 1)[0]
    return h


def refusal(headers, query, allowed: frozenset[str], token: str | None) -> str | None:
    """Why a request may not be served (None: it may). ``token`` None: none is required.

    A request without an Origin (a script, not a browser page) passes the Origin check.
    """
    host = host_name(headers.get("host", ""))
    if host not in allowed:
        return (
            f"host {host!r} is not allowed (allowed_hosts: {', '.join(sorted(allowed))}); "
            "add the name you open the page by to the web_interface's allowed_hosts"
        )
    origin = headers.get("origin")
    if origin and urlsplit(origin).netloc.lower() != headers.get("host", "").strip().lower():
        return f"origin {origin!r} is another site's"
    if token is not None:
        given = query.get("token", "")
        if not hmac.compare_digest(given.encode(), token.encode()):
            return "a token is required: open the URL the web_interface logged at start"
    return None
