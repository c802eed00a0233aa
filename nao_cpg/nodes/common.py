"""What every nao_cpg node shares: parameter declaration and a main() that owns the process."""
from __future__ import annotations

import sys
from typing import Callable

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.exceptions import InvalidParameterTypeException, ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node


class ParameterError(ValueError):
    """A parameter value the node cannot start with; the message names the parameter."""


def declare(node: Node, name: str, default, description: str, read_only: bool = True):
    """Declare ``name`` and return its value (typed like ``default``).

    A floating-point parameter also takes an integer value (``-p real_time_factor:=0`` and
    ``real_time_factor: 1`` in a YAML file are integers to ROS); any other type mismatch is a
    ParameterError that names the parameter."""
    desc = ParameterDescriptor(description=description, read_only=read_only)
    try:
        return node.declare_parameter(name, default, desc).value
    except InvalidParameterTypeException:
        pass
    # read the override with loose typing, then declare the parameter properly typed
    loose = node.declare_parameter(name, default, ParameterDescriptor(dynamic_typing=True)).value
    node.undeclare_parameter(name)
    if isinstance(default, float) and isinstance(loose, int) and not isinstance(loose, bool):
        return node.declare_parameter(name, float(loose), desc, ignore_override=True).value
    raise ParameterError(f"parameter {name} must be of type {type(default).__name__}, "
                         f"got {loose!r} ({type(loose).__name__})")


def run_node(factory: Callable[[], Node], spin: Callable[[Node], None] | None = None,
             args: list[str] | None = None) -> int:
    """Create the node, spin it (``spin(node)`` or ``rclpy.spin``) and end cleanly on Ctrl-C/SIGTERM.

    A ParameterError (or any ValueError/FileNotFoundError/KeyError while constructing) stops the
    process with exit code 2 and a message that names the problem. Ctrl-C and SIGTERM end it with 0."""
    rclpy.init(args=args)
    node = None
    try:
        try:
            node = factory()
        except (ParameterError, ParameterException, ValueError, FileNotFoundError, KeyError) as exc:
            msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
            print(f"[FATAL] bad parameter: {msg}", file=sys.stderr, flush=True)
            return 2
        try:
            (spin or rclpy.spin)(node)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        except Exception:
            # SIGINT/SIGTERM shut the context down while the loop was inside an rclpy call (spin_once,
            # publish): that call raises RCLError "context is not valid". A clean end, not a crash.
            if rclpy.ok():
                raise
    finally:
        if node is not None:
            close = getattr(node, "close", None)
            if close is not None:
                close()
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


def make_executor():
    """rclpy's EventsExecutor (jazzy and newer) where it exists, else the single-threaded one: a
    third of the single-threaded executor's cost per spin, which the sim pays every tick."""
    try:
        from rclpy.experimental import EventsExecutor
        return EventsExecutor()
    except ImportError:
        return rclpy.executors.SingleThreadedExecutor()


def spin_until_shutdown(node: Node) -> None:
    """Spin ``node`` until rclpy shuts down (Ctrl-C, SIGTERM). EventsExecutor.spin() does not return
    on SIGTERM, so this loops on spin_once."""
    executor = make_executor()
    executor.add_node(node)
    while rclpy.ok():
        executor.spin_once(timeout_sec=0.1)
