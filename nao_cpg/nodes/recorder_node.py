"""recorder_node: records the graph's topics into rosbag2 bags (see docs/contract.md, "recorder_node").

Each topic is subscribed with ``raw=True`` (its type from ``nao_cpg.bag.MSGTYPES``) and the CDR bytes
go to the bag unchanged, stamped with the time they were received (the node's clock: wall time, or
sim time with ``use_sim_time``). ``~/start`` opens a new bag folder under ``output_dir``; ``~/stop``
closes it (so does the end of the process on Ctrl-C or SIGTERM) and says where it is. A bag holds
what reached the recorder between the two, whenever its executor takes it (on a loaded machine it can
run a second or more behind the publishers): what is still waiting at ``~/start`` is left out, what
is waiting at ``~/stop`` is written.

With ``tf`` (the default) every bag also holds the robot: ``robot_description`` (the URDF sim_node
publishes, latched) and ``tf_static`` once at the start, and ``tf`` computed from each joint_states
(the moving joints) and odom (odom -> base_footprint -> base_link) it records, as robot_state_publisher
and an odometry node would publish them (``nao_cpg.model.tf``), so ``ros2 bag play`` of any bag shows
the walking robot in RViz whether or not tf2_msgs is installed where it was recorded.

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
from std_srvs.srv import Trigger

from std_msgs.msg import String

from nao_cpg import bag, cdr
from nao_cpg.model.tf import TfTree, tf_of_joint_state, tf_of_odometry
from nao_cpg.nodes.common import LATCHED, STREAM, ParameterError, declare, run_node, spin_until_shutdown
from nao_cpg.nodes.messages import message_class

TF_TYPE = bag.MSGTYPES["tf"]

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
        record_tf = declare(self, "tf", True, "also write robot_description, tf_static and tf (the robot's TF tree "
                            "from robot_description, joint_states and odom) into every bag")
        if self.storage not in bag.STORAGES:
            raise ParameterError(f"storage must be one of {', '.join(bag.STORAGES)}, got {self.storage!r}")
        if self.compression not in bag.COMPRESSIONS:
            raise ParameterError(f"compression must be one of {', '.join(bag.COMPRESSIONS)}, "
                                 f"got {self.compression!r}")
        if not topics or topics == [""]:
            raise ParameterError("topics: give at least one topic to record")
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
            sub = self.create_subscription(cls, name, partial(self._on_message, name, msgtype), STREAM, raw=True,
                                           event_callbacks=events)
            self.topics.append(name)
            self.readers.append((name, msgtype, sub))
        self.tree: TfTree | None = None  # from robot_description, once it came
        self.description: bytes | None = None
        self.description_written = False
        self.tf_sources: dict[str, str] = {}  # recorded topic -> what TF comes of it
        if record_tf:
            self.tf_topics = {name: self.resolve_topic_name(name) for name in bag.TF_TOPICS}
            self.tf_sources = {self.resolve_topic_name("joint_states"): "joint_states",
                               self.resolve_topic_name("odom"): "odom"}
            self.create_subscription(String, "robot_description", self._on_description, LATCHED, raw=True)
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
                now = self.get_clock().now().nanoseconds
                self.writer.write(topic, msgtype, now, data)
                source = self.tf_sources.get(topic) if self.tree is not None else None
                if source is not None:
                    _, tf = tf_of_joint_state(self.tree, data) if source == "joint_states" else tf_of_odometry(data)
                    self.writer.write(self.tf_topics["tf"], TF_TYPE, now, tf)
            except bag.BagError as exc:
                self._failed(exc)

    def _on_description(self, data: bytes) -> None:
        try:
            tree = TfTree(cdr.read_string(data))
        except Exception as exc:  # a URDF this tree cannot take: the bags go without TF, the node lives on
            self.get_logger().error(f"robot_description: {exc}; recording without tf")
            return
        if self.tree is None:
            self.get_logger().info(f"robot_description: {len(tree.joints)} joints; tf recorded with its sources")
        self.tree, self.description, self.description_written = tree, data, False
        self._write_description()

    def _write_description(self) -> None:
        """robot_description and tf_static into the open bag, once per bag, latched."""
        if self.writer is None or self.tree is None or self.description_written:
            return
        now = self.get_clock().now()
        try:
            self.writer.write(self.tf_topics["robot_description"], bag.MSGTYPES["robot_description"],
                              now.nanoseconds, self.description, latched=True)
            self.writer.write(self.tf_topics["tf_static"], TF_TYPE, now.nanoseconds,
                              cdr.tf_message(now.nanoseconds * 1e-9, self.tree.static()), latched=True)
            self.description_written = True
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
        self.description_written = False
        self._write_description()
        late = "; no robot_description yet: tf from when it comes" if self.tf_sources and self.tree is None else ""
        self.get_logger().info(f"recording to {writer.path}{late}")
        return True, f"recording to {writer.path}"

    def _drain(self, write: bool) -> None:
        """Take the messages waiting in the subscriptions' queues: into the bag (``write``), as the
        executor would have, or away. One from each topic in turn, until a round finds none: a sim
        publishes every topic each tick, so all topics end on the same tick, give or take one, even
        while it runs on (taken one topic after another, a loaded recorder ended them 4 ticks apart)."""
        taken_any = True
        while taken_any:
            taken_any = False
            for topic, msgtype, sub in self.readers:
                with sub.handle:
                    taken = sub.handle.take_message(sub.msg_type, sub.raw)
                if taken is None:
                    continue
                taken_any = True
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
