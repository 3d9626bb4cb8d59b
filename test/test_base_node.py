"""SaltNode: no QoS event handlers in the executor's wait set, and the warnings kept.

Real rclpy and DDS in this process, in a domain of its own: a SaltNode beside plain rclpy
nodes whose publishers and subscriptions do or do not match its own.
"""

import os
import time

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Int32, String

from salt_ros.ros.base_node import SaltNode, type_name

RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
BEST_EFFORT = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)


@pytest.fixture
def ctx():
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=40 + os.getpid() % 30)
    nodes = []
    yield context, nodes
    for n in nodes:
        n.destroy_node()
    rclpy.shutdown(context=context)


def make(ctx, cls, name):
    context, nodes = ctx
    node = cls(name, context=context)
    nodes.append(node)
    return node


def discovered(node, topic, publishers: bool, n: int, timeout: float = 10.0) -> bool:
    """Wait until ``node`` sees ``n`` publishers (or subscriptions) of ``topic``, by name.

    A participant's endpoints can be discovered before the node names it announces (one run
    named the other process's node ``_NODE_NAME_UNKNOWN_``), so wait for both.
    """
    info = (
        node.get_publishers_info_by_topic if publishers else node.get_subscriptions_info_by_topic
    )
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        seen = info(topic)
        if len(seen) >= n and all("_UNKNOWN_" not in e.node_name for e in seen):
            return True
        time.sleep(0.05)
    return False


def test_its_publishers_and_subscriptions_add_no_waitables(ctx):
    salt, plain = make(ctx, SaltNode, "salt_probe"), make(ctx, Node, "plain_probe")
    for node in (salt, plain):
        node.create_publisher(Int32, "/probe/a", RELIABLE)
        node.create_subscription(Int32, "/probe/b", lambda _: None, RELIABLE)
    assert len(list(salt.waitables)) == 0
    assert len(list(plain.waitables)) >= 4  # what rclpy adds by default, and SaltNode does not


def test_a_peer_offering_incompatible_qos_is_warned_about_once(ctx):
    salt = make(ctx, SaltNode, "salt_probe")
    salt.create_subscription(Int32, "/probe/qos", lambda _: None, RELIABLE)
    peer = make(ctx, Node, "best_effort_talker")
    peer.create_publisher(Int32, "/probe/qos", BEST_EFFORT)
    assert discovered(salt, "/probe/qos", publishers=True, n=1)
    said = salt.check_peers()
    assert len(said) == 1, said
    assert said[0].startswith("/best_effort_talker offers QoS on '/probe/qos' incompatible")
    assert said[0].endswith(
        "no messages will be received from it (Best effort publisher and reliable subscription)"
    ), said[0]
    assert salt.check_peers() == []  # once per peer endpoint


def test_a_peer_requesting_incompatible_qos_and_one_of_another_type(ctx):
    salt = make(ctx, SaltNode, "salt_probe")
    salt.create_publisher(Int32, "/probe/out", BEST_EFFORT)
    make(ctx, Node, "reliable_listener").create_subscription(
        Int32, "/probe/out", lambda _: None, RELIABLE
    )
    # Another type on the same topic: from a participant of its own, as from another process
    other = rclpy.Context()
    rclpy.init(context=other, domain_id=ctx[0].get_domain_id())
    stranger = Node("string_listener", context=other)
    stranger.create_subscription(String, "/probe/out", lambda _: None, BEST_EFFORT)
    assert discovered(salt, "/probe/out", publishers=False, n=2)
    try:
        said = sorted(salt.check_peers())
    finally:
        stranger.destroy_node()
        rclpy.shutdown(context=other)
    assert len(said) == 2, said
    assert said[0].startswith("/reliable_listener requests QoS on '/probe/out' incompatible")
    assert said[1].startswith(
        "/string_listener subscribes to '/probe/out' as std_msgs/msg/String, this node as "
        "std_msgs/msg/Int32"
    )


def test_peers_with_default_qos_are_not_warned_about(ctx):
    """Default deadlines and leases: unspecified here, infinite as the graph reports them."""
    salt = make(ctx, SaltNode, "salt_probe")
    salt.create_publisher(Int32, "/probe/default_out", 10)
    salt.create_subscription(Int32, "/probe/default_in", lambda _: None, 10)
    peer = make(ctx, Node, "default_peer")
    peer.create_subscription(Int32, "/probe/default_out", lambda _: None, 10)
    peer.create_publisher(Int32, "/probe/default_in", 10)
    other = make(ctx, SaltNode, "salt_peer")  # and one SaltNode beside another
    other.create_subscription(Int32, "/probe/default_out", lambda _: None, 10)
    assert discovered(salt, "/probe/default_out", publishers=False, n=2)
    assert discovered(salt, "/probe/default_in", publishers=True, n=1)
    assert salt.check_peers() == []
    assert other.check_peers() == []


def test_matching_peers_are_not_warned_about_and_messages_flow(ctx):
    salt = make(ctx, SaltNode, "salt_probe")
    got = []
    salt.create_subscription(Int32, "/probe/ok", got.append, BEST_EFFORT)  # takes either
    talker = make(ctx, Node, "reliable_talker")
    pub = talker.create_publisher(Int32, "/probe/ok", RELIABLE)
    assert discovered(salt, "/probe/ok", publishers=True, n=1)
    assert salt.check_peers() == []
    ex = SingleThreadedExecutor(context=ctx[0])
    ex.add_node(salt)
    end = time.monotonic() + 10
    while not got and time.monotonic() < end:
        pub.publish(Int32(data=7))
        ex.spin_once(timeout_sec=0.1)
    ex.shutdown()
    assert got and got[0].data == 7


def test_type_name_is_the_graphs():
    assert type_name(Int32) == "std_msgs/msg/Int32"
