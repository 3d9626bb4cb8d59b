"""bag_recorder: records every topic of its namespace and /diagnostics to an MCAP bag.

Topics are discovered as they appear (every ``discovery_period`` s) and recorded as the CDR
bytes DDS delivered, in the rosbag2 layout, so the file is what ``ros2 bag record -s mcap``
would write. With no ``topic_prefixes`` it records the graph's namespace (``/salt/`` by default).
"""

from __future__ import annotations

import datetime as dt
import importlib
import sys
import threading

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from salt_ros.ros import interfaces as names
from salt_ros.ros.bags import BagWriter
from salt_ros.ros.common import declare, positive, run


def message_class(type_name: str):
    """The Python class of ``pkg/msg/Type``."""
    pkg, _, name = type_name.partition("/msg/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


class BagRecorder(Node):
    """The recorder node."""

    def __init__(self):
        super().__init__("bag_recorder", namespace=names.NAMESPACE)
        stamp = dt.datetime.now().strftime("%Y%m%d_%H%M%S")
        self.path = declare(self, "output", f"bags/session_{stamp}.mcap", "MCAP file to write")
        ns = self.get_namespace().rstrip("/") + "/"
        self.prefixes = declare(
            self, "topic_prefixes", [""], "record topics starting so ('' = the namespace)"
        )
        self.prefixes = [p or ns for p in self.prefixes] + [names.DIAGNOSTICS]
        # Latched topics get a transient-local subscription so their last value is kept.
        self.latched = {ns + t for t in names.LATCHED_TOPICS}
        period = declare(self, "discovery_period", 0.2, "s between topic scans", positive)
        self.writer = BagWriter(self.path)
        self.lock = threading.Lock()
        self.subs = {}
        self.create_timer(period, self.discover)
        self.discover()
        self.get_logger().info(f"recording to {self.path}")

    def discover(self) -> None:
        """Subscribe (raw) to every matching topic not yet recorded."""
        for topic, types in self.get_topic_names_and_types():
            if topic in self.subs or not any(topic.startswith(p) for p in self.prefixes):
                continue
            if "/_action/" in topic or "/_service/" in topic:
                continue  # hidden topics, as rosbag2 leaves them out by default
            type_name = types[0]
            try:
                cls = message_class(type_name)
            except (ImportError, AttributeError):
                self.get_logger().warn(f"cannot record {topic}: unknown type {type_name}")
                self.subs[topic] = None
                continue
            qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
            if topic in self.latched:
                qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
            self.subs[topic] = self.create_subscription(
                cls,
                topic,
                lambda data, t=topic, n=type_name: self.write(t, n, data),
                qos,
                raw=True,
            )

    def write(self, topic: str, type_name: str, data: bytes) -> None:
        """Append one message with the receive time as log time."""
        with self.lock:
            self.writer.add(topic, type_name, data, self.get_clock().now().nanoseconds)

    def destroy_node(self) -> None:
        """Finish the bag (summary, statistics) before the node goes."""
        with self.lock:
            self.writer.close()
        # The ROS context may already be shut down here (Ctrl-C): report on stderr, not rosout.
        print(f"[bag_recorder] wrote {self.writer.count} messages to {self.path}", file=sys.stderr)
        super().destroy_node()


def main() -> None:
    """Entry point: ``ros2 run salt_ros bag_recorder``."""
    run(BagRecorder, threads=1)


if __name__ == "__main__":
    main()
