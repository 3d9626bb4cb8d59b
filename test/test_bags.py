"""MCAP bags in the rosbag2 layout: the shipped session bag, round trips, and the session."""

import subprocess
import sys
from pathlib import Path

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import deserialize_message, serialize_message
from salt_msgs.msg import GoalRequest, GoalSuggestion

from salt_ros.bags import SEPARATOR, BagWriter, bag_summary, message_definition, read_bag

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


def test_session_command_runs_the_graph_and_records(tmp_path):
    bag = tmp_path / "session.mcap"
    out = subprocess.run(
        [sys.executable, "-m", "salt_ros.session", "--bag", str(bag)],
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


def test_replaying_the_session_gives_the_same_decisions(tmp_path):
    out_json = tmp_path / "replay.json"
    out = subprocess.run(
        [sys.executable, "-m", "salt_ros.replay", str(BAG), "--out", str(out_json)],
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
