"""SaltNode: an rclpy Node whose publishers and subscriptions cost its executor no event handlers.

Unless told otherwise, rclpy gives every publisher and subscription two QoS event handlers (a
peer whose QoS cannot match, a peer with another type), only to log a warning. Each is a
waitable that every spin of the executor adds to its wait set and checks again in Python: in
filter_with_monitor they were 20 of its wait set's entities (about 50), and an idle spin took
307-318 us with them against 190-192 us without (docs/graph.md). A node spins several times
per decision.

The warnings are kept: :meth:`SaltNode.check_peers` looks at the graph every ``QOS_CHECK_S``
on a timer and warns once for each peer endpoint whose QoS or type cannot match one of this
node's publishers or subscriptions, naming the peer. A caller that passes its own
``event_callbacks`` gets them as rclpy would.
"""

from __future__ import annotations

import copy

from rclpy.duration import Infinite
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import QoSCompatibility, qos_check_compatible

#: How often a node compares its publishers' and subscriptions' QoS and types with its peers', s
QOS_CHECK_S = 2.0


def as_the_graph_says(qos):
    """A copy of a QoS profile with durations left unspecified (0) written as infinite.

    The graph reports a peer's default deadline, lifespan and liveliness lease as infinite,
    while a profile of this process keeps them unspecified; ``qos_check_compatible`` takes an
    unspecified publisher deadline beside an infinite subscription deadline for an error.
    """
    out = copy.copy(qos)
    for field in ("deadline", "lifespan", "liveliness_lease_duration"):
        if getattr(out, field).nanoseconds == 0:
            setattr(out, field, Infinite)
    return out


def type_name(msg_type) -> str:
    """A message class's type as the graph names it: ``pkg/msg/Name``."""
    package, kind = msg_type.__module__.split(".")[:2]
    return f"{package}/{kind}/{msg_type.__name__}"


class SaltNode(Node):
    """A Node whose publishers and subscriptions have no default QoS event handlers."""

    def __init__(self, node_name: str, **kwargs):
        self._warned: set[tuple] = set()
        super().__init__(node_name, **kwargs)
        self.create_timer(QOS_CHECK_S, self.check_peers)

    def create_publisher(self, msg_type, topic, qos_profile, **kwargs):
        """As rclpy's, with no default event handlers (see the module)."""
        kwargs.setdefault("event_callbacks", PublisherEventCallbacks(use_default_callbacks=False))
        return super().create_publisher(msg_type, topic, qos_profile, **kwargs)

    def create_subscription(self, msg_type, topic, callback, qos_profile, **kwargs):
        """As rclpy's, with no default event handlers (see the module)."""
        kwargs.setdefault(
            "event_callbacks", SubscriptionEventCallbacks(use_default_callbacks=False)
        )
        return super().create_subscription(msg_type, topic, callback, qos_profile, **kwargs)

    def check_peers(self) -> list[str]:
        """Warn once per peer endpoint whose QoS or type cannot match ours; the new warnings."""
        said = []
        try:
            ends = [
                (pub, True, self.get_subscriptions_info_by_topic(pub.topic_name))
                for pub in self.publishers
            ] + [
                (sub, False, self.get_publishers_info_by_topic(sub.topic_name))
                for sub in self.subscriptions
            ]
        except RuntimeError:  # the context is going away: nothing to say
            return said
        for ours, offering, peers in ends:
            topic, ours_type = ours.topic_name, type_name(ours.msg_type)
            for info in peers:
                key = (topic, offering, tuple(info.endpoint_gid))
                if key in self._warned:
                    continue
                peer = f"{info.node_namespace.rstrip('/')}/{info.node_name}"
                if info.topic_type != ours_type:
                    text = (
                        f"{peer} {'subscribes to' if offering else 'publishes'} '{topic}' as "
                        f"{info.topic_type}, this node as {ours_type}: no messages will be "
                        f"{'sent to' if offering else 'received from'} it"
                    )
                else:
                    mine = as_the_graph_says(ours.qos_profile)
                    pub_qos, sub_qos = (
                        (mine, info.qos_profile) if offering else (info.qos_profile, mine)
                    )
                    ok, reason = qos_check_compatible(pub_qos, sub_qos)
                    if ok != QoSCompatibility.ERROR:
                        continue
                    why = "; ".join(
                        part.strip().removeprefix("ERROR:").strip()
                        for part in reason.split(";")
                        if part.strip().startswith("ERROR:")
                    )
                    text = (
                        f"{peer} {'requests' if offering else 'offers'} QoS on '{topic}' "
                        f"incompatible with this node's: no messages will be "
                        f"{'sent to' if offering else 'received from'} it ({why})"
                    )
                self._warned.add(key)
                self.get_logger().warn(text)
                said.append(text)
        return said
