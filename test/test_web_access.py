"""Who may reach the operator page: Host allowlist, Origin, token (salt_ros.ros.web_access)."""

from __future__ import annotations

import pytest

from salt_ros.ros.web_access import allowed_hosts, host_name, is_loopback, refusal

LOCAL = allowed_hosts([], "127.0.0.1")


@pytest.mark.parametrize(
    "address, loop",
    [
        ("127.0.0.1", True),
        ("::1", True),
        ("localhost", True),
        ("0.0.0.0", False),
        ("::", False),
        ("192.168.1.5", False),
        ("robot.local", False),
    ],
)
def test_only_loopback_addresses_count_as_loopback(address, loop):
    assert is_loopback(address) is loop


def test_host_names_lose_their_port_and_brackets():
    assert host_name("127.0.0.1:8080") == "127.0.0.1"
    assert host_name("[::1]:8080") == "::1"
    assert host_name("Robot.Local") == "robot.local"
    assert host_name("::1") == "::1"


def test_the_allowlist_holds_loopback_the_bound_address_and_what_is_added():
    assert LOCAL == {"localhost", "127.0.0.1", "::1"}
    assert "192.168.1.5" in allowed_hosts([], "192.168.1.5")
    wild = allowed_hosts(["Robot.local", " "], "0.0.0.0")
    assert "robot.local" in wild and "0.0.0.0" not in wild and "" not in wild


def test_a_rebinding_page_is_refused_although_its_origin_matches_its_host():
    # evil.example resolves to 127.0.0.1: the browser sends its own name as Host and Origin.
    headers = {"host": "evil.example:8080", "origin": "http://evil.example:8080"}
    why = refusal(headers, {}, LOCAL, None)
    assert why is not None and "'evil.example' is not allowed" in why and "allowed_hosts" in why


def test_another_sites_page_is_refused_and_a_script_without_origin_let_in():
    assert "another site" in refusal(
        {"host": "127.0.0.1:8080", "origin": "http://elsewhere.example"}, {}, LOCAL, None
    )
    assert refusal({"host": "127.0.0.1:8080"}, {}, LOCAL, None) is None
    assert (
        refusal({"host": "localhost:8080", "origin": "http://localhost:8080"}, {}, LOCAL, None)
        is None
    )


def test_beyond_loopback_the_token_is_required_and_compared_exactly():
    hosts = allowed_hosts(["robot.local"], "0.0.0.0")
    headers = {"host": "robot.local:8080"}
    assert "token is required" in refusal(headers, {}, hosts, "s3cret-token")
    assert "token is required" in refusal(
        headers, {"token": "s3cret-tokeX"}, hosts, "s3cret-token"
    )
    assert refusal(headers, {"token": "s3cret-token"}, hosts, "s3cret-token") is None
    # the Host check comes first: a right token from a foreign name is still refused
    assert "not allowed" in refusal(
        {"host": "evil.example"}, {"token": "s3cret-token"}, hosts, "s3cret-token"
    )
