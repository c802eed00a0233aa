"""What every nao_cpg node shares: parameter declaration and a main() that owns the process."""
from __future__ import annotations

import math
import signal
import sys
import time
from typing import Any, Callable

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException, ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import Bool

#: state topics (fallen, walking, running, playing): sent on change, the last one kept for late subscribers
LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)
#: what a controller subscribes the sim's state with: only the newest is kept, stale ones are dropped
NEWEST = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)

#: what a per-tick topic is published with. A reliable DDS writer keeping the last N drops the oldest
#: sample even when a reader has not got it yet, and Fast DDS repairs a sample lost on the way only
#: after its next heartbeat (every 3 s of wall time). N must hold more than 3 s of wall time at the
#: fastest a sim runs (10x real time in lockstep with a trivial controller): 5000 ticks is 50 s of sim
#: time, 5 s of wall time at that pace (docs/environment.md: what the depth costs).
#: With 1000, a recorder on a loaded CI machine lost the first 18 joint_states of a walk for good.
STREAM = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)

#: a parameter check: the value -> None if acceptable, else what it must be ("must be > 0")
Check = Callable[[Any], "str | None"]


class ParameterError(ValueError):
    """A parameter value the node cannot start with; the message names the parameter."""


def number(lo: float = -math.inf, hi: float = math.inf, *, lo_open: bool = False, zero: bool = False) -> Check:
    """A check for a finite number in [lo, hi] (``lo_open``: (lo, hi]); ``zero``: 0 is also accepted
    (a switch-off value such as real_time_factor 0). A closed range also goes into the parameter's
    descriptor (``declare``), so ``ros2 param describe`` shows it and rcl refuses a set outside it."""
    bounds = f"{'(' if lo_open else '['}{lo:g}, {hi:g}]"
    what = f"must be 0 or a finite number in {bounds}" if zero else f"must be a finite number in {bounds}"

    def check(value) -> str | None:
        if zero and value == 0:
            return None
        ok = math.isfinite(value) and (lo < value if lo_open else lo <= value) and value <= hi
        return None if ok else what
    check.range = None if lo_open or zero else (lo, hi)
    return check


def _descriptor(description: str, read_only: bool, default, check: Check | None) -> ParameterDescriptor:
    """The parameter's descriptor: its description and, for a number checked against a closed range,
    that range (an integer one for an integer parameter)."""
    desc = ParameterDescriptor(description=description, read_only=read_only)
    span = getattr(check, "range", None)
    if span is not None and isinstance(default, bool):
        span = None
    if span is not None and isinstance(default, int):
        big = 2**63 - 1
        lo, hi = (max(-big, int(math.ceil(span[0]))) if math.isfinite(span[0]) else -big,
                  min(big, int(span[1])) if math.isfinite(span[1]) else big)
        desc.integer_range = [IntegerRange(from_value=lo, to_value=hi, step=1)]
    elif span is not None and isinstance(default, float):
        desc.floating_point_range = [FloatingPointRange(from_value=float(span[0]), to_value=float(span[1]), step=0.0)]
    return desc


def declare(node: Node, name: str, default, description: str, read_only: bool = True,
            check: Check | None = None):
    """Declare ``name`` and return its value (typed like ``default``); ``check`` refuses a bad value
    (a ParameterError that names the parameter and says what it must be).

    A floating-point parameter also takes an integer value (``-p real_time_factor:=0`` and
    ``real_time_factor: 1`` in a YAML file are integers to ROS); any other type mismatch is a
    ParameterError that names the parameter."""
    desc = _descriptor(description, read_only, default, check)
    try:
        value = node.declare_parameter(name, default, desc).value
    except InvalidParameterValueException:  # an override outside the descriptor's range
        value = node.declare_parameter(name, default, ParameterDescriptor(dynamic_typing=True)).value
        raise ParameterError(f"parameter {name} {check(value) or 'is out of range'}, got {value!r}") from None
    except InvalidParameterTypeException:
        # read the override with loose typing, then declare the parameter properly typed
        loose = node.declare_parameter(name, default, ParameterDescriptor(dynamic_typing=True)).value
        node.undeclare_parameter(name)
        if not (isinstance(default, float) and isinstance(loose, int) and not isinstance(loose, bool)):
            raise ParameterError(f"parameter {name} must be of type {type(default).__name__}, "
                                 f"got {loose!r} ({type(loose).__name__})") from None
        reason = check(float(loose)) if check is not None else None
        if reason:
            raise ParameterError(f"parameter {name} {reason}, got {float(loose)!r}") from None
        value = node.declare_parameter(name, float(loose), desc, ignore_override=True).value
    reason = check(value) if check is not None else None
    if reason:
        raise ParameterError(f"parameter {name} {reason}, got {value!r}")
    return value


class ParameterTable:
    """One table of checks for a node's parameters, used at start-up (``declare``: ParameterError,
    exit 2) and at run time (``refuse``, for an on-set-parameters callback: the set fails with the
    reason, nothing is applied)."""

    def __init__(self, node: Node):
        self.node = node
        self.checks: dict[str, Check] = {}

    def declare(self, name: str, default, description: str, read_only: bool = True, check: Check | None = None):
        if check is not None:
            self.checks[name] = check
        return declare(self.node, name, default, description, read_only, check)

    def refuse(self, params) -> SetParametersResult:
        for prm in params:
            check = self.checks.get(prm.name)
            reason = check(prm.value) if check is not None else None
            if reason:
                return SetParametersResult(successful=False, reason=f"{prm.name} {reason}, got {prm.value!r}")
        return SetParametersResult(successful=True)


class StatePublisher:
    """A latched Bool state topic, sent when the state changes (and once at start)."""

    def __init__(self, node: Node, topic: str, initial: bool = False):
        self.pub = node.create_publisher(Bool, topic, LATCHED)
        self.value = bool(initial)
        self.pub.publish(Bool(data=self.value))

    def set(self, value: bool) -> bool:
        """Publish ``value`` if it differs from the last one sent; True if it changed."""
        value = bool(value)
        if value == self.value:
            return False
        self.value = value
        self.pub.publish(Bool(data=value))
        return True


class LogThrottle:
    """Which warnings about bad input to log: a reason again only after ``period_s``, and at most
    ``burst`` lines per ``period_s`` in all, so a flood of bad messages writes a few short lines,
    while a different mistake is still reported at once."""

    def __init__(self, period_s: float = 5.0, burst: int = 10):
        self.period_s, self.burst = period_s, burst
        self.last: dict[str, float] = {}  # reason -> when it was last logged
        self.window: list[float] = []  # when the lines of the current period were logged
        self.skipped = 0

    def allow(self, reason: str, now: float | None = None) -> int | None:
        """None: don't log; else log, and the number returned were left out since the last line."""
        now = time.monotonic() if now is None else now
        self.window = [t for t in self.window if now - t < self.period_s]
        if now - self.last.get(reason, -math.inf) < self.period_s or len(self.window) >= self.burst:
            self.skipped += 1
            return None
        if len(self.last) > 1000:
            self.last.clear()
        self.last[reason] = now
        self.window.append(now)
        skipped, self.skipped = self.skipped, 0
        return skipped


def run_node(factory: Callable[[], Node], spin: Callable[[Node], int | None] | None = None,
             args: list[str] | None = None, signals: str = "rclpy") -> int:
    """Create the node, run it (``spin(node)``, whose int answer is the exit code, or ``rclpy.spin``)
    and end cleanly on Ctrl-C/SIGTERM; the node's ``close()`` (if it has one) runs before it is destroyed.

    A malformed --params-file or bad --ros-args, or a ParameterError (or any ValueError,
    FileNotFoundError, KeyError) while constructing, stops the process with exit code 2 and a line
    that names the problem. What Ctrl-C (SIGINT) and SIGTERM do, by ``signals``:

    * ``"rclpy"``: rclpy's handlers shut rclpy down; the spin ends, exit 0.
    * ``"shutdown"``: the same, but Ctrl-C raises no KeyboardInterrupt (which the EventsExecutor
      would raise inside a callback, in the middle of a bag write, say).
    * ``"interrupt"``: no rclpy handlers (they would shut the context down under the feet of
      threads waiting for answers, which then never come); both signals raise KeyboardInterrupt in
      the main thread and end the process with 130, the node left to the process exit (threads may
      still be spinning parts of it)."""
    if signals not in ("rclpy", "shutdown", "interrupt"):
        raise ValueError(f"signals must be 'rclpy', 'shutdown' or 'interrupt', got {signals!r}")
    if signals == "shutdown":  # installed before rclpy.init, whose handler then runs first and calls this one
        signal.signal(signal.SIGINT, lambda *_: rclpy.try_shutdown())
    try:
        if signals == "interrupt":
            rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        else:
            rclpy.init(args=args)
    except Exception as exc:  # RCLError: a malformed --params-file or bad --ros-args
        print(f"[FATAL] bad arguments: {_first_line(exc)}", file=sys.stderr, flush=True)
        return 2
    if signals == "interrupt":
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, _raise_interrupt)
    node = None
    try:
        node = _construct(factory)
        return 2 if node is None else _spin(node, spin)
    except KeyboardInterrupt:
        if signals != "interrupt":
            return 0
        node = None
        return 130
    finally:
        if node is not None:
            close = getattr(node, "close", None)
            if close is not None:
                close()
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


def _construct(factory: Callable[[], Node]) -> Node | None:
    """The node, or None after a line that names the bad parameter it cannot start with."""
    try:
        return factory()
    except (ParameterError, ParameterException, ValueError, FileNotFoundError, KeyError) as exc:
        msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        print(f"[FATAL] bad parameter: {msg}", file=sys.stderr, flush=True)
        return None


def _spin(node: Node, spin: Callable[[Node], int | None] | None) -> int:
    try:
        code = (spin or rclpy.spin)(node)
    except ExternalShutdownException:
        return 0
    except Exception:
        # SIGINT/SIGTERM shut the context down while the loop was inside an rclpy call (spin_once,
        # publish): that call raises RCLError "context is not valid". A clean end, not a crash.
        if rclpy.ok():
            raise
        return 0
    return code if isinstance(code, int) else 0


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt(f"signal {signum}")


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def make_executor(context: rclpy.Context | None = None):
    """rclpy's EventsExecutor (jazzy and newer) where it exists, else the single-threaded one, on
    ``context`` (default: the process's): a third of the single-threaded executor's cost per spin,
    which the sim pays every tick."""
    try:
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    except ImportError:
        return rclpy.executors.SingleThreadedExecutor(context=context)


def spin_until_shutdown(node: Node) -> None:
    """Spin ``node`` until rclpy shuts down (Ctrl-C, SIGTERM). EventsExecutor.spin() does not return
    on SIGTERM, so this loops on spin_once."""
    executor = make_executor()
    executor.add_node(node)
    while rclpy.ok():
        executor.spin_once(timeout_sec=0.1)
