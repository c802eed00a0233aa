"""The node executables (``ros2 run nao_cpg sim_node`` ...): each imports its node module and runs its
``main``. A node takes about a second to import (rclpy, numpy, pybullet, numba); Ctrl-C or SIGTERM in
that second ends the process quietly, as it does once the node runs, instead of with a
KeyboardInterrupt traceback (or rclpy's "The C extension ... failed to import" when it lands inside
rclpy's own import). SIGUSR1 prints every thread's stack to the process's stderr and the node goes
on: ``nao_cpg.graph.NodeGraph.end`` sends it to a process that ignored SIGINT and SIGTERM before it
kills it, so a hung node's log says where it hung. Only ``faulthandler``, ``signal`` and
``importlib`` are imported here.
"""
from __future__ import annotations

import faulthandler
import importlib
import signal

_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class _Interrupted(BaseException):
    """A signal came while the node module was still importing."""


def _run(module: str, interrupted_code: int = 0) -> int:
    """``nao_cpg.nodes.<module>.main()``; ``interrupted_code``: the exit code of a process ended by a
    signal before its main ran (what the node's main returns on one)."""
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    came: list[int] = []

    def interrupted(signum, frame):
        came.append(signum)
        raise _Interrupted(signum)

    previous = {s: signal.signal(s, interrupted) for s in _SIGNALS}
    try:
        main = importlib.import_module(f"nao_cpg.nodes.{module}").main
    except (_Interrupted, ImportError):
        if not came:
            raise
        return interrupted_code
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    if came:  # the signal came as the import ended
        return interrupted_code
    try:
        return main()
    except KeyboardInterrupt:  # Ctrl-C between here and the handlers main installs with rclpy
        return interrupted_code


def sim_node() -> int:
    return _run("sim_node")


def walk_node() -> int:
    return _run("walk_node")


def recorder_node() -> int:
    return _run("recorder_node")


def replay_node() -> int:
    return _run("replay_node")


def cpg_node() -> int:
    return _run("cpg_node")


def ga_node() -> int:
    return _run("ga_node", interrupted_code=130)
