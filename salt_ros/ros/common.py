"""Shared node plumbing: parameter declaration with descriptors, validation, diagnostics, main."""

from __future__ import annotations

import sys
from collections.abc import Callable

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.executors import (
    ExternalShutdownException,
    MultiThreadedExecutor,
    SingleThreadedExecutor,
)
from rclpy.node import Node

_TYPES = {
    bool: ParameterType.PARAMETER_BOOL,
    int: ParameterType.PARAMETER_INTEGER,
    float: ParameterType.PARAMETER_DOUBLE,
    str: ParameterType.PARAMETER_STRING,
}


class ParameterError(ValueError):
    """A node parameter has a value the node cannot run with."""


def declare(node: Node, name: str, default, description: str, check: Callable | None = None):
    """Declare a typed parameter with a descriptor and return its value, validated.

    ``check(value)`` returns an error string (or None); a bad value raises ParameterError
    naming the parameter, so the node refuses to start with a clear message.
    """
    if isinstance(default, list):
        ptype = (
            ParameterType.PARAMETER_DOUBLE_ARRAY
            if all(isinstance(v, float) for v in default)
            else ParameterType.PARAMETER_STRING_ARRAY
        )
    else:
        ptype = _TYPES[type(default)]
    desc = ParameterDescriptor(name=name, type=ptype, description=description)
    try:
        value = node.declare_parameter(name, default, desc).value
    except Exception as exc:  # rclpy raises InvalidParameterTypeException and others
        raise ParameterError(f"parameter {name!r}: {exc}") from exc
    if check is not None:
        problem = check(value)
        if problem:
            raise ParameterError(f"parameter {name!r} = {value!r}: {problem}")
    return value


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


def declare_state_timeout(node: Node) -> float:
    """The shared ``state_timeout`` parameter, s (filter, monitor and executor)."""
    return declare(
        node,
        "state_timeout",
        0.5,
        "s: an older state approves nothing and stops an execution (shared)",
        positive,
    )


def positive(value) -> str | None:
    """Check for a strictly positive number."""
    return None if value > 0 else "must be > 0"


def non_negative(value) -> str | None:
    """Check for a number >= 0."""
    return None if value >= 0 else "must be >= 0"


def diagnostics(node: Node, name: str, level: int, message: str, values: dict) -> DiagnosticArray:
    """A DiagnosticArray with one status for this node."""
    arr = DiagnosticArray()
    arr.header.stamp = node.get_clock().now().to_msg()
    st = DiagnosticStatus(level=bytes([level]), name=name, message=message)
    st.hardware_id = "salt_ros"
    st.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
    arr.status = [st]
    return arr


def run(node_factory: Callable[[], Node], threads: int = 4) -> None:
    """Init rclpy, build the node, spin it, and shut down cleanly on Ctrl-C or SIGTERM."""
    import torch

    # Nodes evaluate small batches: one intra-op thread each. More makes several node
    # processes on a small machine fight over cores (OpenMP workers spin-wait between ops).
    torch.set_num_threads(1)
    rclpy.init(args=sys.argv)
    node = None
    try:
        node = node_factory()
        # Nodes that never block in a callback spin single-threaded: rclpy's multi-threaded
        # executor costs CPU and latency that the control loop cannot spare.
        executor = (
            SingleThreadedExecutor()
            if threads == 1
            else MultiThreadedExecutor(num_threads=threads)
        )
        executor.add_node(node)
        executor.spin()
    except ParameterError as exc:
        print(f"[{getattr(node, 'name', 'salt_ros')}] refusing to start: {exc}", file=sys.stderr)
        sys.exit(2)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
