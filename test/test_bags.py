"""MCAP bags in the rosbag2 layout: the shipped session bag, round trips, and the session.

Protects what the bag writer puts on disk: the rosbag2 layout (profile, schemas, channels,
statistics), and that a bag recorded here, with messages of every salt_msgs type, decodes with
an independent decoder (mcap + mcap_ros2, which reads the schema text in the file, not rclpy)
to exactly the messages written: every field, in order, on the right topic, with the right
schema name, log time and count; once written with the writer itself, once recorded by the
real bag_recorder node from a publisher. The shipped bag is checked for the layout and decoded
the same way, and the session and replay commands are run end to end.

What rosbag2 (Jazzy, MCAP storage) reads beyond the messages is checked with a second
independent reader, rosbags (its own MCAP parser, and the custom types registered only from the
schema text in the file): each channel's ``offered_qos_profiles`` (the latched topic reads back
transient-local, so ``ros2 bag play`` latches it again) and ``topic_type_hash`` (equal to the
hash rclpy reports for the type, and to the one rosbags computes from the definition), the
``rosbag2`` metadata record (YAML, with the right counts), and the rosbag2 directory layout
(``metadata.yaml``). The replay's republishing offers the recorded QoS (a late subscriber gets
the latched value).
"""

import json
import math
import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest
import yaml
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import deserialize_message, serialize_message
from salt_msgs.msg import (
    ActionStamped,
    ExecutionOutcome,
    GoalRequest,
    GoalSuggestion,
    MonitorStatus,
    StateStamped,
)
from std_msgs.msg import Header

from salt_ros.ros import interfaces as names
from salt_ros.ros.bags import (
    INFINITE,
    SEPARATOR,
    BagWriter,
    bag_metadata,
    bag_summary,
    bag_topics,
    message_definition,
    qos_profile,
    read_bag,
    type_hash,
)

BAG = Path(__file__).parents[1] / "bags" / "nav_session.mcap"
MANIP_BAG = BAG.with_name("manip_session.mcap")


def test_definition_text_concatenates_dependencies_like_rosbag2():
    text = message_definition("salt_msgs/msg/GoalSuggestion")
    assert text.startswith("# The goal filter's decision")
    for dep in (
        "std_msgs/Header",
        "builtin_interfaces/Time",
        "salt_msgs/GoalRequest",
        "geometry_msgs/Point",
    ):
        assert f"{SEPARATOR}\nMSG: {dep}\n" in text
    assert text.count("MSG: ") == 4


def test_shipped_session_bag_has_the_rosbag2_layout():
    with open(BAG, "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
    assert summary.statistics.message_count > 100
    for schema in summary.schemas.values():
        assert schema.encoding == "ros2msg" and "/msg/" in schema.name
    for channel in summary.channels.values():
        assert channel.message_encoding == "cdr"
    topics = bag_summary(BAG)["topics"]
    for t in (
        "/salt/goal_request",
        "/salt/suggestion",
        "/salt/state",
        "/salt/outcome",
        "/diagnostics",
    ):
        assert topics.get(t, 0) > 0, t


def test_every_message_decodes_with_an_independent_decoder():
    factory = DecoderFactory()
    n = 0
    with open(BAG, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            decoder = factory.decoder_for(channel.message_encoding, schema)
            decoder(message.data)
            n += 1
    assert n == bag_summary(BAG)["messages"]


@pytest.mark.parametrize("bag", [BAG, MANIP_BAG], ids=["nav", "manip"])
def test_shipped_bags_read_like_rosbag2s_in_rosbags(bag):
    """What ``ros2 bag info`` / ``play`` would show for the shipped sessions: every message
    decodes in rosbags from the file's own schemas, each topic has its publishers' offers (the
    latched goal transient-local, everything reliable) and its type's hash, and the metadata
    record agrees with the statistics."""
    from rosbags.interfaces import QosDurability, QosReliability

    conns, back, store = _read_with_rosbags(bag)
    summary = bag_summary(bag)
    assert len(back) == summary["messages"] > 100
    chans, records, _ = _channels(bag)
    for topic, conn in conns.items():
        offers = conn.ext.offered_qos_profiles
        assert offers and all(o.reliability == QosReliability.RELIABLE for o in offers), topic
        latched = topic == f"{names.NAMESPACE}/{names.ACTIVE_GOAL}"
        want = QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE
        assert all(o.durability == want for o in offers), topic
        digest = chans[topic][1]["topic_type_hash"]
        assert digest == type_hash(conn.msgtype) == store.hash_rihs01(conn.msgtype), topic
    assert f"{names.NAMESPACE}/{names.ACTIVE_GOAL}" in conns
    meta = yaml.safe_load(dict(records)["rosbag2"]["serialized_metadata"])
    assert meta["message_count"] == summary["messages"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    assert {
        x["topic_metadata"]["name"]: x["message_count"] for x in meta["topics_with_message_count"]
    } == summary["topics"]
    assert meta["starting_time"]["nanoseconds_since_epoch"] == summary["start_ns"]
    assert meta["duration"]["nanoseconds"] == summary["end_ns"] - summary["start_ns"]


# ------------------------------------------------------------------ a bag recorded here
def _header(k, frame="world"):
    # Stamps that use the whole range of both fields (int32 sec, nanosec below 1e9).
    return Header(stamp=Time(sec=1_797_205_767 + k, nanosec=999_999_999 - 7 * k), frame_id=frame)


def _goal(k, kind=GoalRequest.CONTINUOUS, intent=""):
    g = GoalRequest(header=_header(k), request_id=f"req-{k}", kind=kind, intent=intent)
    g.position.x, g.position.y, g.position.z = 3.0, -2.75 + 0.5 * k, -0.0
    g.object_id = "red_mug" if kind == GoalRequest.DISCRETE else ""
    return g


def _session_messages():
    """(topic, type name, message) in publication order: every salt_msgs type, one topic type
    shared by two topics, strings (empty, unicode), float64 arrays, NaN and nested headers."""
    out = []
    for k in range(4):
        out.append(
            (
                "/salt/state",
                "salt_msgs/msg/StateStamped",
                StateStamped(
                    header=_header(k),
                    env="dubins",
                    state=[-3.0 + k, 1e-300 * k, -math.pi / (k + 1)],
                    names=["x", "y", "phi"],
                    step=k,
                    done=k == 3,
                ),
            )
        )
        out.append(
            (
                "/salt/action",
                "salt_msgs/msg/ActionStamped",
                ActionStamped(
                    header=_header(k, frame=""),
                    state_stamp=Time(sec=-k, nanosec=k),
                    action=[-2.0 + k / 3] * (k % 3),  # an empty array too
                ),
            )
        )
    requests = [_goal(10), _goal(11, GoalRequest.DISCRETE, "drinking soup ☕, très chaud")]
    for g in requests:
        out.append(("/salt/goal_request", "salt_msgs/msg/GoalRequest", g))
    out.append(("/salt/active_goal", "salt_msgs/msg/GoalRequest", requests[0]))
    out.append(
        (
            "/salt/suggestion",
            "salt_msgs/msg/GoalSuggestion",
            GoalSuggestion(
                header=_header(20),
                request_id="req-10",
                status=GoalSuggestion.ALTERNATIVE,
                requested=requests[0],
                proposed=_goal(21),
                requested_value=0.375,
                proposed_value=-1.5e-3,
                distance=0.5,
                candidates_evaluated=4_294_967_295,
                reason="unsafe: V = 0.375 > 0",
            ),
        )
    )
    out.append(
        (
            "/salt/suggestion",
            "salt_msgs/msg/GoalSuggestion",
            GoalSuggestion(
                header=_header(22),
                request_id="req-11",
                status=GoalSuggestion.INVALID,
                requested=requests[1],
                requested_value=math.nan,
                proposed_value=math.nan,
                distance=math.nan,
                reason="unknown object: teapot",
            ),
        )
    )
    out.append(
        (
            "/salt/monitor",
            "salt_msgs/msg/MonitorStatus",
            MonitorStatus(
                header=_header(30),
                state_stamp=Time(sec=2_147_483_647, nanosec=1),
                goal=requests[0],
                value=-0.25,
                safe=True,
                threshold=0.0,
                model="salt value.pt sha256:0123abcd",
            ),
        )
    )
    out.append(
        (
            "/salt/outcome",
            "salt_msgs/msg/ExecutionOutcome",
            ExecutionOutcome(
                header=_header(40),
                request_id="req-10",
                goal=_goal(41),
                outcome=2,
                reason="timed out after 300 steps",
                steps=300,
                final_state=[2.875, -0.125, 0.0078125],
            ),
        )
    )
    status = [
        DiagnosticStatus(
            level=bytes([lvl]),
            name=f"salt_ros/node_{lvl}",
            message="ok" if lvl == 0 else "stale state",
            hardware_id="salt_ros",
            values=[KeyValue(key=f"k{i}", value=str(i / 4)) for i in range(lvl + 1)],
        )
        for lvl in (0, 1, 2)
    ]
    out.append(
        (
            "/diagnostics",
            "diagnostic_msgs/msg/DiagnosticArray",
            DiagnosticArray(header=_header(50, frame=""), status=status),
        )
    )
    return out


def _assert_same(decoded, msg, path):
    """Every field of the rclpy message ``msg``, in its order, equals the decoded one."""
    fields = msg.get_fields_and_field_types()
    # mcap_ros2 builds a class per schema type whose slots are its fields, in the schema's order.
    assert list(type(decoded).__slots__) == list(fields), f"{path}: fields or their order differ"
    for name, kind in fields.items():
        want, got, where = getattr(msg, name), getattr(decoded, name), f"{path}.{name}"
        if kind.startswith("sequence<") or kind.endswith("]"):
            want = list(want)
            assert isinstance(got, list) and len(got) == len(want), where
            for i, (g, w) in enumerate(zip(got, want, strict=True)):
                _assert_same_value(g, w, f"{where}[{i}]")
        else:
            _assert_same_value(got, want, where)


def _assert_same_value(got, want, where):
    if hasattr(want, "get_fields_and_field_types"):
        _assert_same(got, want, where)
    elif isinstance(want, float):
        assert isinstance(got, float), where
        if math.isnan(want):
            assert math.isnan(got), where
        else:
            assert got == want and math.copysign(1, got) == math.copysign(1, want), where
    elif isinstance(want, bytes):  # byte fields (DiagnosticStatus.level): rclpy gives bytes
        assert bytes([got]) == want, where
    else:
        assert type(got) is type(want) and got == want, where


# ------------------------------------------------------------------ rosbags, the second reader
#: What the graph's latched publisher offers (as DDS discovery reports it: no history, depth 0).
LATCHED_OFFER = qos_profile(history="unknown", depth=0, durability="transient_local")
VOLATILE_OFFER = qos_profile(history="unknown", depth=0)


def _rosbags_store(connections):
    """A rosbags type store holding only the types defined by the bag's own schema texts."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.EMPTY)
    for c in connections:
        main, *deps = c.msgdef.data.split(SEPARATOR + "\n")
        types = get_types_from_msg(main, c.msgtype)
        for dep in deps:
            head, _, body = dep.partition("\n")
            pkg, name = head.removeprefix("MSG: ").split("/")
            types.update(get_types_from_msg(body, f"{pkg}/msg/{name}"))
        store.register(types)
    return store


def _read_with_rosbags(path):
    """(connections by topic, [(topic, msgtype, decoded, timestamp)], type store) by rosbags."""
    from rosbags.rosbag2 import Reader

    with Reader(path) as reader:
        conns = {c.topic: c for c in reader.connections}
        store = _rosbags_store(reader.connections)
        back = [
            (c.topic, c.msgtype, _rosbags_decode(store, raw, c.msgtype), t)
            for c, t, raw in reader.messages()
        ]
    return conns, back, store


def _rosbags_decode(store, raw, msgtype):
    """rosbags' CDR decoding, which must consume the message up to its final alignment.

    rosbags' own ``deserialize_cdr`` also rejects more than 3 bytes after the last field, but
    Fast-CDR (which serialized these messages, as DDS does in a real graph) pads an empty
    float64 sequence to 8 bytes: up to 7 trailing padding bytes are what CDR allows here.
    """
    assert raw[:2] == b"\x00\x01", "little-endian plain CDR"
    decoded, pos = store.get_msgdef(msgtype).deserialize_cdr_le(
        raw[4:], 0, store.get_msgdef(msgtype).cls, store
    )
    assert 0 <= len(raw) - 4 - pos < 8, f"{msgtype}: {len(raw) - 4 - pos} bytes left over"
    return decoded


def _assert_same_rosbags(got, want, where):
    """A rosbags-decoded value equals the rclpy one: every field, in order, recursively."""
    if hasattr(want, "get_fields_and_field_types"):
        fields = list(want.get_fields_and_field_types())
        # rosbags' dataclasses also hold the constants (upper case in ROS) and the type name.
        slots = [f for f in got.__dataclass_fields__ if f != "__msgtype__" and not f.isupper()]
        assert slots == fields, f"{where}: fields or their order differ"
        for name in fields:
            _assert_same_rosbags(getattr(got, name), getattr(want, name), f"{where}.{name}")
    elif isinstance(want, str | bool | int):
        assert got == want and isinstance(got, type(want)), where
    elif isinstance(want, float):
        assert isinstance(got, float), where
        assert (math.isnan(got) and math.isnan(want)) or (
            got == want and math.copysign(1, got) == math.copysign(1, want)
        ), where
    elif isinstance(want, bytes):  # byte fields: rclpy gives bytes, rosbags an int
        assert bytes([got]) == want, where
    else:  # sequences and arrays (rclpy: list or array.array; rosbags: list or numpy array)
        got, want = list(got), list(want)
        assert len(got) == len(want), where
        for i, (g, w) in enumerate(zip(got, want, strict=True)):
            _assert_same_rosbags(g.item() if hasattr(g, "item") else g, w, f"{where}[{i}]")


def test_a_bag_recorded_here_decodes_independently_to_what_was_written(tmp_path):
    written = _session_messages()
    t0 = 1_797_205_767_663_042_275  # ns since the epoch: above 2**32 s, all 64 bits used
    times = [t0 + 1_000_003 * k + (k * k) % 7 for k in range(len(written))]
    # Serialized once: CDR padding bytes are not zeroed by rclpy, so a second serialization
    # of the same message need not be byte-identical.
    cdrs = [serialize_message(msg) for _, _, msg in written]
    path = tmp_path / "fresh.mcap"
    with BagWriter(path) as w:
        w.add_topic("/salt/active_goal", "salt_msgs/msg/GoalRequest", [LATCHED_OFFER])
        for (topic, type_name, _), cdr, t in zip(written, cdrs, times, strict=True):
            w.add(topic, type_name, cdr, t)
    assert w.count == len(written)

    factory = DecoderFactory()
    back = []
    with open(path, "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            assert schema.encoding == "ros2msg" and channel.message_encoding == "cdr"
            decoded = factory.decoder_for(channel.message_encoding, schema)(message.data)
            back.append((channel.topic, schema.name, message, decoded))

    # Nothing dropped, added or reordered; each on its topic, under its type, at its time.
    assert [(t, n) for t, n, _, _ in back] == [(t, n) for t, n, _ in written]
    assert [m.log_time for _, _, m, _ in back] == times
    assert [m.publish_time for _, _, m, _ in back] == times
    for k, ((topic, _, msg), (_, _, message, decoded)) in enumerate(
        zip(written, back, strict=True)
    ):
        assert message.data == cdrs[k], f"message {k} on {topic}: bytes differ"
        _assert_same(decoded, msg, f"message {k} on {topic}")
    # A guard on the comparison itself: a few decoded values spelled out.
    assert back[-1][3].status[2].values[2].value == "0.5"
    assert back[9][3].intent == "drinking soup ☕, très chaud"
    assert back[11][3].candidates_evaluated == 4_294_967_295
    assert back[11][3].proposed.position.y == 7.75

    # The summary: counts per topic, one schema per type, every channel under its type.
    types = {topic: type_name for topic, type_name, _ in written}
    counts = {t: sum(1 for w in written if w[0] == t) for t in types}
    st = summary.statistics
    assert st.message_count == len(written)
    assert st.message_start_time == times[0] and st.message_end_time == times[-1]
    assert {summary.channels[c].topic: n for c, n in st.channel_message_counts.items()} == counts
    assert sorted(s.name for s in summary.schemas.values()) == sorted(set(types.values()))
    assert {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()} == (
        types
    )
    assert bag_summary(path)["topics"] == counts
    # The project's own reader sees the same (log-time order is the written order here).
    assert [(m.topic, m.type_name, m.cdr, m.log_time_ns) for m in read_bag(path)] == [
        (t, n, cdr, ts) for (t, n, _), cdr, ts in zip(written, cdrs, times, strict=True)
    ]


def _write_session(path):
    """The session messages written with the writer (offers as a graph's publishers make):
    (written, cdrs, times)."""
    written = _session_messages()
    t0 = 1_797_205_767_663_042_275
    times = [t0 + 1_000_003 * k + (k * k) % 7 for k in range(len(written))]
    cdrs = [serialize_message(msg) for _, _, msg in written]
    with BagWriter(path) as w:
        for (topic, type_name, _), cdr, t in zip(written, cdrs, times, strict=True):
            offer = LATCHED_OFFER if topic == "/salt/active_goal" else VOLATILE_OFFER
            w.add_topic(topic, type_name, [offer, offer] if topic == "/diagnostics" else [offer])
            w.add(topic, type_name, cdr, t)
    return written, cdrs, times


def _channels(mcap_file):
    """{topic: (schema name, channel metadata)} and the 'rosbag2' metadata records, by mcap."""
    with open(mcap_file, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        records = [(m.name, m.metadata) for m in reader.iter_metadata()]
    chans = {
        c.topic: (summary.schemas[c.schema_id].name, c.metadata) for c in summary.channels.values()
    }
    return chans, records, summary


@pytest.mark.parametrize("layout", ["single.mcap", "rosbag2_dir"])
def test_a_bag_written_here_reads_like_rosbag2s_in_rosbags(tmp_path, layout):
    """rosbags decodes every message (types only from the file's schemas), sees each offered
    QoS (the latched topic transient-local) and the type hashes, and the metadata record holds
    the bag's metadata with the right counts; as one .mcap file and as a rosbag2 directory."""
    from rosbags.interfaces import QosDurability, QosHistory, QosReliability

    path = tmp_path / layout
    written, cdrs, times = _write_session(path)
    mcap_file = path if layout.endswith(".mcap") else path / "rosbag2_dir_0.mcap"
    assert mcap_file.is_file() and (layout.endswith(".mcap") or len(list(path.iterdir())) == 2)

    conns, back, store = _read_with_rosbags(path)
    assert [(t, n) for t, n, _, _ in back] == [(t, n) for t, n, _ in written]
    assert [ts for _, _, _, ts in back] == times
    for k, ((topic, _, msg), (_, _, decoded, _)) in enumerate(zip(written, back, strict=True)):
        _assert_same_rosbags(decoded, msg, f"message {k} on {topic}")
    assert back[9][2].intent == "drinking soup ☕, très chaud"  # a guard on the comparison

    types = {t: n for t, n, _ in written}
    counts = {t: sum(1 for w in written if w[0] == t) for t in types}
    assert set(conns) == set(types)
    for topic, conn in conns.items():
        offers = conn.ext.offered_qos_profiles
        assert len(offers) == (2 if topic == "/diagnostics" else 1), topic
        latched = topic == "/salt/active_goal"
        want = QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE
        assert [o.durability for o in offers] == [want] * len(offers), topic
        assert offers[0].reliability == QosReliability.RELIABLE
        assert offers[0].history == QosHistory.UNKNOWN and offers[0].depth == 0
        assert (offers[0].deadline.sec, offers[0].deadline.nsec) == (9_223_372_036, 854_775_807)

    chans, records, summary = _channels(mcap_file)
    for topic, (schema, meta) in chans.items():
        assert set(meta) == {"offered_qos_profiles", "topic_type_hash"}, topic
        digest = meta["topic_type_hash"]
        # The hash is the one rosidl generated for the type, and the one rosbags computes from
        # the definition text in the file.
        assert digest == type_hash(schema) == store.hash_rihs01(schema), topic
        assert digest.startswith("RIHS01_") and len(digest) == 7 + 64
        assert meta["offered_qos_profiles"].startswith("- history: unknown\n")
    assert (
        chans["/salt/active_goal"][1]["topic_type_hash"]
        == (chans["/salt/goal_request"][1]["topic_type_hash"])
    )
    assert (
        chans["/salt/state"][1]["topic_type_hash"] != chans["/salt/action"][1]["topic_type_hash"]
    )

    # The rosbag2 metadata record: exactly one, the metadata YAML with the right counts.
    assert [name for name, _ in records] == ["rosbag2"] and list(records[0][1]) == [
        "serialized_metadata"
    ]
    meta = yaml.safe_load(records[0][1]["serialized_metadata"])
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    assert meta["message_count"] == len(written) == summary.statistics.message_count
    assert meta["starting_time"] == {"nanoseconds_since_epoch": times[0]}
    assert meta["duration"] == {"nanoseconds": times[-1] - times[0]}
    assert meta["relative_file_paths"] == [mcap_file.name]
    assert meta["files"] == [
        {
            "path": mcap_file.name,
            "starting_time": {"nanoseconds_since_epoch": times[0]},
            "duration": {"nanoseconds": times[-1] - times[0]},
            "message_count": len(written),
        }
    ]
    assert (meta["compression_format"], meta["compression_mode"]) == ("", "")
    assert meta["custom_data"] == {} and meta["ros_distro"]
    by_topic = {x["topic_metadata"]["name"]: x for x in meta["topics_with_message_count"]}
    assert {t: x["message_count"] for t, x in by_topic.items()} == counts
    for topic, x in by_topic.items():
        tm = x["topic_metadata"]
        assert tm["type"] == types[topic] and tm["serialization_format"] == "cdr"
        assert tm["type_description_hash"] == chans[topic][1]["topic_type_hash"]
        assert tm["offered_qos_profiles"] == yaml.safe_load(
            chans[topic][1]["offered_qos_profiles"]
        )
    assert by_topic["/salt/active_goal"]["topic_metadata"]["offered_qos_profiles"] == [
        {
            "history": "unknown",
            "depth": 0,
            "reliability": "reliable",
            "durability": "transient_local",
            "deadline": INFINITE,
            "lifespan": INFINITE,
            "liveliness": "automatic",
            "liveliness_lease_duration": INFINITE,
            "avoid_ros_namespace_conventions": False,
        }
    ]
    assert bag_metadata(path) == meta
    if not layout.endswith(".mcap"):  # the directory's metadata.yaml says the same
        on_disk = yaml.safe_load((path / "metadata.yaml").read_text())
        assert on_disk == {"rosbag2_bagfile_information": meta}
        assert {c.topic: c.digest for c in conns.values()} == {
            t: m["topic_type_hash"] for t, (_, m) in chans.items()
        }
    # The project's own readers take either layout.
    assert [m.cdr for m in read_bag(path)] == cdrs
    assert bag_summary(path)["topics"] == counts
    assert bag_topics(path)["/salt/active_goal"]["offered_qos_profiles"] == [LATCHED_OFFER]


def _spin_until(executor, done, what, deadline_s=30.0):
    """Spin until done() (a hang detector, not a speed bound)."""
    end = time.monotonic() + deadline_s
    while not done():
        assert time.monotonic() < end, f"still waiting after {deadline_s} s for {what}"
        executor.spin_once(timeout_sec=0.05)


@pytest.mark.graph
@pytest.mark.timeout(180)
def test_the_recorder_node_records_what_was_published(tmp_path):
    """The real bag_recorder node, in this process on a domain of its own, records raw what a
    publisher sends, into a rosbag2 directory; the bag decodes independently (mcap_ros2 and
    rosbags) to the published messages, with the QoS the publishers offered (the latched
    topic's value, published before the recorder started, is recorded and reads back
    transient-local) and the type hashes rclpy reports."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosbags.interfaces import QosDurability

    from salt_ros.ros.nodes.bag_recorder import BagRecorder

    # A prefix of our own: the recorder ignores any other graph on the machine.
    prefix = f"/salt_bagtest_{uuid.uuid4().hex[:8]}/"
    bag = tmp_path / "recorded"
    args = ["--ros-args", "-p", f"output:={bag}", "-p", f"topic_prefixes:=['{prefix}']"]
    args += ["-p", "discovery_period:=0.05"]
    written = [(prefix + t.rsplit("/", 1)[1], n, m) for t, n, m in _session_messages()]
    types = {t: n for t, n, _ in written}
    latched = prefix + names.ACTIVE_GOAL
    rclpy.init(args=args, domain_id=215 + os.getpid() % 18)  # 215-232: valid, rarely used
    try:
        executor = SingleThreadedExecutor()
        source = rclpy.create_node(f"bagtest_{uuid.uuid4().hex[:8]}")
        executor.add_node(source)
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        pubs = {}
        for topic in types:
            cls = type(next(m for t, _, m in written if t == topic))
            pubs[topic] = source.create_publisher(
                cls, topic, names.LATCHED if topic == latched else qos
            )
        rclpy_hashes = {
            t: {str(i.topic_type_hash) for i in source.get_publishers_info_by_topic(t)}
            for t in types
        }
        before = time.time_ns()
        early = [(t, m) for t, _, m in written if t == latched]
        for topic, msg in early:  # before the recorder exists: only latching can deliver it
            pubs[topic].publish(msg)
        recorder = BagRecorder()
        executor.add_node(recorder)
        _spin_until(
            executor,
            lambda: all(p.get_subscription_count() > 0 for p in pubs.values()),
            "the recorder to subscribe to every topic",
        )
        for topic, _, msg in written:
            if topic != latched:
                pubs[topic].publish(msg)
        _spin_until(executor, lambda: recorder.writer.count >= len(written), "the messages")
        after = time.time_ns()
        executor.remove_node(recorder)
        recorder.destroy_node()  # writes the summary
        source.destroy_node()
        executor.shutdown()
    finally:
        rclpy.try_shutdown()
    assert len(early) == 1

    mcap_file = bag / "recorded_0.mcap"
    assert sorted(p.name for p in bag.iterdir()) == ["metadata.yaml", "recorded_0.mcap"]
    factory = DecoderFactory()
    back = {t: [] for t in types}
    with open(mcap_file, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        last = 0
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            assert schema.name == types[channel.topic]
            assert before <= message.log_time <= after and message.log_time >= last
            assert message.publish_time == message.log_time
            last = message.log_time
            decoded = factory.decoder_for(channel.message_encoding, schema)(message.data)
            back[channel.topic].append(decoded)
    # Per topic in publication order (the order across topics is the order of arrival).
    for topic in types:
        sent = [m for t, _, m in written if t == topic]
        assert len(back[topic]) == len(sent), topic
        for k, (decoded, msg) in enumerate(zip(back[topic], sent, strict=True)):
            _assert_same(decoded, msg, f"{topic} #{k}")
    assert summary.statistics.message_count == len(written)
    assert {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()} == (
        types
    )

    # rosbags, on the rosbag2 directory: every message, the offers, the hashes, the counts.
    conns, rb_back, store = _read_with_rosbags(bag)
    for topic in types:
        sent = [m for t, _, m in written if t == topic]
        got = [d for t, _, d, _ in rb_back if t == topic]
        assert len(got) == len(sent), topic
        for k, (decoded, msg) in enumerate(zip(got, sent, strict=True)):
            _assert_same_rosbags(decoded, msg, f"{topic} #{k} (rosbags)")
    for topic, conn in conns.items():
        (offer,) = conn.ext.offered_qos_profiles  # one publisher each
        want = QosDurability.TRANSIENT_LOCAL if topic == latched else QosDurability.VOLATILE
        assert offer.durability == want, topic
        # The hash rclpy reports for the type, in the channel and in metadata.yaml.
        assert {conn.digest} == rclpy_hashes[topic], topic
        assert type_hash(types[topic]) == conn.digest == store.hash_rihs01(types[topic])
    chans, records, _ = _channels(mcap_file)
    assert {t: m["topic_type_hash"] for t, (_, m) in chans.items()} == {
        t: c.digest for t, c in conns.items()
    }
    meta = yaml.safe_load(dict(records)["rosbag2"]["serialized_metadata"])
    assert meta["message_count"] == len(written)
    assert {
        x["topic_metadata"]["name"]: x["message_count"] for x in meta["topics_with_message_count"]
    } == {t: len(back[t]) for t in types}


def test_replay_offers_the_recorded_qos():
    """ros2 bag play's rule: the recorded offer where the publishers agreed, else the default."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy

    from salt_ros.ros.replay import replay_qos

    q = replay_qos([LATCHED_OFFER, LATCHED_OFFER])
    assert q.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert q.reliability == ReliabilityPolicy.RELIABLE
    assert (q.history, q.depth) == (HistoryPolicy.KEEP_LAST, 10)
    best_effort = qos_profile(reliability="best_effort", deadline_ns=2_500_000_000)
    q = replay_qos([best_effort])
    assert q.reliability == ReliabilityPolicy.BEST_EFFORT
    assert q.durability == DurabilityPolicy.VOLATILE and q.deadline.nanoseconds == 2_500_000_000
    for mixed in ([LATCHED_OFFER, VOLATILE_OFFER], []):
        q = replay_qos(mixed)
        assert q.durability == DurabilityPolicy.VOLATILE
        assert q.reliability == ReliabilityPolicy.RELIABLE and q.depth == 10


@pytest.mark.graph
@pytest.mark.timeout(120)
def test_playing_a_bag_latches_the_latched_topic_again(tmp_path):
    """Republished from a bag, the latched topic reaches a subscriber that joins afterwards
    (its recorded transient-local offer), and a volatile one is offered volatile."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy

    from salt_ros.ros.replay import play

    prefix = f"/salt_playtest_{uuid.uuid4().hex[:8]}"
    goal = _goal(5)
    state = _session_messages()[0][2]
    path = tmp_path / "play.mcap"
    with BagWriter(path) as w:
        w.add_topic(f"{prefix}/active_goal", "salt_msgs/msg/GoalRequest", [LATCHED_OFFER])
        w.add_topic(f"{prefix}/state", "salt_msgs/msg/StateStamped", [VOLATILE_OFFER])
        w.add(f"{prefix}/state", "salt_msgs/msg/StateStamped", serialize_message(state), 10)
        w.add(f"{prefix}/active_goal", "salt_msgs/msg/GoalRequest", serialize_message(goal), 11)
    rclpy.init(domain_id=215 + (os.getpid() + 9) % 18)
    try:
        executor = SingleThreadedExecutor()
        player = rclpy.create_node(f"player_{uuid.uuid4().hex[:8]}")
        pubs = play(path, player)  # nobody listens yet
        late = rclpy.create_node(f"late_{uuid.uuid4().hex[:8]}")
        got = []
        late.create_subscription(GoalRequest, f"{prefix}/active_goal", got.append, names.LATCHED)
        executor.add_node(player)
        executor.add_node(late)
        _spin_until(executor, lambda: got, "the latched goal")
        durability = {
            t: [i.qos_profile.durability for i in late.get_publishers_info_by_topic(t)]
            for t in pubs
        }
        executor.shutdown()
    finally:
        rclpy.try_shutdown()
    assert [g.request_id for g in got] == ["req-5"] and got[0].position.y == goal.position.y
    assert durability == {
        f"{prefix}/active_goal": [DurabilityPolicy.TRANSIENT_LOCAL],
        f"{prefix}/state": [DurabilityPolicy.VOLATILE],
    }


@pytest.mark.graph
@pytest.mark.timeout(120)
def test_the_recorder_executable_names_itself_and_stops_cleanly_on_ctrl_c(tmp_path):
    """``ros2 run salt_ros bag_recorder`` runs its ``main``: a bad output is refused with the
    node's name and no traceback; Ctrl-C finishes the bag (summary, metadata) quietly."""
    env = {**os.environ, "ROS_DOMAIN_ID": str(215 + (os.getpid() + 5) % 18)}
    cmd = [sys.executable, "-m", "salt_ros.ros.nodes.bag_recorder", "--ros-args", "-p"]
    blocker = tmp_path / "not_a_dir"
    blocker.write_text("x")
    bad = subprocess.run(
        [*cmd, f"output:={blocker}/bag.mcap"], capture_output=True, text=True, timeout=60, env=env
    )
    assert bad.returncode == 2, bad.stderr
    assert "[bag_recorder] refusing to start: parameter 'output'" in bad.stderr
    assert "Traceback" not in bad.stderr + bad.stdout

    bag = tmp_path / "ctrl_c.mcap"
    proc = subprocess.Popen(
        [*cmd, f"output:={bag}"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env=env,
    )  # fmt: skip
    end = time.monotonic() + 60
    while not bag.exists() and time.monotonic() < end:
        time.sleep(0.1)
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode in (0, -signal.SIGINT), err
    assert "Traceback" not in out + err and f"wrote 0 messages to {bag}" in err
    assert bag_summary(bag)["messages"] == 0 and bag_metadata(bag)["message_count"] == 0


def test_recorded_session_holds_the_three_decisions():
    statuses = {}
    for m in read_bag(BAG, topics=["/salt/suggestion"]):
        s = deserialize_message(m.cdr, GoalSuggestion)
        statuses.setdefault(s.request_id, []).append(s.status)
    assert statuses["session-0-safe"] == [GoalSuggestion.APPROVED]
    # The OOD request: an alternative, then its approval after the person accepted.
    assert statuses["session-1-out_of_distribution"] == [
        GoalSuggestion.ALTERNATIVE,
        GoalSuggestion.APPROVED,
    ]
    assert statuses["session-2-malformed"] == [GoalSuggestion.INVALID]


def test_write_then_read_back_is_byte_identical(tmp_path):
    msgs = []
    for i in range(5):
        m = GoalRequest(request_id=f"r{i}", kind=GoalRequest.CONTINUOUS, intent="x" * i)
        m.position.x, m.position.y = 3.0, i / 2
        msgs.append(serialize_message(m))
    path = tmp_path / "t.mcap"
    with BagWriter(path) as w:
        for i, data in enumerate(msgs):
            w.add("/salt/goal_request", "salt_msgs/msg/GoalRequest", data, 1000 + i)
    back = list(read_bag(path))
    assert [b.cdr for b in back] == msgs
    assert [b.log_time_ns for b in back] == [1000 + i for i in range(5)]
    assert deserialize_message(back[3].cdr, GoalRequest).position.y == 1.5
    assert bag_summary(path)["topics"] == {"/salt/goal_request": 5}


@pytest.mark.graph
def test_session_command_runs_the_graph_and_records(tmp_path):
    bag = tmp_path / "session.mcap"
    out = subprocess.run(
        # 2x real time: the executor stops a car whose state is 0.5 s old, and a starved
        # 2-core machine can delay the bridge that long at 4x.
        [sys.executable, "-m", "salt_ros.ros.session", "--bag", str(bag), "--rtf", "2.0"],
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    assert "session-0-safe: outcome REACHED" in out.stdout
    assert (
        "ALTERNATIVE" in out.stdout
        and "session-1-out_of_distribution: outcome REACHED" in out.stdout
    )
    assert "session-2-malformed" in out.stdout and "INVALID" in out.stdout
    assert bag_summary(bag)["topics"]["/salt/suggestion"] == 4


@pytest.mark.graph
def test_replaying_the_session_gives_the_same_decisions(tmp_path):
    out_json = tmp_path / "replay.json"
    out = subprocess.run(
        [sys.executable, "-m", "salt_ros.ros.replay", str(BAG), "--out", str(out_json)],
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    import json

    result = json.loads(out_json.read_text())
    assert result["requests"] == 3
    assert result["status_agreement"] == 1.0
    assert result["outcome_agreement"] == 1.0 and result["executed"] == 2, result["rows"]
    shifts = [r["proposal_shift_m"] for r in result["rows"] if "proposal_shift_m" in r]
    assert shifts and max(shifts) < 1e-6  # the seeded search proposes the same goal


# ------------------------------------------------------------ the viewers' scene in the bags
def _scene_and_states(path):
    """(MarkerArrays, StateStampeds, GoalSuggestions) of a bag, decoded by rosbags."""
    _, back, _ = _read_with_rosbags(path)
    pick = {
        topic: [m for t, _, m, _ in back if t == topic]
        for topic in ("/salt/scene", "/salt/state", "/salt/suggestion")
    }
    return pick["/salt/scene"], pick["/salt/state"], pick["/salt/suggestion"]


def test_the_navigation_bag_carries_markers_that_match_the_task():
    """Walls where the task's margins put them, the car at recorded states with REP 103 yaw."""
    import math

    import torch

    from salt_ros.envs import make_env

    env = make_env("dubins")
    scenes, states, suggestions = _scene_and_states(BAG)
    assert len(scenes) > 20
    every = [m for a in scenes for m in a.markers]
    assert {m.header.frame_id for m in every} == {names.WORLD_FRAME}
    walls = sorted(
        (round(m.pose.position.x - m.scale.x / 2, 6), round(m.pose.position.y - m.scale.y / 2, 6))
        for m in scenes[-1].markers
        if m.ns == "walls"
    )
    want = sorted((round(x0, 6), round(y0, 6)) for x0, y0, _, _ in env.scene()["walls"])
    assert walls == want
    # Each car arrow sits at a recorded state, turned by yaw = pi/2 - phi (REP 103).
    recorded = {(round(s.state[0], 6), round(s.state[1], 6)): s.state[2] for s in states}
    cars = [m for a in scenes for m in a.markers if m.ns == "robot"]
    assert cars and all(m.type == 0 for m in cars)  # ARROW
    matched = 0
    for m in cars:
        phi = recorded.get((round(m.pose.position.x, 6), round(m.pose.position.y, 6)))
        if phi is None:
            continue  # a state the recorder missed (it is not lockstepped with the viewer)
        matched += 1
        yaw = 2 * math.atan2(m.pose.orientation.z, m.pose.orientation.w)
        want_yaw = env.pose_of_state(torch.tensor([0.0, 0.0, phi]))[3]
        assert math.isclose(math.cos(yaw), math.cos(want_yaw), abs_tol=1e-6)
        assert math.isclose(math.sin(yaw), math.sin(want_yaw), abs_tol=1e-6)
    assert matched >= len(cars) // 2
    # The proposal of the session's ALTERNATIVE is drawn where the filter proposed it.
    alt = next(s for s in suggestions if s.status == 1)
    proposed = [m for a in scenes for m in a.markers if m.ns == "proposed"]
    where = (alt.proposed.position.x, alt.proposed.position.y)
    assert any((m.pose.position.x, m.pose.position.y) == where for m in proposed)
    # The executed path and the monitor's value map are there too.
    assert any(m.ns == "trail" and len(m.points) > 10 for a in scenes for m in a.markers)
    maps = [m for a in scenes for m in a.markers if m.ns == "value_map"]
    assert maps and len(maps[-1].points) == len(maps[-1].colors) == 31 * 31


def test_the_tabletop_bag_carries_its_objects_at_recorded_states():
    from salt_ros.envs import make_env

    env = make_env("robosuite")
    scenes, states, _ = _scene_and_states(MANIP_BAG)
    assert scenes
    objects = {o["id"]: o for o in env.scene()["objects"]}
    ix = objects["red_mug"]["index"]
    places = {(round(s.state[ix["x"]], 6), round(s.state[ix["y"]], 6)) for s in states}
    seen = matched = 0
    for a in scenes:
        drawn = {m.text: m for m in a.markers if m.ns == "objects"}
        if not drawn:
            continue
        seen += 1
        assert set(drawn) == set(objects)
        for oid, m in drawn.items():
            assert m.header.frame_id == names.WORLD_FRAME
            assert m.scale.x == pytest.approx(2 * objects[oid]["radius"])
        mug = drawn["red_mug"].pose.position
        matched += (round(mug.x, 6), round(mug.y, 6)) in places  # the mug where a state had it
    assert seen > 3 and matched >= seen // 2


def test_the_foxglove_layout_names_only_topics_and_fields_the_bags_carry():
    """foxglove/salt_layout.json: panels that exist in its tree, topics of the shipped bags."""
    layout = json.loads((BAG.parents[1] / "foxglove" / "salt_layout.json").read_text())
    panels = layout["configById"]

    def leaves(node):
        if isinstance(node, str):
            return [node]
        assert node["direction"] in ("row", "column") and 0 < node["splitPercentage"] < 100
        return leaves(node["first"]) + leaves(node["second"])

    assert sorted(leaves(layout["layout"])) == sorted(panels)
    want = {
        "/salt/scene": "visualization_msgs/msg/MarkerArray",
        "/salt/suggestion": "salt_msgs/msg/GoalSuggestion",
        "/salt/outcome": "salt_msgs/msg/ExecutionOutcome",
        "/salt/monitor": "salt_msgs/msg/MonitorStatus",
        "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    }
    named = set()
    for pid, cfg in panels.items():
        kind = pid.split("!")[0]
        named |= set(cfg.get("topics", {}))
        named |= {cfg[k] for k in ("topicPath", "topicToRender") if k in cfg}
        for path in cfg.get("paths", []):
            topic, field = path["value"].split(".")
            named.add(topic)
            assert field in MonitorStatus.get_fields_and_field_types(), path
        assert kind in ("3D", "RawMessages", "Plot", "DiagnosticSummary"), pid
    assert named == set(want)
    for bag in (BAG, MANIP_BAG):
        topics = bag_topics(bag)
        for topic, kind in want.items():
            assert topics[topic]["type"] == kind, (bag.name, topic)
