"""recorder_node: records the graph's topics into rosbag2 bags (see docs/contract.md, "recorder_node").

Each topic is subscribed with ``raw=True`` (its type from ``nao_cpg.bag.MSGTYPES``) and the CDR bytes
go to the bag unchanged, stamped with the time they were received (the node's clock: wall time, or
sim time with ``use_sim_time``). ``~/start`` opens a new bag folder under ``output_dir``; ``~/stop``
closes it (so does the end of the process on Ctrl-C or SIGTERM) and says where it is. A bag holds
what reached the recorder between the two, whenever its executor takes it (on a loaded machine it can
run a second or more behind the publishers): what is still waiting at ``~/start`` is left out, what
is waiting at ``~/stop`` is written.

A killed recorder (SIGKILL) loses at most the last second of messages: the bag's file is flushed
(an mcap chunk written, a sqlite3 transaction committed) every ``FLUSH_S`` of wall time, by the
message that finds it due or by a timer when messages stop. A write that fails (disk full, file size
limit) ends the recording: the bag is closed with what it holds, the node logs the reason and answers
it on ``~/status`` and ``~/stop``, and lives on (``~/start`` again, e.g. with another output_dir).
"""
from __future__ import annotations

from functools import partial

import rclpy

from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

from nao_cpg import bag
from nao_cpg.nodes.common import ParameterError, declare, run_node, spin_until_shutdown
from nao_cpg.nodes.messages import message_class

FLUSH_S = 0.5  # wall s: the most a message waits before it is in the bag's file

class RecorderNode(Node):
    def __init__(self, **node_options):
        super().__init__("recorder_node", **node_options)
        self.label = self.get_fully_qualified_name()
        output_dir = declare(self, "output_dir", "bags", "folder under which each ~/start makes a new bag", False)
        self.storage = declare(self, "storage", "mcap", "rosbag2 storage: mcap or sqlite3")
        self.compression = declare(self, "compression", "none",
                                   "none, or zstd: rosbag2 file-mode compression when the bag is closed")
        topics = declare(self, "topics", list(bag.DEFAULT_TOPICS),
                         "topics to record (relative names; name=pkg/msg/Type for a type not in the table)")
        autostart = declare(self, "autostart", False, "start recording at once")
        if self.storage not in bag.STORAGES:
            raise ParameterError(f"storage must be one of {', '.join(bag.STORAGES)}, got {self.storage!r}")
        if self.compression not in bag.COMPRESSIONS:
            raise ParameterError(f"compression must be one of {', '.join(bag.COMPRESSIONS)}, "
                                 f"got {self.compression!r}")
        if not topics or topics == [""]:
            raise ParameterError("topics: give at least one topic to record")
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.writer: bag.BagWriter | None = None
        self.failure: str | None = None  # why the last recording ended by itself (a failed write)
        self.topics = []
        self.readers = []  # (topic, msgtype, subscription)
        self.matched: dict[str, int] = {}  # topic -> publishers matched with
        for spec in topics:
            try:
                msgtype = bag.topic_type(spec)
                cls = message_class(msgtype)
            except ValueError as exc:
                raise ParameterError(f"topics: {exc}") from None
            name = self.resolve_topic_name(spec.split("=")[0])  # the resolved name goes in the bag
            events = SubscriptionEventCallbacks(matched=partial(self._on_matched, name))
            sub = self.create_subscription(cls, name, partial(self._on_message, name, msgtype), qos, raw=True,
                                           event_callbacks=events)
            self.topics.append(name)
            self.readers.append((name, msgtype, sub))
        self.create_service(Trigger, "~/start", self._on_start)
        self.create_service(Trigger, "~/stop", self._on_stop)
        self.create_service(Trigger, "~/status", self._on_status)
        # wall time: with use_sim_time a paused sim would hold the flush back
        self.create_timer(FLUSH_S / 2, self._flush_due, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f"recorder for {', '.join(self.topics)} ({self.storage}), bags under {output_dir}")
        if autostart:
            ok, message = self.start()
            if not ok:
                raise ParameterError(f"autostart: {message}")

    def _on_matched(self, topic: str, info) -> None:
        self.matched[topic] = info.current_count
        if info.current_count_change > 0 and info.current_count == info.current_count_change:
            self.get_logger().info(f"{topic}: {info.current_count} publisher(s) found")

    def _on_message(self, topic: str, msgtype: str, data: bytes) -> None:
        if self.writer is not None:
            try:
                self.writer.write(topic, msgtype, self.get_clock().now().nanoseconds, data)
            except bag.BagError as exc:
                self._failed(exc)

    def _flush_due(self) -> None:
        if self.writer is not None:
            try:
                self.writer.flush(self.writer.flush_s)
            except bag.BagError as exc:
                self._failed(exc)

    def _failed(self, exc: bag.BagError, writer: bag.BagWriter | None = None) -> None:
        """The writer closed the bag with what it holds: recording has stopped, for the reason given."""
        writer, self.writer = writer or self.writer, None
        self.failure = f"recording stopped: {exc}"
        self._log("error", f"{self.failure} ({writer.message_count} messages in {writer.path})")

    def _log(self, level: str, message: str) -> None:
        if not rclpy.ok(context=self.context):  # the end of the process: rosout (and the node's handle) are gone
            print(f"[{level.upper()}] [{self.label}]: {message}", flush=True)
        elif level == "error":  # (rclpy wants one severity per line that logs)
            self.get_logger().error(message)
        else:
            self.get_logger().info(message)

    def start(self) -> tuple[bool, str]:
        if self.writer is not None:
            return False, f"already recording to {self.writer.path}"
        self._drain(write=False)  # what reached the recorder before the start is not the recording's
        try:
            output_dir = self.get_parameter("output_dir").value
            writer = bag.BagWriter(bag.new_bag_path(output_dir), self.storage, self.compression, FLUSH_S).open()
        except bag.BagError as exc:
            self.get_logger().error(str(exc))
            return False, str(exc)
        self.writer, self.failure = writer, None
        self.get_logger().info(f"recording to {writer.path}")
        return True, f"recording to {writer.path}"

    def _drain(self, write: bool) -> None:
        """Take the messages waiting in the subscriptions' queues: into the bag (``write``), as the
        executor would have, or away."""
        for topic, msgtype, sub in self.readers:
            while True:
                with sub.handle:
                    taken = sub.handle.take_message(sub.msg_type, sub.raw)
                if taken is None:
                    break
                if write:
                    self._on_message(topic, msgtype, taken[0])
                    if self.writer is None:  # the write failed: the bag is closed
                        return

    def stop(self) -> tuple[bool, str]:
        if self.writer is not None and rclpy.ok(context=self.context):
            self._drain(write=True)
        writer, self.writer = self.writer, None
        if writer is None:
            return False, f"not recording ({self.failure})" if self.failure else "not recording"
        try:
            path = writer.close()
        except bag.BagError as exc:
            self._failed(exc, writer)
            return False, self.failure
        counts = ", ".join(f"{t} {n}" for t, n in writer.counts.items()) or "nothing"
        message = f"bag {path}: {writer.message_count} messages ({counts})"
        self._log("info", message)
        return True, message

    def status(self) -> str:
        """Per topic: the publishers this recorder is matched with, and the messages in the open bag."""
        counts = self.writer.counts if self.writer is not None else {}
        if self.writer is not None:
            state = f"recording to {self.writer.path}"
        else:
            state = f"not recording ({self.failure})" if self.failure else "not recording"
        return state + "; " + ", ".join(f"{t}: {self.matched.get(t, 0)} publisher(s), {counts.get(t, 0)} messages"
                                        for t in self.topics)

    def _on_status(self, request, response):
        response.success, response.message = self.writer is not None, self.status()
        return response

    def _on_start(self, request, response):
        response.success, response.message = self.start()
        return response

    def _on_stop(self, request, response):
        response.success, response.message = self.stop()
        return response

    def close(self) -> None:
        """The end of the process (Ctrl-C, SIGTERM): the bag is closed, readable."""
        if self.writer is not None:
            self.stop()


def main(args=None) -> int:
    # Ctrl-C ends the process like SIGTERM does, by shutting rclpy down: no KeyboardInterrupt in the
    # middle of a bag write
    return run_node(RecorderNode, spin_until_shutdown, args, signals="shutdown")


if __name__ == "__main__":
    raise SystemExit(main())
