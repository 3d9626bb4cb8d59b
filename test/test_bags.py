"""MCAP bags in the rosbag2 layout: the shipped session bag, round trips, and the session.

Protects what the bag writer puts on disk: the rosbag2 layout (profile, schemas, channels,
statistics), and that a bag recorded here, with messages of every salt_msgs type, decodes with
an independent decoder (mcap + mcap_ros2, which reads the schema text in the file, not rclpy)
to exactly the messages written: every field, in order, on the right topic, with the right
schema name, log time and count; once written with the writer itself, once recorded by the
real bag_recorder node from a publisher. The shipped bag is checked for the layout and decoded
the same way, and the session and replay commands are run end to end.
"""

import math
import os
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest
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

from salt_ros.ros.bags import SEPARATOR, BagWriter, bag_summary, message_definition, read_bag

BAG = Path(__file__).parents[1] / "bags" / "nav_session.mcap"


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


def test_a_bag_recorded_here_decodes_independently_to_what_was_written(tmp_path):
    written = _session_messages()
    t0 = 1_797_205_767_663_042_275  # ns since the epoch: above 2**32 s, all 64 bits used
    times = [t0 + 1_000_003 * k + (k * k) % 7 for k in range(len(written))]
    # Serialized once: CDR padding bytes are not zeroed by rclpy, so a second serialization
    # of the same message need not be byte-identical.
    cdrs = [serialize_message(msg) for _, _, msg in written]
    path = tmp_path / "fresh.mcap"
    with BagWriter(path) as w:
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
    publisher sends; the bag decodes independently to the published messages."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from salt_ros.ros.nodes.bag_recorder import BagRecorder

    # A prefix of our own: the recorder ignores any other graph on the machine.
    prefix = f"/salt_bagtest_{uuid.uuid4().hex[:8]}/"
    bag = tmp_path / "recorded.mcap"
    args = ["--ros-args", "-p", f"output:={bag}", "-p", f"topic_prefixes:=['{prefix}']"]
    args += ["-p", "discovery_period:=0.05"]
    written = [(prefix + t.rsplit("/", 1)[1], n, m) for t, n, m in _session_messages()]
    types = {t: n for t, n, _ in written}
    rclpy.init(args=args, domain_id=215 + os.getpid() % 18)  # 215-232: valid, rarely used
    try:
        executor = SingleThreadedExecutor()
        recorder = BagRecorder()
        source = rclpy.create_node(f"bagtest_{uuid.uuid4().hex[:8]}")
        executor.add_node(recorder)
        executor.add_node(source)
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        pubs = {}
        for topic in types:
            cls = type(next(m for t, _, m in written if t == topic))
            pubs[topic] = source.create_publisher(cls, topic, qos)
        _spin_until(
            executor,
            lambda: all(p.get_subscription_count() > 0 for p in pubs.values()),
            "the recorder to subscribe to every topic",
        )
        before = time.time_ns()
        for topic, _, msg in written:
            pubs[topic].publish(msg)
        _spin_until(executor, lambda: recorder.writer.count >= len(written), "the messages")
        after = time.time_ns()
        executor.remove_node(recorder)
        recorder.destroy_node()  # writes the summary
        source.destroy_node()
        executor.shutdown()
    finally:
        rclpy.try_shutdown()

    factory = DecoderFactory()
    back = {t: [] for t in types}
    with open(bag, "rb") as f:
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
    assert result["outcome_agreement"] == 1.0 and result["executed"] == 2
    shifts = [r["proposal_shift_m"] for r in result["rows"] if "proposal_shift_m" in r]
    assert shifts and max(shifts) < 1e-6  # the seeded search proposes the same goal
