"""bag_recorder: records every topic of its namespace and /diagnostics to an MCAP bag.

Topics are discovered as they appear (every ``discovery_period`` s), once they have a
publisher, and recorded as the CDR bytes DDS delivered, in the rosbag2 layout, so the file is
what ``ros2 bag record -s mcap`` would write: each topic with the QoS profiles its publishers
offer (from discovery, as rosbag2 takes them) and its type hash, and the bag's metadata record
at the end. As rosbag2 does, the recorder asks for transient-local durability where every
publisher offers it (a latched topic such as ``active_goal``, whose last value is then
recorded too) and for reliable delivery where every publisher is reliable.

``output`` ending in ``.mcap`` writes that file; any other path a rosbag2 directory
(``<dir>/<dir>_0.mcap`` and ``metadata.yaml``). With no ``topic_prefixes`` it records the
graph's namespace (``/salt/`` by default).
"""

from __future__ import annotations

import datetime as dt
import importlib
import sys
import threading

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from salt_ros.ros import interfaces as names
from salt_ros.ros.bags import BagError, BagWriter, qos_profile, type_hash
from salt_ros.ros.base_node import SaltNode
from salt_ros.ros.common import ParameterError, declare, describing, positive, run


def message_class(type_name: str):
    """The Python class of ``pkg/msg/Type``."""
    pkg, _, name = type_name.partition("/msg/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def offered_profile(qos) -> dict:
    """An rclpy QoSProfile (as discovery reports a publisher's) in rosbag2's bag form."""
    return qos_profile(
        history=qos.history.short_key,
        depth=qos.depth,
        reliability=qos.reliability.short_key,
        durability=qos.durability.short_key,
        deadline_ns=qos.deadline.nanoseconds,
        lifespan_ns=qos.lifespan.nanoseconds,
        liveliness=qos.liveliness.short_key,
        liveliness_lease_duration_ns=qos.liveliness_lease_duration.nanoseconds,
        avoid_ros_namespace_conventions=qos.avoid_ros_namespace_conventions,
    )


def request_for(offers: list) -> QoSProfile:
    """The subscription QoS that receives from every offer (rosbag2's rule)."""
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    if not all(o.reliability == ReliabilityPolicy.RELIABLE for o in offers):
        qos.reliability = ReliabilityPolicy.BEST_EFFORT
    if offers and all(o.durability == DurabilityPolicy.TRANSIENT_LOCAL for o in offers):
        qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
    return qos


class BagRecorder(SaltNode):
    """The recorder node."""

    def __init__(self):
        super().__init__("bag_recorder", namespace=names.NAMESPACE)
        stamp = dt.datetime.now().strftime("%Y%m%d_%H%M%S")
        self.path = declare(
            self,
            "output",
            f"bags/session_{stamp}.mcap",
            "bag to write: a .mcap file, or (any other path) a rosbag2 directory",
        )
        ns = self.get_namespace().rstrip("/") + "/"
        self.prefixes = declare(
            self, "topic_prefixes", [""], "record topics starting so ('' = the namespace)"
        )
        self.prefixes = [p or ns for p in self.prefixes] + [names.DIAGNOSTICS]
        #: Topics the graph latches: a warning if their publishers do not offer that.
        self.latched = {ns + t for t in names.LATCHED_TOPICS}
        period = declare(self, "discovery_period", 0.2, "s between topic scans", positive)
        self.lock = threading.Lock()
        self.subs = {}
        if describing():  # --help: the parameters only, no bag file
            return
        try:
            self.writer = BagWriter(self.path)
        except (BagError, OSError) as exc:
            raise ParameterError(f"parameter 'output' = {self.path!r}: {exc}") from exc
        self.create_timer(period, self.discover)
        self.discover()
        self.get_logger().info(f"recording to {self.path}")

    def discover(self) -> None:
        """Subscribe (raw) to every matching topic not yet recorded that has a publisher."""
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
            pubs = self.get_publishers_info_by_topic(topic)
            if not pubs:
                continue  # nothing to record yet, and no offer to record: the next scan
            offers = [p.qos_profile for p in pubs]
            hashes = {str(p.topic_type_hash) for p in pubs} - {"INVALID"}
            digest = sorted(hashes)[0] if hashes else type_hash(type_name)
            qos = request_for(offers)
            if topic in self.latched and qos.durability != DurabilityPolicy.TRANSIENT_LOCAL:
                self.get_logger().warn(f"{topic} is not latched by all of its publishers")
            profiles = [offered_profile(o) for o in offers]
            with self.lock:
                self.writer.add_topic(topic, type_name, profiles, digest)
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
        """Finish the bag (metadata record, summary, statistics) before the node goes."""
        writer = getattr(self, "writer", None)  # none when built for --help
        if writer is not None:
            with self.lock:
                writer.close()
            # The ROS context may already be shut down here (Ctrl-C): stderr, not rosout.
            print(f"[bag_recorder] wrote {writer.count} messages to {self.path}", file=sys.stderr)
        super().destroy_node()


def main() -> None:
    """Entry point: ``ros2 run salt_ros bag_recorder`` (Ctrl-C finishes the bag and exits).

    An output it cannot write is refused at start, under the node's name, with exit code 2.
    """
    run(BagRecorder, threads=1, name="bag_recorder")


if __name__ == "__main__":
    main()
