"""Shared node plumbing: parameter declaration with descriptors, validation, diagnostics, main."""

from __future__ import annotations

import contextlib
import ctypes
import faulthandler
import json
import os
import signal
import sys
from collections.abc import Callable
from typing import NoReturn

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.executors import (
    ExternalShutdownException,
    MultiThreadedExecutor,
    SingleThreadedExecutor,
)
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

_TYPES = {
    bool: ParameterType.PARAMETER_BOOL,
    int: ParameterType.PARAMETER_INTEGER,
    float: ParameterType.PARAMETER_DOUBLE,
    str: ParameterType.PARAMETER_STRING,
}


class ParameterError(ValueError):
    """A node parameter has a value the node cannot run with."""


def declare(
    node: Node,
    name: str,
    default,
    description: str,
    check: Callable | None = None,
    *,
    bounds: tuple | None = None,
    live: Callable | None = None,
):
    """Declare a typed parameter with a descriptor and return its value, validated.

    ``check(value)`` returns an error string (or None); a bad value raises ParameterError
    naming the parameter, so the node refuses to start with a clear message. ``bounds``
    ``(low, high)`` go into the descriptor's range (inclusive), which rclpy enforces on every
    set and ``ros2 param describe`` shows. A parameter is read-only (it is read once, at start:
    ``ros2 param set`` is refused with rclpy's reason) unless ``live(value)`` is given: then a
    new value is checked by ``check`` and the range, refused with the reason if bad, and
    otherwise passed to ``live``, which applies it.
    """
    if isinstance(default, list):
        ptype = (
            ParameterType.PARAMETER_DOUBLE_ARRAY
            if all(isinstance(v, float) for v in default)
            else ParameterType.PARAMETER_STRING_ARRAY
        )
    else:
        ptype = _TYPES[type(default)]
    note = "live: applied when set" if live else "read-only: read once at start"
    desc = ParameterDescriptor(
        name=name,
        type=ptype,
        description=f"{description} ({note})",
        read_only=live is None,
    )
    if bounds is not None:
        low, high = bounds
        if ptype == ParameterType.PARAMETER_INTEGER:
            desc.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=0)]
        else:
            desc.floating_point_range = [
                FloatingPointRange(from_value=float(low), to_value=float(high), step=0.0)
            ]
        desc.description += f", range [{low}, {high}]"
    try:
        value = node.declare_parameter(name, default, desc).value
    except Exception as exc:  # rclpy raises InvalidParameterValueException and others
        raise ParameterError(f"parameter {name!r}: {exc}") from exc
    if check is not None:
        problem = check(value)
        if problem:
            raise ParameterError(f"parameter {name!r} = {value!r}: {problem}")
    if live is not None:
        _live_parameters(node)[name] = (check, live)
    return value


def _live_parameters(node: Node) -> dict:
    """The node's live parameters (name -> (check, apply)), with the set callbacks installed."""
    table = getattr(node, "_salt_live", None)
    if table is None:
        table = node._salt_live = {}

        def validate(params) -> SetParametersResult:
            # rclpy has already refused read-only ones, wrong types and out-of-range values
            for p in params:
                check = table.get(p.name, (None, None))[0]
                problem = check(p.value) if check is not None else None
                if problem:
                    return SetParametersResult(
                        successful=False, reason=f"{p.name} = {p.value!r}: {problem}"
                    )
            return SetParametersResult(successful=True)

        def apply(params) -> None:
            for p in params:
                if p.name in table:
                    table[p.name][1](p.value)
                    node.get_logger().info(f"parameter {p.name} set to {p.value!r}")

        node.add_on_set_parameters_callback(validate)
        node.add_post_set_parameters_callback(apply)
    return table


def declare_env(node: Node):
    """The ``env`` parameter, and the environment it names (ParameterError if unknown)."""
    from salt_ros.envs import make_env

    name = declare(node, "env", "dubins", "environment: dubins or robosuite (shared)")
    try:
        return make_env(name)
    except ValueError as exc:
        raise ParameterError(f"parameter 'env': {exc}") from exc


def declare_threshold(node: Node) -> float:
    """The shared ``threshold`` parameter (monitor and filter read the same one)."""
    return declare(
        node,
        "threshold",
        float("nan"),
        "V <= threshold counts as safe (shared); NaN: the calibrated operating point in the "
        "value model's manifest. A number overrides it, and every decision then says that the "
        "calibrated failure bound does not hold",
        lambda v: None if v != v or abs(v) < float("inf") else "must be finite or NaN",
    )


def declare_handover_secret(node: Node) -> bytes:
    """The ``handover_secret_file`` parameter (filter and executor), and the secret it names.

    Empty (the default) means the user's own default secret under ``$ROS_HOME``, made on first
    use, so nodes started one by one with ``ros2 run`` share it. A file that others can read, a
    short one or an unreadable one is a ParameterError with the reason.
    """
    from salt_ros.safety.handover import HandoverSecretError, resolve_secret

    path = declare(
        node,
        "handover_secret_file",
        "",
        "file of the secret that signs the filter's hand-over to the executor (mode 0600, "
        "shared); empty: the user's default, $ROS_HOME/salt_ros/handover.secret",
    )
    if describing():
        return b""  # only listing the parameters: no default secret is made
    try:
        secret, where, default = resolve_secret(path)
    except HandoverSecretError as exc:
        raise ParameterError(str(exc)) from exc
    node.get_logger().info(
        f"hand-over secret: {where}" + (" (the user's default)" if default else "")
    )
    return secret


def declare_state_timeout(node: Node) -> float:
    """The shared ``state_timeout`` parameter, s (filter, monitor and executor)."""
    return declare(
        node,
        "state_timeout",
        0.5,
        "s: an older state approves nothing and stops an execution (shared)",
        positive,
        bounds=(0.001, 60.0),
    )


def positive(value) -> str | None:
    """Check for a strictly positive number."""
    return None if value > 0 else "must be > 0"


def non_negative(value) -> str | None:
    """Check for a number >= 0."""
    return None if value >= 0 else "must be >= 0"


def diagnostics(node: Node, level: int, message: str, values: dict) -> DiagnosticArray:
    """A DiagnosticArray with one status for this node, named by its fully qualified name.

    /diagnostics is absolute (what aggregators read): the namespace in the name keeps two
    robots' graphs (``/robot1/goal_filter``, ``/robot2/goal_filter``) apart there.
    """
    arr = DiagnosticArray()
    arr.header.stamp = node.get_clock().now().to_msg()
    name = node.get_fully_qualified_name()
    st = DiagnosticStatus(level=bytes([level]), name=name, message=message)
    st.hardware_id = "salt_ros"
    st.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
    arr.status = [st]
    return arr


class Needs:
    """Says in the log what a node waits for: once after start, then whenever a peer comes or goes.

    ``needs`` maps a description of each peer (what it provides and who provides it, with the
    resolved name) to a cheap check of whether it is there now (a publisher count, a service
    that is ready); ``meanwhile`` says what the node does until they all are. A node started
    alone with ``ros2 run`` thus says why nothing happens yet instead of sitting silent.
    """

    def __init__(self, node: Node, needs: dict, meanwhile: str, period: float = 1.0, group=None):
        self.node, self.needs, self.meanwhile = node, dict(needs), meanwhile
        self.present: dict[str, bool] = {}
        node.create_timer(period, self.check, callback_group=group)

    def missing(self) -> list[str]:
        """The needs not met at the last check (all of them before the first)."""
        return [w for w in self.needs if not self.present.get(w, False)]

    def check(self) -> None:
        """Look again; log what changed."""
        now = {what: bool(ok()) for what, ok in self.needs.items()}
        if now == self.present:
            return
        before, self.present = self.present, now
        log = self.node.get_logger()
        # One severity per logging line: rclpy refuses a call site whose severity changes.
        for what, ok in now.items():
            if what in before and ok and not before[what]:
                log.info(f"{what}: present")
            elif what in before and not ok and before[what]:
                log.warn(f"{what}: gone")
        missing = self.missing()
        if missing:
            log.info(f"waiting for {', '.join(missing)}; meanwhile {self.meanwhile}")
        else:
            log.info(f"ready: {', '.join(now)} present")


def publisher_of(subscription, who: str) -> tuple[str, Callable]:
    """A need for a publisher of a subscribed topic (its resolved, remapped name)."""
    return (
        f"{who} (publishing {subscription.topic_name})",
        lambda: subscription.get_publisher_count() > 0,
    )


def server_of(client, who: str, kind: str = "service") -> tuple[str, Callable]:
    """A need for the server of a client's service (or, with ``kind='action'``, its action)."""
    name = client.service_name
    if kind == "action":
        name = name.rsplit("/_action/", 1)[0]
    return f"{who} ({kind} {name})", client.service_is_ready


#: How long a node may take to tear down once it was asked to stop, s: past it the node prints
#: every thread's stack (to say where it hung) and exits 1 rather than hang on.
TEARDOWN_LIMIT_S = 10.0
#: How often the spin loop wakes to see a stop request, s (the request's latency).
STOP_POLL_S = 0.1


class StopRequest:
    """SIGINT and SIGTERM as a request the spin loop reads, not an exception thrown anywhere.

    rclpy's own handlers shut the context down from a thread of their own while the main thread
    may be inside a callback, a take or the node's teardown, and Python then raises
    KeyboardInterrupt wherever that thread is: a ``take_message`` RuntimeError now and then, or
    a teardown that never finishes. Here a signal only sets a flag; the loop sees it within
    ``STOP_POLL_S`` and the main thread then tears down in order, alone. While the node is
    still being built there is no loop: the signal raises KeyboardInterrupt there, as Python's
    default handler does, so that a slow start can be interrupted.
    """

    def __init__(self) -> None:
        self.signum: int | None = None
        self.phase = "starting"  # then "spinning", then "stopping"

    def install(self) -> StopRequest:
        """Handle SIGINT and SIGTERM from now on (call before ``rclpy.init``)."""
        signal.signal(signal.SIGINT, self)
        signal.signal(signal.SIGTERM, self)
        return self

    def __call__(self, signum, frame) -> None:  # noqa: ARG002 - the handler's signature
        """The signal handler."""
        if self.signum is None:
            self.signum = signum
        if self.phase == "starting":
            self.phase = "stopping"  # a second signal must not interrupt the unwinding
            raise KeyboardInterrupt

    def ignore_further(self) -> None:
        """Discard SIGINT and SIGTERM from now on (the teardown has begun)."""
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)

    @property
    def requested(self) -> bool:
        """Whether a stop was asked for."""
        return self.signum is not None


def init(args: list[str] | None = None) -> StopRequest:
    """``rclpy.init`` without rclpy's signal handlers; returns the stop request to spin on."""
    stop = StopRequest().install()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    return stop


def spin(executor, stop: StopRequest, drive: Callable | None = None) -> None:
    """Spin until a stop is requested or the context shuts down.

    ``drive``, if given, runs the loop itself (goal_filter: its decisions) and is passed the
    one bounded spin to call whenever it has nothing else to do, which returns whether to go on.
    """

    def step() -> bool:
        executor.spin_once(timeout_sec=STOP_POLL_S)
        return not stop.requested and executor.context.ok()

    stop.phase = "spinning"
    try:
        if drive is not None:
            drive(step)
        else:
            while not stop.requested and executor.context.ok():
                step()
    finally:
        stop.phase = "stopping"


def begin_teardown() -> None:
    """Bound the teardown: past ``TEARDOWN_LIMIT_S`` print every stack and exit 1."""
    faulthandler.dump_traceback_later(TEARDOWN_LIMIT_S, exit=True)


def exit_now(code: int) -> NoReturn:
    """Leave once the node is torn down, without the interpreter's own finalisation.

    By now the node, its DDS entities and the context are gone and its files are closed.
    What finalisation would still run is module teardown and the middleware's static
    destructors, where no signal handler runs any more: the hang CI saw (a monitor that outlived
    SIGINT and SIGTERM until SIGKILL) was never located, so none is left there to happen.
    Streams are flushed first, C stdio included (rcutils logs through it).
    """
    faulthandler.cancel_dump_traceback_later()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    with contextlib.suppress(Exception):
        ctypes.CDLL(None).fflush(None)
    os._exit(code)


_TYPE_NAMES = {
    ParameterType.PARAMETER_BOOL: "bool",
    ParameterType.PARAMETER_INTEGER: "int",
    ParameterType.PARAMETER_DOUBLE: "float",
    ParameterType.PARAMETER_STRING: "string",
    ParameterType.PARAMETER_STRING_ARRAY: "string[]",
    ParameterType.PARAMETER_DOUBLE_ARRAY: "float[]",
    ParameterType.PARAMETER_INTEGER_ARRAY: "int[]",
    ParameterType.PARAMETER_BOOL_ARRAY: "bool[]",
}


def parameter_reference(node: Node) -> list[dict]:
    """Every parameter the node declared: name, type, default, range, live or read-only."""
    rows = []
    for pname in sorted(node._parameters):  # rclpy keeps no public list of declared names
        d = node.describe_parameter(pname)
        value = node.get_parameter(pname).value
        rng = None
        if d.floating_point_range:
            r = d.floating_point_range[0]
            rng = (r.from_value, r.to_value)
        elif d.integer_range:
            r = d.integer_range[0]
            rng = (r.from_value, r.to_value)
        rows.append(
            {
                "name": pname,
                "type": _TYPE_NAMES.get(d.type, "any"),
                "default": value,
                "range": rng,
                "read_only": bool(d.read_only),
                "description": d.description,
            }
        )
    return rows


def _hosted(node: Node) -> tuple:
    """The other nodes a composed process runs beside ``node`` (none for most)."""
    return tuple(getattr(node, "hosted_nodes", ()))


def _help_text(
    name: str,
    module_doc: str,
    rows: list[dict],
    hosted: dict[str, list[dict]] | None = None,
    own: str = "",
) -> str:
    whose = f" of {own}" if hosted else ""
    lines = [
        f"usage: ros2 run salt_ros {name} [--ros-args -p NAME:=VALUE ... --params-file FILE]",
        "",
        (module_doc or "").strip().splitlines()[0] if module_doc else "",
        "",
        f"parameters{whose} (read-only ones are fixed at start; live ones take `ros2 param set`):",
    ]
    lines += _parameter_lines(rows)
    for other, its_rows in (hosted or {}).items():
        lines += ["", f"parameters of {other}, in this process under its own name:"]
        lines += _parameter_lines(its_rows)
    return "\n".join(lines)


def _parameter_lines(rows: list[dict]) -> list[str]:
    lines = []
    for r in rows:
        rng = f", range [{r['range'][0]}, {r['range'][1]}]" if r["range"] else ""
        if "range [" in r["description"]:
            rng = ""  # the description says it already
        mode = "read-only" if r["read_only"] else "live"
        lines.append(f"  {r['name']} ({r['type']}, {mode}, default {r['default']!r}{rng})")
        if r["description"]:
            lines.append(f"      {r['description']}")
    return lines


class QuickLog:
    """A node's logger for lines on the decision path, without rclpy's caller lookup.

    rclpy's logger finds its caller with ``inspect.getframeinfo`` on every call: 0.4 ms back
    to back and 1.0 ms after idling on this machine, as long as a whole decision's own work.
    This hands the caller's function, file and line to the same rcutils call, so the line
    looks the same and goes where every log line goes (the console, ``/rosout``, the log
    file), at the logger's level. rclpy's throttle and once filters are not offered. Where
    rclpy has no such call (another version), the node's own logger is used.
    """

    def __init__(self, node: Node):
        self.logger = node.get_logger()
        try:
            from rclpy.impl.implementation_singleton import rclpy_implementation

            self._emit = rclpy_implementation.rclpy_logging_rcutils_log
        except (ImportError, AttributeError):  # pragma: no cover - other rclpy versions
            self._emit = None

    def _log(self, severity, text: str, fallback) -> None:
        if self._emit is None:
            fallback(text)
            return
        if not self.logger.is_enabled_for(severity):
            return
        caller = sys._getframe(2)  # the frame that called info() / error()
        code = caller.f_code
        name = self.logger.name
        self._emit(severity, name, text, code.co_name, code.co_filename, caller.f_lineno)

    def info(self, text: str) -> None:
        """Log ``text`` at INFO."""
        self._log(rclpy.logging.LoggingSeverity.INFO, text, self.logger.info)

    def error(self, text: str) -> None:
        """Log ``text`` at ERROR."""
        self._log(rclpy.logging.LoggingSeverity.ERROR, text, self.logger.error)


def quick_goal_ids() -> bool:
    """Print goal ids (1-D uint8 arrays of 16) without numpy's array printer, in this process.

    rclpy's action server puts each goal's id into its debug lines whether or not debug is on
    (``str`` of a numpy array: 0.13 ms back to back, 0.25 ms after idling here), twice before
    it answers a goal request and again as the goal runs and ends. This prints such an array
    with the text numpy's printer gives it (``test/test_quick_log.py`` compares them) and
    leaves every other array to numpy's own ``array_str``. Returns False where numpy has no
    hook for it (numpy 2), and the printer then stays as it is.
    """
    import numpy as np

    hook = getattr(np, "set_string_function", None)
    if hook is None:  # pragma: no cover - numpy 2
        return False
    default = np.array_str

    def text(a) -> str:
        if a.ndim == 1 and a.size == 16 and a.dtype == np.uint8:
            items = [str(v) for v in a.tolist()]
            width = max(len(v) for v in items)  # numpy pads to the widest element
            return "[" + " ".join(v.rjust(width) for v in items) + "]"
        return default(a)

    hook(text, repr=False)
    return True


_DESCRIBING = False


def describing() -> bool:
    """True while a node is built only to list its parameters (``--help``).

    A node then declares everything as usual but leaves out what would change the world at
    start: a bag file, a served port, a hand-over secret made on first use.
    """
    return _DESCRIBING


def _wants_help(argv: list[str]) -> bool:
    """``-h``/``--help`` among the node's own arguments (not inside ``--ros-args``)."""
    from rclpy.utilities import remove_ros_args

    return any(a in ("-h", "--help") for a in remove_ros_args(argv)[1:])


def run(node_factory: Callable[[], Node], threads: int = 4, name: str | None = None) -> None:
    """Init rclpy, build the node, spin it, and shut down cleanly on Ctrl-C or SIGTERM.

    A node that cannot start says so under its own name (``name``, by default the factory's
    module, which is the node's name in this package) and exits non-zero: 2 for a parameter
    it cannot run with, 1 for anything else (with the traceback, which is a bug). A stop
    request ends the spin loop; the node is then destroyed and the process exits 0, within
    ``TEARDOWN_LIMIT_S`` (see ``StopRequest`` and ``exit_now``).
    """
    import traceback

    import torch

    module = node_factory.__module__
    if module == "__main__":  # python -m salt_ros.ros.nodes.<name>
        module = getattr(sys.modules["__main__"].__spec__, "name", "") or "salt_ros"
    name = name or module.rsplit(".", 1)[-1]
    # Nodes evaluate small batches: one intra-op thread each. More makes several node
    # processes on a small machine fight over cores (OpenMP workers spin-wait between ops).
    torch.set_num_threads(1)
    global _DESCRIBING
    stop = init(sys.argv)  # the stop request first: a Ctrl-C from here on is handled
    wants_help = _DESCRIBING = _wants_help(sys.argv)
    node = executor = None
    code = 0
    try:
        node = node_factory()
        if wants_help:  # the node's real declarations, then leave without spinning
            rows = parameter_reference(node)
            if "--json" in sys.argv:  # for the generated reference (docs/parameters.md)
                print(json.dumps(rows, default=str))
            else:
                doc = sys.modules[node_factory.__module__].__doc__
                # a composed process (filter_with_monitor): each node's own, under its name
                hosted = {n.get_name(): parameter_reference(n) for n in _hosted(node)}
                print(_help_text(name, doc, rows, hosted, node.get_name()))
        # Nodes that never block in a callback spin single-threaded: rclpy's multi-threaded
        # executor costs CPU and latency that the control loop cannot spare.
        executor = (
            SingleThreadedExecutor()
            if threads == 1
            else MultiThreadedExecutor(num_threads=threads)
        )
        # A composed process's other nodes first: in one wait, the executor runs their callbacks
        # before the node's own, so the monitor takes its newest state before the filter
        # decides on a request that waited beside it (after a long callback, a decision on
        # the state before a reset was seen otherwise).
        for other in _hosted(node):
            executor.add_node(other)
        executor.add_node(node)
        if not wants_help:
            # A node that decides on the spinning thread (goal_filter) drives the spin itself.
            spin_in = getattr(node, "spin_in", None)
            if spin_in is not None:
                spin_in(executor, stop)
            else:
                spin(executor, stop)
    except ParameterError as exc:
        print(f"[{name}] refusing to start: {exc}", file=sys.stderr)
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:  # noqa: BLE001 - name the node, then the bug's traceback
        if node is None:
            print(f"[{name}] failed to start: {exc}", file=sys.stderr)
        else:
            print(f"[{name}] stopped by an error: {exc}", file=sys.stderr)
        traceback.print_exc()
        code = 1
    finally:
        stop.phase = "stopping"
        begin_teardown()
        # More stop signals change nothing now; ignored, they cannot interrupt a system call
        # inside the middleware's teardown either (Python installs its handlers without
        # SA_RESTART). The teardown stays bounded by ``TEARDOWN_LIMIT_S``.
        stop.ignore_further()
        if executor is not None:  # the node leaves the executor before its entities go
            executor.remove_node(node)
            for other in _hosted(node) if node is not None else ():
                executor.remove_node(other)
            executor.shutdown(timeout_sec=1.0)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    exit_now(code)
