"""The ROS 2 side: the nodes, the client, the graph launcher, sessions, replay and bags.

The only package that imports rclpy; it sits on top of the core library.
"""

import os as _os
import signal as _signal
import sys as _sys

#: Executables that end quietly on a Ctrl-C while they start (see quiet_start): the nodes and
#: the graph launcher, which hand SIGINT back once they run. (Sessions and replays handle it.)
EXECUTABLES = frozenset(
    (
        "sim_bridge",
        "reach_avoid_monitor",
        "policy_executor",
        "goal_filter",
        "human_interface",
        "bag_recorder",
        "web_interface",
        "salt_graph",
    )
)


def _started_as_executable() -> bool:
    """Whether this process is one of the package's executables (not a library user)."""
    argv = list(getattr(_sys, "orig_argv", _sys.argv))  # as started, before runpy edits argv
    if "-m" in argv[:-1]:  # python -m salt_ros.ros.nodes.<node> or salt_ros.ros.graph
        module = argv[argv.index("-m") + 1]
        return module.startswith("salt_ros.ros.nodes.") or module == "salt_ros.ros.graph"
    return any(_os.path.basename(a) in EXECUTABLES for a in argv[:2])  # an installed script


def _exit_quietly(signum, frame):  # noqa: ARG001 - the signal handler's signature
    # Nothing to clean up yet (no DDS participant before rclpy.init): leave at once. A
    # KeyboardInterrupt here would surface as a traceback from whichever import it hit.
    _os._exit(128 + signum)


def quiet_start() -> None:
    """Until the node spins, Ctrl-C (SIGINT) ends the process silently (exit 130).

    Loading torch and the models takes seconds; Python's default handler would raise
    KeyboardInterrupt inside some import and print its traceback. ``common.init`` hands SIGINT
    to the node's stop request (a clean shutdown) just before ``rclpy.init``.
    """
    if _signal.getsignal(_signal.SIGINT) is _signal.default_int_handler:
        _signal.signal(_signal.SIGINT, _exit_quietly)
    # The graph launcher starts its nodes with both blocked (salt_ros.ros.graph): one sent
    # meanwhile is delivered now, to the quiet handler.
    _signal.pthread_sigmask(_signal.SIG_UNBLOCK, {_signal.SIGINT, _signal.SIGTERM})


if _started_as_executable():
    quiet_start()
