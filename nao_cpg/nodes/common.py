"""What every nao_cpg node shares: parameter declaration and a main() that owns the process."""
from __future__ import annotations

import sys
from typing import Callable

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node


class ParameterError(ValueError):
    """A parameter value the node cannot start with; the message names the parameter."""


def declare(node: Node, name: str, default, description: str, read_only: bool = True):
    """Declare ``name`` and return its value (typed like ``default``)."""
    desc = ParameterDescriptor(description=description, read_only=read_only)
    return node.declare_parameter(name, default, desc).value


def run_node(factory: Callable[[], Node], spin: Callable[[Node], None] | None = None,
             args: list[str] | None = None) -> int:
    """Create the node, spin it (``spin(node)`` or ``rclpy.spin``) and end cleanly on Ctrl-C/SIGTERM.

    A ParameterError (or any ValueError/FileNotFoundError/KeyError while constructing) stops the
    process with exit code 2 and a message that names the problem."""
    rclpy.init(args=args)
    node = None
    try:
        try:
            node = factory()
        except (ParameterError, ValueError, FileNotFoundError, KeyError) as exc:
            msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
            print(f"[FATAL] bad parameter: {msg}", file=sys.stderr, flush=True)
            return 2
        (spin or rclpy.spin)(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            close = getattr(node, "close", None)
            if close is not None:
                close()
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0
