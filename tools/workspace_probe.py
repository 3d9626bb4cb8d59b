"""Check a colcon-built salt_ros the way ``ros2 run`` would use it (tools/workspace_check.sh).

Run with the venv's python after sourcing ``<ws>/install/setup.bash``. It finds the package
through the ament index, checks that the launch files and params are installed, and starts every
node executable that the installed entry points name from ``<prefix>/lib/salt_ros`` with
``--ros-args``. Each must join the ROS graph under its own name (a composed one, such as
filter_with_monitor: its nodes, in a namespace of their own), load the interfaces' libraries
from the workspace, and exit with 0 and no traceback on SIGINT; web_interface must also serve
its page. Exit status 1 on any failure.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request
from pathlib import Path

# The graph's nodes (README): the check fails if any of them is not installed as an executable.
REQUIRED = (
    "sim_bridge",
    "reach_avoid_monitor",
    "policy_executor",
    "goal_filter",
    "human_interface",
    "bag_recorder",
)
NAMESPACE = "/ws_check"


def composed() -> dict[str, tuple[str, ...]]:
    """Executables that run several nodes in one process, and those nodes' names."""
    from salt_ros.ros.interfaces import COMPOSED

    return COMPOSED


def namespace_of(name: str) -> str:
    """Where an executable's nodes run: a composed one apart (its nodes' names are taken)."""
    return f"{NAMESPACE}_{name}" if name in composed() else NAMESPACE


def expected(name: str) -> set[tuple[str, str]]:
    """The (node, namespace) pairs an executable must bring into the graph."""
    return {(n, namespace_of(name)) for n in composed().get(name, (name,))}


def fail(msg: str) -> None:
    """Print a failure and exit 1."""
    print(f"workspace probe: FAIL: {msg}", file=sys.stderr)
    sys.exit(1)


def under(path: str | os.PathLike, root: Path) -> bool:
    """Whether ``path`` lies inside ``root`` (both resolved)."""
    return Path(path).resolve().is_relative_to(root.resolve())


def node_executables(dist: importlib.metadata.Distribution) -> list[str]:
    """The console scripts that are ROS nodes: under salt_ros.ros.nodes or not named salt_*."""
    names = [
        ep.name
        for ep in dist.entry_points
        if ep.group == "console_scripts"
        and (ep.value.startswith("salt_ros.ros.nodes.") or not ep.name.startswith("salt_"))
    ]
    return sorted(names)


def check_install(install: Path, src: Path) -> tuple[Path, Path, list[str]]:
    """Check the ament index, share/, imports and executables; return prefix, share, nodes."""
    from ament_index_python.packages import get_package_prefix, get_package_share_directory

    prefix = Path(get_package_prefix("salt_ros"))
    share = Path(get_package_share_directory("salt_ros"))
    if prefix.resolve() != (install / "salt_ros").resolve():
        fail(f"ament index finds salt_ros at {prefix}, not in {install}")
    if not under(get_package_prefix("salt_msgs"), install):
        fail(f"ament index finds salt_msgs at {get_package_prefix('salt_msgs')}")
    for sub, pattern in (("launch", "*.launch.py"), ("params", "*.yaml")):
        want = {p.name for p in (src / sub).glob(pattern)}
        have = {p.name for p in (share / sub).glob(pattern)}
        if not want or want != have:
            fail(f"share/salt_ros/{sub}: installed {sorted(have)}, source has {sorted(want)}")
    import salt_msgs.msg

    import salt_ros

    for mod in (salt_ros, salt_msgs.msg):
        if not under(mod.__file__, install):
            fail(f"{mod.__name__} imports from {mod.__file__}, not from the workspace")
    dist = importlib.metadata.distribution("salt_ros")
    if not under(dist.locate_file(""), install):
        fail(f"the salt_ros distribution found is {dist.locate_file('')}, not the workspace's")
    nodes = node_executables(dist)
    missing = [n for n in REQUIRED if n not in nodes]
    if missing:
        fail(f"entry points lack the nodes {missing} (found {nodes})")
    for name in nodes:
        exe = prefix / "lib" / "salt_ros" / name
        if not os.access(exe, os.X_OK):
            fail(f"{exe} is missing or not executable")
        shebang = exe.read_text().splitlines()[0]
        if shebang != f"#!{sys.executable}":
            fail(f"{exe} starts with {shebang!r}, not this interpreter ({sys.executable})")
    return prefix, share, nodes


def free_port() -> int:
    """A TCP port nobody listens on now (for the web page)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def overrides_file(tmp: Path, port: int) -> Path:
    """Params that make every node start unattended (secret, no stdin, bag in tmp, free port)."""
    secret = tmp / "handover.secret"
    fd = os.open(secret, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as f:
        f.write(os.urandom(32).hex() + "\n")
    path = tmp / "overrides.yaml"
    path.write_text(
        "/**:\n"
        "  ros__parameters:\n"
        f"    handover_secret_file: {secret}\n"
        "/**/human_interface:\n"
        "  ros__parameters:\n"
        "    mode: accept\n"
        "/**/bag_recorder:\n"
        "  ros__parameters:\n"
        f"    output: {tmp / 'ws_check.mcap'}\n"
        "/**/web_interface:\n"
        "  ros__parameters:\n"
        f"    port: {port}\n"
    )
    return path


def wait_for_nodes(procs: dict[str, subprocess.Popen], timeout: float) -> set[tuple[str, str]]:
    """Poll the ROS graph until every executable's nodes are seen; return (name, ns) seen."""
    import rclpy

    rclpy.init()
    probe = rclpy.create_node("workspace_probe")
    seen: set[tuple[str, str]] = set()
    want = set().union(*(expected(name) for name in procs))
    try:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            rclpy.spin_once(probe, timeout_sec=0.2)
            seen = set(probe.get_node_names_and_namespaces())
            dead = [n for n, p in procs.items() if p.poll() is not None]
            if dead or want <= seen:
                break
    finally:
        probe.destroy_node()
        rclpy.try_shutdown()
    return seen


def page_served(port: int, timeout: float = 15.0) -> str:
    """Fetch the web page; '' when it is served, else what went wrong."""
    deadline = time.monotonic() + timeout
    why = "no answer"
    while time.monotonic() < deadline:
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=2) as r:
                body = r.read().decode(errors="replace")
            return "" if "<html" in body.lower() else "the page is not HTML"
        except urllib.error.HTTPError as exc:
            return f"GET / answered {exc.code}"
        except OSError as exc:
            why = str(exc)
            time.sleep(0.3)
    return f"GET / failed: {why}"


def libraries(pid: int) -> set[str]:
    """The salt_msgs shared libraries mapped into a process."""
    try:
        maps = Path(f"/proc/{pid}/maps").read_text()
    except OSError:
        return set()
    return {line.split()[-1] for line in maps.splitlines() if "salt_msgs" in line}


def run_nodes(prefix: Path, share: Path, nodes: list[str], install: Path, timeout: float) -> None:
    """Start every node, check it joined the graph, stop it with SIGINT, check its exit."""
    with tempfile.TemporaryDirectory(prefix="salt_ws_probe_") as tmp_name:
        tmp = Path(tmp_name)
        port = free_port()
        over = overrides_file(tmp, port)
        procs: dict[str, subprocess.Popen] = {}
        logs = {}
        t0 = time.monotonic()
        for name in nodes:
            logs[name] = open(tmp / f"{name}.log", "w+")  # closed below
            procs[name] = subprocess.Popen(
                [
                    str(prefix / "lib" / "salt_ros" / name),
                    "--ros-args",
                    "--params-file",
                    str(share / "params" / "nav_graph.yaml"),
                    "--params-file",
                    str(over),
                    "-r",
                    f"__ns:={namespace_of(name)}",
                ],
                stdin=subprocess.DEVNULL,
                stdout=logs[name],
                stderr=subprocess.STDOUT,
                cwd=tmp,  # not the source tree: nothing may rely on the working directory
            )
        seen = wait_for_nodes(procs, timeout)
        up = time.monotonic() - t0
        time.sleep(1.0)  # let every node run a few control periods
        page = page_served(port) if "web_interface" in procs else ""
        libs = {name: libraries(p.pid) for name, p in procs.items()}
        alive = {name: p.poll() is None for name, p in procs.items()}
        for p in procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        codes = {}
        for name, p in procs.items():
            try:
                codes[name] = p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                codes[name] = f"killed ({p.wait()})"
        problems = []
        for name in nodes:
            logs[name].seek(0)
            text = logs[name].read()
            logs[name].close()
            why = []
            if not alive[name]:
                why.append("exited before SIGINT")
            if name == "web_interface" and page:
                why.append(page)
            if not expected(name) <= seen:
                why.append(f"never appeared in the graph under {namespace_of(name)}")
            if codes[name] != 0:
                why.append(f"exit status {codes[name]} after SIGINT")
            if "Traceback" in text:
                why.append("printed a traceback")
            foreign = sorted(lib for lib in libs[name] if not under(lib, install))
            if foreign:
                why.append(f"loaded salt_msgs libraries from outside the workspace: {foreign}")
            status = "ok" if not why else "; ".join(why)
            print(f"  {name:22s} {status}  (salt_msgs libraries mapped: {len(libs[name])})")
            if why:
                problems.append(f"{name}: {status}\n--- its output ---\n{text[-3000:]}")
        ours = sorted(f"{ns}/{n}" for n, ns in seen if ns.startswith(NAMESPACE))
        print(f"  all nodes in the graph after {up:.1f} s; seen: {ours}")
        if problems:
            fail("\n".join(problems))


def main() -> None:
    """Command line: ``workspace_probe.py --install WS/install --src WS/src/salt_ros``."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--install", type=Path, required=True, help="the workspace's install/")
    ap.add_argument("--src", type=Path, required=True, help="the repository inside src/")
    ap.add_argument("--timeout", type=float, default=90.0, help="s for all nodes to come up")
    args = ap.parse_args()
    prefix, share, nodes = check_install(args.install, args.src)
    print(f"  ament index: salt_ros at {prefix}; node executables: {', '.join(nodes)}")
    run_nodes(prefix, share, nodes, args.install, args.timeout)
    print("workspace probe: OK")


if __name__ == "__main__":
    main()
