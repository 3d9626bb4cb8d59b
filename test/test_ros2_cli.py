"""The package as a ROS user starts it: the real Jazzy ``ros2`` command line (``ros2cli`` tier).

Protects the commands the docs give: a colcon workspace built with the docs' command
(``colcon build --base-paths src src/salt_ros/msg_defs``), every node started alone with
``ros2 run salt_ros <node> --ros-args --params-file <share>/params/nav_graph.yaml`` and no secret
named (it stays up and says what it waits for), a request sent with ``ros2 topic pub`` to nodes
started that way and answered on the suggestion topic (an approval: the executor verified the
filter's signature with the user's default secret), ``ros2 param set`` of a live parameter
(applied, an invalid value refused) and of a read-only one (refused, value kept), both
``ros2 launch`` files, and Ctrl-C (SIGINT to the process group, as a terminal sends it) ending
each cleanly.

The tools are the upstream ones, built from ``../shared/ros2-cli/`` against this venv (about 30 s
the first time, cached in ``build/ros2-cli``); where that folder is absent (a user's clone) the
tier skips and says so. ``SALT_ROS2_CLI`` names another copy of the folder.
"""

from __future__ import annotations

import contextlib
import os
import re
import shlex
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
TOOLS = Path(os.environ.get("SALT_ROS2_CLI") or REPO.parent / "shared" / "ros2-cli")
CACHE = REPO / "build" / "ros2-cli"

pytestmark = [
    pytest.mark.graph,
    pytest.mark.ros2cli,
    pytest.mark.skipif(
        not (TOOLS / "build.sh").is_file(),
        reason=f"no ros2 command-line sources at {TOOLS} (../shared/ros2-cli beside the "
        "repository, or SALT_ROS2_CLI): the real-ros2 tier needs them",
    ),
]

#: What every node is started with: the docs' command (ros2_build.md), nothing else.
PARAMS = "install/salt_ros/share/salt_ros/params/nav_graph.yaml"
GRAPH = ("sim_bridge", "reach_avoid_monitor", "policy_executor", "goal_filter")
#: What each node, started alone, must say it waits for (bag_recorder records what it finds).
WAITS_FOR = {
    "sim_bridge": "policy_executor (publishing /salt/action)",
    "robot_adapter": "the robot (publishing /salt/odom), policy_executor "
    "(publishing /salt/action)",
    "reach_avoid_monitor": "sim_bridge or robot_adapter (publishing /salt/state)",
    "policy_executor": "sim_bridge or robot_adapter (publishing /salt/state), reach_avoid_monitor",
    "goal_filter": "reach_avoid_monitor (service /salt/evaluate_goals), policy_executor "
    "(action /salt/execute_goal)",
    "human_interface": "goal_filter (publishing /salt/suggestion)",
    "scene_markers": "a bridge (publishing /salt/state)",
    "web_interface": "sim_bridge or robot_adapter (publishing /salt/state), goal_filter",
}


def _domain(offset: int) -> str:
    """A ROS domain of this tier's own (160-199 here), so no other test's graph is heard."""
    return str(160 + (os.getpid() + offset) % 40)


class Ros2:
    """A shell of a ROS user's: the tools' env.sh and the workspace's install/setup.bash.

    Introspection runs with ``--no-daemon``: a ros2 daemon would outlive the tests (one per
    domain) and join the DDS discovery of later ones.
    """

    def __init__(self, ws: Path, env: dict[str, str]):
        self.ws, self.env = ws, env

    def run(self, *args: str, timeout: float = 60, domain: str | None = None):
        """``ros2 ARGS``, to its end; the CompletedProcess (stdout and stderr together)."""
        env = {**self.env, **({"ROS_DOMAIN_ID": domain} if domain else {})}
        return subprocess.run(
            ["ros2", *args],
            cwd=self.ws,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            timeout=timeout,
        )

    def start(self, log: Path, *args: str, domain: str) -> subprocess.Popen:
        """``ros2 ARGS`` in a process group of its own (a terminal's job), output to ``log``."""
        with open(log, "w") as out:
            return subprocess.Popen(
                ["ros2", *args],
                cwd=self.ws,
                env={**self.env, "ROS_DOMAIN_ID": domain},
                stdin=subprocess.DEVNULL,
                stdout=out,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )


def ctrl_c(proc: subprocess.Popen, timeout: float = 30) -> int | str:
    """SIGINT to the whole group, as Ctrl-C in a terminal; the exit status (or 'hung')."""
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGINT)
    try:
        return proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        return "hung"


def wait_for(log: Path, pattern: str, timeout: float, procs=()) -> re.Match | None:
    """Poll ``log`` until ``pattern`` appears (None at the timeout or when a process died)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        m = re.search(pattern, log.read_text(errors="replace"), re.M)
        if m or any(p.poll() is not None for p in procs):
            return m
        time.sleep(0.3)
    return None


def free_port() -> int:
    """A TCP port nobody listens on now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def ros2(tmp_path_factory) -> Ros2:
    """The tools built (or found in the cache), and a workspace built with the docs' command."""
    built = subprocess.run(
        ["bash", str(TOOLS / "build.sh"), sys.executable, str(CACHE)],
        capture_output=True,
        text=True,
        timeout=1800,
    )
    assert built.returncode == 0, built.stdout[-3000:] + built.stderr[-3000:]
    env_sh = built.stdout.strip().splitlines()[-1]
    tmp = tmp_path_factory.mktemp("ros2_cli")
    ws = tmp / "ws"
    src = ws / "src" / "salt_ros"
    src.mkdir(parents=True)
    # What a clone holds (and files not yet committed), never .venv or build outputs.
    files = subprocess.run(
        ["git", "ls-files", "-co", "--exclude-standard", "-z"],
        cwd=REPO,
        capture_output=True,
        check=True,
    ).stdout
    subprocess.run(
        f"tar --null --ignore-failed-read -T - -cf - 2>/dev/null | tar -xf - -C {src}",
        shell=True,
        cwd=REPO,
        input=files,
        check=True,
    )
    home = tmp / "ros_home"  # the user's ROS_HOME: the default secret is made here
    shell = (
        f". {shlex.quote(env_sh)} && cd {shlex.quote(str(ws))} && "
        "colcon build --base-paths src src/salt_ros/msg_defs "
        "--event-handlers console_direct- > build.log 2>&1; rc=$?; "
        "[ $rc -eq 0 ] || { tail -40 build.log; exit $rc; }; "
        ". install/setup.bash && env -0"
    )
    out = subprocess.run(
        ["bash", "-c", shell],
        capture_output=True,
        timeout=1200,
        env={**os.environ, "ROS_HOME": str(home)},
    )
    assert out.returncode == 0, (out.stdout + out.stderr).decode(errors="replace")[-4000:]
    env = dict(item.split("=", 1) for item in out.stdout.decode().split("\0") if "=" in item)
    env["PYTHONUNBUFFERED"] = "1"
    env["RCUTILS_COLORIZED_OUTPUT"] = "0"
    return Ros2(ws, env)


def test_the_workspace_has_every_node_as_an_executable(ros2):
    out = ros2.run("pkg", "executables", "salt_ros")
    assert out.returncode == 0, out.stdout
    have = {line.split()[1] for line in out.stdout.splitlines() if line.startswith("salt_ros ")}
    assert set(WAITS_FOR) | {"bag_recorder"} <= have, out.stdout
    # The installed package is the workspace's, not the venv's editable copy.
    prefix = ros2.run("pkg", "prefix", "salt_ros").stdout.strip()
    assert Path(prefix) == ros2.ws / "install" / "salt_ros", prefix


def test_every_node_started_alone_stays_up_and_says_what_it_waits_for(ros2, tmp_path):
    """Each node in a ROS domain of its own, with the documented command and no secret."""
    nodes = [*WAITS_FOR, "bag_recorder"]
    extra = {
        "web_interface": ["-p", f"port:={free_port()}"],
        "bag_recorder": ["-p", f"output:={tmp_path / 'alone.mcap'}"],
    }
    procs, logs = {}, {}
    for i, name in enumerate(nodes):
        logs[name] = tmp_path / f"{name}.log"
        args = ["run", "salt_ros", name, "--ros-args", "--params-file", PARAMS]
        procs[name] = ros2.start(logs[name], *args, *extra.get(name, []), domain=_domain(i))
    try:
        for name, what in WAITS_FOR.items():
            m = wait_for(
                logs[name], rf"waiting for {re.escape(what)}.*; meanwhile .+", 90, [procs[name]]
            )
            assert m, f"{name} did not say what it waits for:\n{logs[name].read_text()[-3000:]}"
        assert wait_for(logs["bag_recorder"], r"recording to ", 60, [procs["bag_recorder"]])
        time.sleep(2.0)  # still up a moment later: nothing arrives, nothing crashes
        dead = {n: p.returncode for n, p in procs.items() if p.poll() is not None}
        assert not dead, {n: logs[n].read_text()[-2000:] for n in dead}
    finally:
        codes = {name: ctrl_c(p) for name, p in procs.items()}
    texts = {name: logs[name].read_text() for name in nodes}
    assert all(code == 0 for code in codes.values()), (codes, texts)
    for name, text in texts.items():
        assert "Traceback" not in text and "[ros2run]" not in text, (name, text[-3000:])
    # The signing nodes started at the same moment with the user's default secret: one file.
    secret = Path(ros2.env.get("ROS_HOME", "")) / "salt_ros" / "handover.secret"
    for name in ("goal_filter", "policy_executor"):
        assert f"hand-over secret: {secret} (the user's default)" in texts[name], texts[name]
    assert oct(secret.stat().st_mode & 0o777) == "0o600"


@pytest.fixture(scope="module")
def run_graph(ros2, tmp_path_factory):
    """The four graph nodes, each started with its documented ``ros2 run`` (no secret)."""
    tmp = tmp_path_factory.mktemp("ros2_run_graph")
    domain = _domain(100)
    procs, logs = {}, {}
    for name in GRAPH:
        logs[name] = tmp / f"{name}.log"
        procs[name] = ros2.start(
            logs[name],
            "run",
            "salt_ros",
            name,
            "--ros-args",
            "--params-file",
            PARAMS,
            domain=domain,
        )
    ready = wait_for(logs["goal_filter"], r"ready: reach_avoid_monitor", 120, procs.values())
    assert ready, {n: logs[n].read_text()[-2000:] for n in GRAPH}
    yield ros2, domain, procs, logs
    codes = {name: ctrl_c(p) for name, p in procs.items()}
    texts = {name: logs[name].read_text() for name in GRAPH}
    assert all(code == 0 for code in codes.values()), (codes, texts)
    assert not any("Traceback" in t for t in texts.values()), texts


def subscribers(ros2: Ros2, topic: str, domain: str) -> int:
    """The subscription count ``ros2 topic info`` reports (-1 when it says none)."""
    info = ros2.run("topic", "info", "--no-daemon", "--spin-time", "2", topic, domain=domain)
    m = re.search(r"Subscription count: (\d+)", info.stdout)
    return int(m.group(1)) if m else -1


def publish_and_hear(
    ros2: Ros2,
    domain: str,
    tmp: Path,
    request: str,
    rid: str,
    topic: str = "/salt/goal_request",
    kind: str = "salt_msgs/msg/GoalRequest",
) -> str:
    """``ros2 topic pub --once`` a request; what ``ros2 topic echo`` heard answer it."""
    log = tmp / f"echo_{rid}.log"
    before = subscribers(ros2, "/salt/suggestion", domain)  # the graph's own clients
    echo = ros2.start(
        log,
        "topic",
        "echo",
        "--once",
        "--no-daemon",
        "--filter",
        f"m.request_id == '{rid}'",
        "/salt/suggestion",
        "salt_msgs/msg/GoalSuggestion",
        domain=domain,
    )
    try:
        deadline = time.monotonic() + 60  # publish once the echo is subscribed
        while (
            time.monotonic() < deadline and subscribers(ros2, "/salt/suggestion", domain) <= before
        ):
            time.sleep(0.2)
        pub = ros2.run(
            "topic",
            "pub",
            "--once",
            topic,
            kind,
            request,
            domain=domain,
            timeout=60,
        )
        assert pub.returncode == 0, pub.stdout
        echo.wait(timeout=60)
    finally:
        if echo.poll() is None:
            ctrl_c(echo)
    return log.read_text()


def test_a_request_sent_with_ros2_topic_pub_is_answered_by_ros2_run_nodes(run_graph, tmp_path):
    ros2, domain, procs, logs = run_graph
    heard = publish_and_hear(
        ros2, domain, tmp_path, "{request_id: cli-1, kind: 0, position: {x: 3.0, y: 0.0}}", "cli-1"
    )
    assert "request_id: cli-1" in heard, heard
    # APPROVED (0) is published only once the executor took the goal: it verified the filter's
    # signature, so the two nodes found the same default secret on their own.
    assert re.search(r"^status: 0$", heard, re.M), heard
    assert "refused goal" not in logs["policy_executor"].read_text()


def test_a_goal_pose_sent_with_ros2_topic_pub_is_answered_under_its_goal_pose_id(
    run_graph, tmp_path
):
    """What RViz's "2D Goal Pose" sends: a PoseStamped on goal_pose, answered as goal_pose-1."""
    ros2, domain, procs, logs = run_graph
    heard = publish_and_hear(
        ros2,
        domain,
        tmp_path,
        "{header: {frame_id: world}, pose: {position: {x: 3.0, y: 0.0}}}",
        "goal_pose-1",
        topic="/salt/goal_pose",
        kind="geometry_msgs/msg/PoseStamped",
    )
    assert "request_id: goal_pose-1" in heard, heard
    assert re.search(r"^status: \d$", heard, re.M), heard


def test_ros2_param_set_applies_live_values_and_refuses_bad_and_read_only_ones(run_graph):
    ros2, domain, _, logs = run_graph

    def param(*args):
        verb = [args[0], "--no-daemon", "--spin-time", "2"]
        for _ in range(3):
            out = ros2.run("param", *verb, *args[1:], domain=domain).stdout
            # Discovery, not the behaviour under test: a loaded machine can take longer than
            # the CLI's spin time to see the node (seen once in a run beside other work).
            if "Node not found" not in out:
                break
        return out

    assert "Set parameter successful" in param(
        "set", "/salt/sim_bridge", "real_time_factor", "2.0"
    )
    assert "Double value is: 2.0" in param("get", "/salt/sim_bridge", "real_time_factor")
    assert wait_for(logs["sim_bridge"], r"parameter real_time_factor set to 2\.0", 10)
    bad = param("set", "/salt/sim_bridge", "real_time_factor", "-1.0")
    assert "Setting parameter failed" in bad and "out of range" in bad, bad
    assert "Double value is: 2.0" in param("get", "/salt/sim_bridge", "real_time_factor")
    # Another node's live parameter: refused with the reason, value kept.
    assert "Setting parameter failed" in param(
        "set", "/salt/goal_filter", "handover_timeout", "0.0"
    )
    assert "Double value is: 1.0" in param("get", "/salt/goal_filter", "handover_timeout")
    ro = param("set", "/salt/goal_filter", "seed", "5")
    assert "Setting parameter failed" in ro and "read-only" in ro, ro
    assert "Integer value is: 0" in param("get", "/salt/goal_filter", "seed")
    desc = param("describe", "/salt/goal_filter", "handover_secret_file")
    assert "Read only: true" in desc, desc


@pytest.mark.parametrize(
    "launch_file, goal, rid, status",
    [
        # From the params' initial state, (3, 0) is safe: approved and executed.
        (
            "salt_nav.launch.py",
            "{request_id: l-nav, kind: 0, position: {x: 3.0, y: 0.0}}",
            "l-nav",
            r"0",
        ),
        # compose:=true: goal_filter and reach_avoid_monitor in one process, both listed.
        (
            "salt_nav.launch.py compose:=true",
            "{request_id: l-composed, kind: 0, position: {x: 3.0, y: 0.0}}",
            "l-composed",
            r"0",
        ),
        # An object request on the robosuite tabletop: answered (which answer the shipped,
        # uncalibrated manipulation value gives is not this test's concern).
        (
            "salt_manip.launch.py",
            "{request_id: l-manip, kind: 1, object_id: red_bowl}",
            "l-manip",
            r"[0-4]",
        ),
    ],
    ids=["nav", "nav-composed", "manip"],
)
def test_ros2_launch_brings_the_graph_up_answers_and_stops_on_ctrl_c(
    ros2, tmp_path, launch_file, goal, rid, status
):
    domain = _domain(200 + len(launch_file))
    log = tmp_path / "launch.log"
    launch_file, *args = launch_file.split()
    proc = ros2.start(
        log, "launch", "salt_ros", launch_file, *args, "operator:=accept", domain=domain
    )
    filter_ready = r"\[(goal_filter|filter_with_monitor)-\d+\].*ready: "
    try:
        want = {f"/salt/{n}" for n in (*GRAPH, "human_interface")}
        seen: set[str] = set()
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline and proc.poll() is None:
            listed = ros2.run("node", "list", "--no-daemon", "--spin-time", "2", domain=domain)
            seen = set(listed.stdout.split())
            if want <= seen and re.search(filter_ready, log.read_text(), re.M):
                break
            time.sleep(1.0)
        assert want <= seen, (seen, log.read_text()[-4000:])
        assert wait_for(log, filter_ready, 60, [proc]), log.read_text()[-4000:]
        heard = publish_and_hear(ros2, domain, tmp_path, goal, rid)
        assert f"request_id: {rid}" in heard, (heard, log.read_text()[-4000:])
        assert re.search(rf"^status: {status}$", heard, re.M), heard
    finally:
        code = ctrl_c(proc, timeout=60)
    text = log.read_text()
    assert code == 0, (code, text[-4000:])
    assert "Traceback" not in text, text[-4000:]
    # Every node the launch started ended cleanly (launch reports each exit code).
    assert not re.search(r"process has died|exit code [1-9-]", text), text[-4000:]
    assert len(re.findall(r"process has finished cleanly", text)) >= len(GRAPH) + 1, text[-4000:]


def test_ros2_launch_without_the_simulator_drives_a_robot_that_speaks_odometry(ros2, tmp_path):
    """``robot:=odometry``: robot_adapter in place of sim_bridge, a stand-in robot behind it."""
    # residue 15 of 40: apart from the nodes-alone test (0-10), run_graph (20, alive for the
    # whole module) and the two launch tests (18, 20)
    domain = _domain(335)
    log = tmp_path / "launch.log"
    robot_log = tmp_path / "robot.log"
    with open(robot_log, "w") as out:  # the robot: Odometry out, Twist in, nothing of SALT
        robot = subprocess.Popen(
            [sys.executable, str(Path(__file__).with_name("standin_robot.py")), "--x=-3"],
            env={**ros2.env, "ROS_DOMAIN_ID": domain},
            stdout=out,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
    proc = ros2.start(
        log, "launch", "salt_ros", "salt_nav.launch.py", "robot:=odometry", domain=domain
    )
    try:
        assert wait_for(log, r"\[goal_filter-\d+\].*ready: ", 180, [proc]), log.read_text()[-4000:]
        names: set[str] = set()  # a loaded machine's listing can miss nodes: list until seen
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline and "/salt/robot_adapter" not in names:
            listed = ros2.run("node", "list", "--no-daemon", "--spin-time", "2", domain=domain)
            names |= set(listed.stdout.split())
        assert "/salt/robot_adapter" in names and "/salt/sim_bridge" not in names, names
        heard = publish_and_hear(
            ros2, domain, tmp_path, "{request_id: l-robot, kind: 0, position: {x: 3.0}}", "l-robot"
        )
        assert "request_id: l-robot" in heard, (heard, log.read_text()[-4000:])
        assert re.search(r"^status: 0$", heard, re.M), heard  # approved: the robot drives
    finally:
        code = ctrl_c(proc, timeout=60)
        ctrl_c(robot, timeout=10)
    text = log.read_text()
    assert code == 0, (code, text[-4000:])
    assert "Traceback" not in text, text[-4000:]
