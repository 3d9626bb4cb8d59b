"""Start the salt_ros node graph as separate processes (for machines without ``ros2 launch``).

    python -m salt_ros.ros.graph --params params/nav_graph.yaml [--rtf 5] [--human accept]

Each node runs in its own process with the params file; Ctrl-C or SIGTERM stops them all
(SIGINT first, then SIGTERM, then SIGKILL). On a ROS 2 install, ``launch/salt_nav.launch.py``
starts the same graph.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

from salt_ros.ros.interfaces import (
    ADAPTER,
    COMPOSED,
    NAMESPACE,
    NODES,
    SIGNED,
    VIEWER,
    composed,
)
from salt_ros.safety.handover import make_secret_file

_STOP_SIGNALS = {signal.SIGINT, signal.SIGTERM}


class Graph:
    """The running processes of one graph."""

    def __init__(
        self,
        params: str | Path,
        nodes: tuple[str, ...] = NODES,
        overrides: dict[str, list[str]] | None = None,
        env: dict | None = None,
        stdout=None,
        namespace: str = NAMESPACE,
        prefix: dict[str, list[str]] | None = None,
        compose: bool = False,
    ):
        """Start ``nodes``, each in a process of its own.

        ``compose``: goal_filter and reach_avoid_monitor in one (filter_with_monitor);
        ``overrides`` are by node name, also for a node of a composed process.
        """
        self.procs: dict[str, subprocess.Popen] = {}
        self._tmp = tempfile.TemporaryDirectory(prefix="salt_graph_")
        # A fresh hand-over secret per graph (mode 0600): only goals the filter signed run.
        self.secret = make_secret_file(Path(self._tmp.name) / "handover.secret")
        overrides = {k: list(v) for k, v in (overrides or {}).items()}
        for name in SIGNED:
            items = overrides.setdefault(name, [])
            if not any(i.startswith("handover_secret_file:=") for i in items):
                items.insert(0, f"handover_secret_file:={self.secret}")
        self._params, self._namespace, self._env, self._stdout = params, namespace, env, stdout
        self._overrides = overrides
        self._prefix = prefix or {}  # a node's command prefix (for example ip netns exec NS)
        for name in composed(nodes) if compose else nodes:
            self.start(name)

    def start(self, name: str) -> None:
        """Start (or restart) one node's process with the graph's parameters."""
        args = [
            *self._prefix.get(name, []),
            sys.executable,
            "-m",
            f"salt_ros.ros.nodes.{name}",
            "--ros-args",
            "--params-file",
            str(self._params),
            "-r",
            f"__ns:={self._namespace}",
        ]
        for node in COMPOSED.get(name, (name,)):  # a composed process: each node's own
            items = self._overrides.get(node, [])
            if items:
                args += ["--params-file", self._override_file(node, items)]
        # The node starts with SIGINT and SIGTERM blocked and unblocks them once its quiet
        # handler is in place (salt_ros.ros.quiet_start): a Ctrl-C while its interpreter
        # starts then waits for it, instead of a traceback from inside `site` or a lost signal.
        mask = signal.pthread_sigmask(signal.SIG_BLOCK, _STOP_SIGNALS)
        try:
            self.procs[name] = subprocess.Popen(
                args,
                env=self._env or os.environ.copy(),
                stdout=self._stdout,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL if name != "human_interface" else None,
                text=True,
            )
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)

    def _override_file(self, name: str, items: list[str]) -> str:
        """A params file of ``key:=value`` overrides for one node, read after the main one.

        A ``-p`` override would lose to the main file's own section for the node (rcl applies
        the more specific ``/**/name`` entry after the ``/**`` one that ``-p`` joins); a later
        file's entry for the same node replaces the values instead.
        """
        params: dict = {}
        for item in items:
            key, _, raw = item.partition(":=")
            *sections, leaf = key.split(".")
            node = params
            for sec in sections:
                node = node.setdefault(sec, {})
            node[leaf] = yaml.safe_load(raw)
        path = Path(self._tmp.name) / f"{name}.yaml"
        path.write_text(yaml.safe_dump({f"/**/{name}": {"ros__parameters": params}}))
        return str(path)

    def alive(self) -> dict[str, bool]:
        """Which processes are still running."""
        return {n: p.poll() is None for n, p in self.procs.items()}

    def kill(self, name: str) -> None:
        """Kill one node hard (for fail-safe tests)."""
        self.procs[name].kill()
        self.procs[name].wait(5)

    def pause(self, name: str) -> None:
        """Freeze one node (SIGSTOP): alive to DDS discovery, answering nothing."""
        self.procs[name].send_signal(signal.SIGSTOP)

    def resume(self, name: str) -> None:
        """Let a paused node run again (SIGCONT)."""
        self.procs[name].send_signal(signal.SIGCONT)

    def stop(self, timeout: float = 5.0, interrupted: bool = False) -> dict[str, int]:
        """Stop every node: SIGINT, then SIGTERM, then SIGKILL; returns the exit codes.

        ``interrupted``: the nodes already had a SIGINT (Ctrl-C at the terminal reaches the
        whole process group), so they get time to finish on that one: a second SIGINT while
        a node shuts down is what turns a clean exit into a traceback.
        """
        for p in self.procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGCONT)  # a paused node could not handle SIGINT
        # after a grace period a node still running did not get the terminal's SIGINT
        signals = (signal.SIGINT, signal.SIGTERM, signal.SIGKILL)
        if interrupted:
            signals = (None, *signals)
        for sig in signals:
            for name, p in self.procs.items():
                if p.poll() is None and sig is not None:
                    if sig == signal.SIGKILL:
                        stacks = _stacks(p.pid)
                        print(f"{name} did not stop: killing it\n{stacks}", file=sys.stderr)
                    p.send_signal(sig)
            deadline = time.monotonic() + timeout
            while time.monotonic() < deadline and any(
                p.poll() is None for p in self.procs.values()
            ):
                time.sleep(0.05)
        codes = {n: p.wait() for n, p in self.procs.items()}
        self._tmp.cleanup()
        return codes


def _stacks(pid: int) -> str:
    """Where a hung process is (py-spy, native frames included), to say why it did not stop."""
    spy = Path(sys.executable).with_name("py-spy")
    if not spy.is_file():
        return "(no py-spy beside the interpreter: no stacks)"
    try:
        out = subprocess.run(
            [str(spy), "dump", "--native", "--pid", str(pid)],
            capture_output=True,
            text=True,
            timeout=20,
        )
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"(py-spy failed: {exc})"
    return out.stdout + out.stderr


def main(argv: list[str] | None = None) -> None:
    """Command line: run the graph until Ctrl-C; exit 1 if a node exited on its own."""
    # From here on a Ctrl-C or SIGTERM is a request this loop reads: the launcher never leaves
    # before its nodes do. (Until now quiet_start ends it at once; no node has started yet.)
    stop = {"now": False, "interrupted": False}

    def request(signum, frame):  # noqa: ARG001 - the handler's signature
        stop.update(now=True, interrupted=stop["interrupted"] or signum == signal.SIGINT)

    signal.signal(signal.SIGINT, request)
    signal.signal(signal.SIGTERM, request)
    from salt_ros.tasks import TASKS, get_task

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", choices=sorted(TASKS), default="nav", help="the task's graph")
    ap.add_argument("--params", default=None, help="params file (default: the task's shipped)")
    ap.add_argument("--rtf", type=float, default=None, help="sim_bridge real_time_factor")
    ap.add_argument("--human", default=None, help="human_interface mode")
    ap.add_argument(
        "--robot",
        choices=["sim", "odometry"],
        default="sim",
        help="sim: the task's simulator; odometry: your robot through robot_adapter "
        "(odom in, cmd_vel out)",
    )
    ap.add_argument(
        "--compose",
        action="store_true",
        help="goal_filter and reach_avoid_monitor in one process (filter_with_monitor): one "
        "round trip fewer per decision, one fate for the two",
    )
    args = ap.parse_args(argv)
    params = args.params or get_task(args.task).graph_config
    if not Path(params).is_file():
        ap.error(f"no params file {params!r}")
    over: dict[str, list[str]] = {}
    if args.rtf:
        over["sim_bridge"] = [f"real_time_factor:={args.rtf}"]
    if args.human:
        over["human_interface"] = [f"mode:={args.human}"]
    if stop["now"]:  # asked to stop while the arguments were read: nothing runs yet
        sys.exit(130 if stop["interrupted"] else 143)
    graph = Graph(params, nodes=(), overrides=over)
    nodes = [ADAPTER if n == "sim_bridge" and args.robot == "odometry" else n for n in NODES]
    nodes.insert(-1, VIEWER)  # the markers for RViz and Foxglove, before the person's node
    if args.compose:
        nodes = list(composed(tuple(nodes)))
    for name in nodes:  # one at a time, so that a Ctrl-C during start-up starts no more
        if stop["now"]:
            break
        graph.start(name)
    while not stop["now"] and all(graph.alive().values()):
        time.sleep(0.2)
    # Ctrl-C again while the nodes stop must not leave them half-stopped with a traceback
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # after a Ctrl-C the nodes end on their own SIGINT: that is not a crash
    dead = (
        {}
        if stop["now"]
        else {n: p.returncode for n, p in graph.procs.items() if p.poll() is not None}
    )
    codes = graph.stop(interrupted=stop["interrupted"])
    if dead:
        print(
            f"stopped because nodes exited on their own: {dead}; exit codes {codes}",
            file=sys.stderr,
        )
        sys.exit(1)


if __name__ == "__main__":
    main()
