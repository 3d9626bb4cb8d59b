"""The example task in examples/salt_point_robot, installed as a plugin, end to end.

Protects what docs/plugins.md promises a user with a robot of their own: a task in its own
installed package, with no file under salt_ros/ changed, gets demonstrations, a BC policy, a
reach-avoid value (salt_ros's rollout solver), Table I (salt_ros's dense-grid protocol on the
environment's own grid) and a running node graph that approves a goal the policy reaches and
proposes a safe alternative for one behind the obstacle, which the policy then reaches; and the
operator page, drawn from the example's own scene, with value maps the monitor computes. The
package is installed with pip into a temporary folder, as a user would install it, and the
nodes find it through ``PYTHONPATH``, as they would through a ROS workspace.
"""

import base64
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
import torch
from salt_msgs.msg import GoalSuggestion

from salt_ros import tasks
from salt_ros.ros.client import GraphClient
from salt_ros.ros.graph import Graph

pytestmark = pytest.mark.graph

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "salt_point_robot"


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """The example package pip-installed into a folder of its own, on sys.path."""
    site = tmp_path_factory.mktemp("site")
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation"]
        + ["--target", str(site), str(EXAMPLE)],
        check=True,
        capture_output=True,
        timeout=300,
    )
    sys.path.insert(0, str(site))
    tasks.refresh()
    yield site
    sys.path.remove(str(site))
    tasks.refresh()
    for name in [m for m in sys.modules if m.startswith("salt_point_robot")]:
        del sys.modules[name]


def test_the_example_task_trains_evaluates_and_runs_a_graph(installed, tmp_path):
    from salt_ros import pipeline
    from salt_ros.core.config import load_config
    from salt_ros.core.model_store import read_manifest
    from salt_ros.evaluation import calibrate, table1, table2, table2_report
    from salt_ros.learning import ensemble, rewardsum

    task = tasks.get_task("point")
    assert tasks.get_task("point2d") is task and task.make_env().name == "point2d"
    sets = [
        f"paths.demos={tmp_path / 'demos.npz'}",
        f"paths.models={tmp_path / 'models'}",
        f"paths.artifacts={tmp_path / 'art'}",
        f"paths.report={tmp_path / 'report'}",
    ]
    pipeline.main(["--task", "point", "--set", *sets])  # expert, bc, value (rollout solver)
    manifest = read_manifest(tmp_path / "models")
    assert {"policy.pt", "value.pt"} <= set(manifest["models"])
    cfg = load_config(task.offline_config, sets)
    result = table1.evaluate(cfg, progress=False)
    table1.save(result, cfg)
    row = result["rows"]["value.pt"]
    print(table1.format_table(result))
    # the value, against rollouts of the cloned policy on the 35,721-point grid
    assert row["f1"] >= 0.95 and row["fsr"] <= 2.0, row
    # Calibration through salt_ros's stage (the task's batched rollouts): a certified
    # operating point in the manifest, and on fresh seeds approvals that fail < 1 % while
    # most feasible requests are approved. The graph below runs at that point.
    calibrate.main(["--task", "point", "--set", *sets])
    point = read_manifest(tmp_path / "models")["models"]["value.pt"]["calibration"]
    assert point["approve_threshold"] <= 0 and point["approve_bound"] <= 0.01, point
    test = json.loads((tmp_path / "report" / "calibration.json").read_text())["test"]
    assert test["approve"]["ci"][1] <= 0.01 and test["approve"]["approved_of_feasible"] >= 0.8
    assert test["suggest"]["n"] > 0 and test["suggest"]["rate"] <= 0.01, test["suggest"]
    # Table II through the same batched stages: the Ensemble (5 BC members, same data, seeds
    # 1-5) and RewardSum trained on this task, every monitor scored on 10 x 1,000 fresh pairs.
    for stage in (ensemble, rewardsum):
        stage.main(["--config", task.offline_config, "--set", *sets])
    t2 = table2.evaluate(cfg, progress=False)
    table2_report.save(t2, cfg)
    f1 = {name: row["f1"]["mean"] for name, row in t2["table"].items()}
    print(table2_report.format_table(t2))
    assert {"salt", "ensemble", "rewardsum", "never flag"} <= set(f1), f1
    assert f1["salt"] >= 0.95 and f1["salt"] > f1["never flag"] + 0.1, f1

    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(installed), os.environ.get("PYTHONPATH", "")]),
        "ROS_DOMAIN_ID": str(160 + os.getpid() % 20),
    }
    os.environ["ROS_DOMAIN_ID"] = env["ROS_DOMAIN_ID"]
    models = f"model_dir:={tmp_path / 'models'}"
    from test_web_interface import free_port, wait_http

    port = free_port()
    g = Graph(
        task.graph_config,
        nodes=("sim_bridge", "reach_avoid_monitor", "policy_executor", "goal_filter"),
        overrides={
            "sim_bridge": ["real_time_factor:=4.0", "lockstep:=true"],
            "reach_avoid_monitor": [models],
            "policy_executor": [models],
            "web_interface": [f"port:={port}"],
        },
        env=env,
    )
    rclpy.init()
    c = GraphClient("salt_example_client")
    try:
        assert c.wait_ready(90), g.alive()
        assert c.reset([-2.0, 0.0])
        ok = c.request("p-clear", (-0.5, 1.6), timeout=30)  # a clear straight line
        assert ok.status == GoalSuggestion.APPROVED, ok.reason
        assert "calibrated: failure <= 1 %" in ok.reason, ok.reason  # the point written above
        out = c.outcome("p-clear", timeout=60)
        assert out is not None and out.outcome == 0, out  # REACHED
        assert c.reset([-2.0, 0.0])
        s = c.request("p-behind", (2.0, 0.0), timeout=30)  # straight through the obstacle
        assert s.status == GoalSuggestion.ALTERNATIVE, s.reason
        assert s.requested_value > 0 and s.proposed_value <= 0, s
        assert c.respond("p-behind", True).ok
        out = c.outcome("p-behind", timeout=60)
        assert out is not None and out.outcome == 0, out  # the alternative is reached
        assert all(g.alive().values())
        # The operator page on the example: its scene, and a request answered with maps.
        g.start("web_interface")
        wait_http(f"http://127.0.0.1:{port}/healthz", lambda: g.alive()["web_interface"])
        assert c.reset([-2.0, 0.0])
        page_session(port)
    finally:
        c.node.destroy_node()
        rclpy.shutdown()
        codes = g.stop(timeout=15.0)
    assert all(code in (0, -2, 130) for code in codes.values()), codes
    plugin_monitor_session(task, env, models)


def plugin_monitor_session(task, env: dict, models: str) -> None:
    """The graph with the package's own monitor, found by its entry-point name alone."""
    from salt_ros.rollouts.kinds import BATCHED
    from salt_ros.safety.monitor import load_monitor, monitor_names

    assert "straight_line" in monitor_names()
    point_env = task.make_env()
    mon = load_monitor("straight_line", point_env)
    # Judged against rollouts of the cloned policy, as Table II judges a monitor (its flags:
    # score > 0), on 2,000 uniform pairs from free starts.
    gen = torch.Generator().manual_seed(7)
    s, g = point_env.sample_free_states(2000, gen), point_env.sample_goals(2000, gen)
    from salt_ros.core.model_store import load_model

    policy, _ = load_model(Path(models.split(":=")[1]), "policy.pt", kind="policy")
    failed = ~BATCHED.outcomes(point_env, policy, s, g).success
    flags = mon.values(s, g) > 0
    tp = int((flags & failed).sum())
    f1 = 2 * tp / (int(flags.sum()) + int(failed.sum()))
    # 0.81 measured; always flagging scores 0.46: the straight line explains most failures
    assert f1 >= 0.7, f1
    g2 = Graph(
        task.graph_config,
        nodes=("sim_bridge", "reach_avoid_monitor", "policy_executor", "goal_filter"),
        overrides={
            "sim_bridge": ["real_time_factor:=4.0", "lockstep:=true"],
            "reach_avoid_monitor": ["monitor:=straight_line"],
            "policy_executor": [models],
        },
        env=env,
    )
    rclpy.init()
    c = GraphClient("salt_example_monitor_client")
    try:
        assert c.wait_ready(90), g2.alive()
        assert c.reset([-2.0, 0.0])
        s = c.request("m-behind", (2.0, 0.0), timeout=30)  # through the obstacle's centre
        assert s.status == GoalSuggestion.ALTERNATIVE, s.reason
        assert s.requested_value == pytest.approx(0.6, abs=1e-4), s  # radius - 0 m
        assert "straight_line baseline" in s.reason, s.reason
        ok = c.request("m-clear", (-0.5, 1.6), timeout=30)
        assert ok.status == GoalSuggestion.APPROVED, ok.reason  # its segment clears by 0.86 m
    finally:
        c.node.destroy_node()
        rclpy.shutdown()
        codes = g2.stop(timeout=15.0)
    assert all(code in (0, -2, 130) for code in codes.values()), codes


def page_session(port: int) -> None:
    """A page's WebSocket: the example's scene, a goal behind the obstacle, both value maps."""
    from websockets.sync.client import connect

    with connect(f"ws://127.0.0.1:{port}/ws", open_timeout=10) as ws:
        hello = json.loads(ws.recv(timeout=10))
        assert hello["task"] == "point" and hello["goals"] == "continuous", hello
        assert hello["scene"]["discs"][0]["radius"] == 0.6 and hello["value_map"]["n"] > 0
        ws.send(json.dumps({"type": "goal", "x": 2.0, "y": 0.0}))
        suggestion, maps = None, None
        for _ in range(5000):  # states stream in between
            m = json.loads(ws.recv(timeout=30))
            if m["type"] == "error" and "not listening" in m["message"]:
                time.sleep(0.5)  # the page's node has not discovered the filter yet
                ws.send(json.dumps({"type": "goal", "x": 2.0, "y": 0.0}))
            if m["type"] == "suggestion":
                suggestion = m
            if m["type"] == "value_map" and len([x for x in m["maps"] if x["values"]]) == 2:
                maps = m
            if suggestion and maps:
                break
        assert suggestion["status"] == "ALTERNATIVE", suggestion
        assert maps["monitor"] == "salt" and maps["caption"] == "over the room", maps
        n = maps["n"]
        for mp in maps["maps"]:
            vals = base64.b64decode(mp["values"])
            assert len(vals) == 4 * n * n and mp["min"] < mp["max"], mp["label"]
        ws.send(
            json.dumps(
                {"type": "respond", "request_id": suggestion["request_id"], "accept": False}
            )
        )
