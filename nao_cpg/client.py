"""A user-side ROS 2 client of a nao_cpg graph: listen to topics, publish, call services, spin until
something happens — every wait bounded by a wall-clock timeout.

The ``nao-cpg`` stages drive the graph through it exactly as a user would with ``ros2 topic`` and
``ros2 service``, and the graph tests use it as their test-side node. It has an rclpy context of its
own and installs no signal handlers, so Ctrl-C stays with the program (which then ends the graph);
it holds Ctrl-C while rclpy takes a message and hands it on after.
"""
from __future__ import annotations

import signal
import threading
import time
from collections import deque
from contextlib import contextmanager


@contextmanager
def _interrupts_held():
    """Hold SIGINT and SIGTERM while rclpy takes messages, then hand one that came to the program's
    own handler. Raised inside rclpy's C++ message conversion, Ctrl-C's KeyboardInterrupt comes out
    as "RuntimeError: Unable to convert call argument" and the program's Ctrl-C handling never sees
    it. Only in the main thread, and only over handlers set from Python."""
    sigs = (signal.SIGINT, signal.SIGTERM)
    if threading.current_thread() is not threading.main_thread() or any(signal.getsignal(s) is None for s in sigs):
        yield
        return
    came: list[int] = []
    previous = {s: signal.signal(s, lambda signum, frame: came.append(signum)) for s in sigs}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        if came:
            handler = previous[came[0]]
            if callable(handler):
                handler(came[0], None)
            elif handler == signal.SIG_DFL:
                signal.raise_signal(came[0])


class ClientError(RuntimeError):
    """A service was not there or did not answer in time."""


class Listener:
    """Messages of one topic as they arrive: ``msgs`` (a bounded deque), their ``arrivals``
    (time.monotonic()), ``count`` and ``last``."""

    def __init__(self, maxlen: int):
        self.msgs: deque = deque(maxlen=maxlen)
        self.arrivals: deque = deque(maxlen=maxlen)
        self.count = 0

    def __call__(self, msg) -> None:
        self.msgs.append(msg)
        self.arrivals.append(time.monotonic())
        self.count += 1

    @property
    def last(self):
        return self.msgs[-1] if self.msgs else None

    def clear(self) -> None:
        self.msgs.clear()
        self.arrivals.clear()


class GraphClient:
    """An rclpy node + executor, in a context of its own (or a given one); ``close()`` ends them (and
    its own context)."""

    def __init__(self, name: str = "nao_cpg_client", env: dict | None = None, namespace: str = "",
                 context=None):
        """``env``: a graph's environment (``NodeGraph.env``) whose DDS settings (domain id, discovery,
        the loopback-only Fast DDS profile: ``graph.DDS_ENV_KEYS``) this process takes on (in
        os.environ: rclpy and Fast DDS read them at init), so it joins that graph as one of it.
        ``namespace``: the node's, against which relative topic and service names resolve.
        ``context``: an initialised rclpy context to make the node in (a node process's own, which
        the client then leaves running at ``close()``); default: a context of the client's own.
        It spins with rclpy's EventsExecutor where there is one (``nodes.common.make_executor``): a
        third of the single-threaded executor's cost per message, and a client that follows a walk
        takes every tick."""
        import os

        import rclpy
        from rclpy.signals import SignalHandlerOptions

        from nao_cpg.graph import DDS_ENV_KEYS
        from nao_cpg.nodes.common import make_executor

        for key in DDS_ENV_KEYS if env is not None else ():
            if key in env:
                os.environ[key] = env[key]
            else:
                os.environ.pop(key, None)
        self._own_context = context is None
        if self._own_context:
            context = rclpy.Context()
            rclpy.init(args=[], context=context, signal_handler_options=SignalHandlerOptions.NO)
        self.context = context
        self.node = rclpy.create_node(name, namespace=namespace, context=context, start_parameter_services=False)
        self.executor = make_executor(context)
        self.executor.add_node(self.node)
        self._entities: list = []
        self._clients: dict = {}  # service name -> client

    # -- spinning, always bounded by a wall-clock timeout
    def spin_once(self, timeout: float = 0.05) -> None:
        with _interrupts_held():
            self.executor.spin_once(timeout_sec=timeout)

    def spin_until(self, condition, timeout: float, poll: float = 0.05) -> bool:
        """Spin until ``condition()`` is true (returns True) or ``timeout`` wall seconds pass (False)."""
        deadline = time.monotonic() + timeout
        while True:
            if condition():
                return True
            left = deadline - time.monotonic()
            if left <= 0:
                return bool(condition())
            self.spin_once(min(poll, left))

    def spin_for(self, seconds: float) -> None:
        self.spin_until(lambda: False, seconds)

    # -- entities (``release()`` destroys them all; ``destroy(e)`` one)
    def listen(self, msg_type, topic: str, maxlen: int = 100_000, depth: int = 1000, latched: bool = False) -> Listener:
        """Keep the last ``maxlen`` messages of ``topic``; ``latched``: also the last one published
        before we subscribed (a transient-local topic, like ``fallen`` or ``cpg_node/running``)."""
        listener = Listener(maxlen)
        if latched:
            from nao_cpg.nodes.common import LATCHED
            self.subscribe(msg_type, topic, listener, LATCHED)
        else:
            self.subscribe(msg_type, topic, listener, depth)
        return listener

    def subscribe(self, msg_type, topic: str, callback, depth=1000, raw: bool = False):
        """``raw``: the callback gets the message's serialized (CDR) bytes, not a message object."""
        sub = self.node.create_subscription(msg_type, topic, callback, depth, raw=raw)
        self._entities.append(("sub", sub))
        return sub

    def publisher(self, msg_type, topic: str, depth: int = 100):
        pub = self.node.create_publisher(msg_type, topic, depth)
        self._entities.append(("pub", pub))
        return pub

    def wait_for_subscriber(self, pub, timeout: float = 10.0) -> bool:
        return self.spin_until(lambda: pub.get_subscription_count() > 0, timeout)

    def delivered(self, pub, timeout: float = 10.0) -> bool:
        """Whether every reliable subscriber of ``pub`` acknowledged all it published within ``timeout``
        wall seconds: then each holds them in its queue, ahead of anything it gets later."""
        from rclpy.duration import Duration
        return pub.wait_for_all_acked(Duration(nanoseconds=int(timeout * 1e9)))

    def call(self, srv_type, name: str, request=None, timeout: float = 10.0, retries: int = 0):
        """Call service ``name`` and return its response; ClientError if it is not there, does not
        answer within ``timeout`` wall seconds (shared by ``retries + 1`` tries: only for requests
        that are safe to repeat) or its server leaves the graph while we wait. One client per
        service is kept. A new client waits a moment after the service looks ready: Fast DDS drops
        the answers of a server that has not yet matched the client's response reader ("failed to
        send response (timeout)"), which happens under load."""
        deadline = time.monotonic() + timeout
        client = self._clients.get(name)
        if client is None:
            client = self.node.create_client(srv_type, name)
            self._entities.append(("client", client))
            if not self.spin_until(client.service_is_ready, timeout):
                self.destroy(client)
                raise ClientError(f"service {name} not available within {timeout} s")
            self._clients[name] = client
            self.spin_for(min(0.3, max(deadline - time.monotonic(), 0.0)))
        share = max(deadline - time.monotonic(), 0.5) / (retries + 1)
        for _ in range(retries + 1):
            future = client.call_async(request if request is not None else srv_type.Request())
            if self._answered(client, future, share):
                return future.result()
            client.remove_pending_request(future)
        raise ClientError(f"service {name} did not answer within {timeout} s ({retries + 1} tries)")

    def _answered(self, client, future, timeout: float) -> bool:
        """Spin until ``future`` is done (True) or ``timeout`` passes (False); ClientError once the
        service has been gone from the graph for three checks a second apart (its server died)."""
        deadline, gone = time.monotonic() + timeout, 0
        while not self.spin_until(future.done, min(1.0, max(deadline - time.monotonic(), 0.0))):
            gone = 0 if client.service_is_ready() else gone + 1
            if gone >= 3:
                client.remove_pending_request(future)
                raise ClientError(f"service {client.srv_name}: its server left the graph")
            if time.monotonic() >= deadline:
                return False
        return True

    def destroy(self, entity) -> None:
        for item in [e for e in self._entities if e[1] is entity]:
            self._entities.remove(item)
            self._clients = {k: c for k, c in self._clients.items() if c is not entity}
            self._destroy(*item)

    def _destroy(self, kind: str, entity) -> None:
        {"sub": self.node.destroy_subscription, "pub": self.node.destroy_publisher,
         "client": self.node.destroy_client}[kind](entity)

    @contextmanager
    def scoped(self):
        """A block whose subscriptions, publishers and clients are destroyed at its end. What a client
        no longer reads must go: the EventsExecutor takes every message in arrival order, so a client
        that falls behind a fast lockstep sim on topics it no longer needs delays what it does need
        without end (a new subscription heard nothing for 60 s on a loaded machine)."""
        first = len(self._entities)

        def drop() -> None:
            for item in reversed(self._entities[first:]):
                self.destroy(item[1])
        try:
            yield self
        except Exception:
            drop()
            raise
        # an interrupt (Ctrl-C, SIGTERM) leaves them to close(), which ends the client as before
        drop()

    def release(self) -> None:
        """Destroy every subscription, publisher and client made here, and drop what they had queued."""
        for item in reversed(self._entities):
            self._destroy(*item)
        self._entities.clear()
        self._clients.clear()
        self.spin_once(0.0)

    def close(self) -> None:
        self.release()
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        if self._own_context and self.context.ok():
            self.context.shutdown()

    def __enter__(self) -> "GraphClient":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
