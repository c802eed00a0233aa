"""replay_node: plays a recorded bag into ``joint_trajectory`` on sim time (see docs/contract.md, "replay_node").

Every ``clock`` tick of the sim while playing, it sends what ``nao_cpg.bag.Replay`` schedules for that
tick -- the recorded angles as a one-point trajectory (``source: joint_states``) or the recorded
commands at their recorded offsets (``source: joint_trajectory``) -- each stamped with the sim time
of the tick it answers (so a lockstep sim steps on as soon as it arrives); while it does not play, an
empty JointTrajectory (which commands nothing) answers each tick. ``~/playing`` says whether it plays
(latched). ``bag`` and ``source`` are read again by every ``~/start``.
"""
from __future__ import annotations

from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from nao_cpg import bag
from nao_cpg.nodes import messages as m
from nao_cpg.nodes.common import STREAM, ParameterError, StatePublisher, declare, run_node, spin_until_shutdown
from nao_cpg.stamps import stamp_seconds


class ReplayNode(Node):
    def __init__(self):
        super().__init__("replay_node")
        declare(self, "bag", "", "the rosbag2 folder to play ('' = none yet: set it, then call ~/start)", False)
        declare(self, "source", "joint_states", "joint_states (the measured angles) or joint_trajectory "
                                                "(the recorded commands)", False)
        declare(self, "loop", False, "start over at the end of the recording", False)
        autostart = declare(self, "autostart", False, "start playing at once (needs bag)")
        source = self.get_parameter("source").value
        if source not in bag.SOURCES:
            raise ParameterError(f"source must be one of {', '.join(bag.SOURCES)}, got {source!r}")
        self.replay: bag.Replay | None = None
        self.loaded = None  # (bag, source, loop) of self.replay
        if self.get_parameter("bag").value:
            try:
                self.load()
            except bag.BagError as exc:
                raise ParameterError(f"bag: {exc}") from None
        self.pub = self.create_publisher(JointTrajectory, "joint_trajectory", STREAM)
        self.state = StatePublisher(self, "~/playing")
        self.create_subscription(Clock, "clock", self._on_clock, 10)
        self.create_service(Trigger, "~/start", self._on_start)
        self.create_service(Trigger, "~/stop", self._on_stop)
        if autostart:
            ok, message = self.start()
            if not ok:
                raise ParameterError(f"autostart: {message}")

    def load(self) -> bag.Replay:
        want = tuple(self.get_parameter(n).value for n in ("bag", "source", "loop"))
        if self.replay is None or self.loaded != want:
            self.replay, self.loaded = bag.Replay(want[0], source=want[1], loop=want[2]), want
            r = self.replay
            self.get_logger().info(f"{want[0]}: {r.duration_s:.2f} s of {want[1]} ({len(r.commands)} commands), "
                                   f"tick {r.tick_s * 1000:.1f} ms")
        return self.replay

    @property
    def playing(self) -> bool:
        return self.state.value

    def set_playing(self, playing: bool) -> None:
        self.state.set(playing)

    def start(self) -> tuple[bool, str]:
        if not self.get_parameter("bag").value:
            return False, "no bag to play: set the bag parameter first"
        try:
            replay = self.load()
        except bag.BagError as exc:
            self.get_logger().error(str(exc))
            return False, str(exc)
        replay.start()
        self.set_playing(True)
        return True, f"playing {replay.bag} ({replay.source}, {replay.duration_s:.2f} s) from the next clock tick"

    def _on_clock(self, msg: Clock) -> None:
        t = stamp_seconds(msg.clock)
        if not self.playing:  # an empty trajectory answers the tick: a lockstep sim steps on at once
            idle = JointTrajectory()
            idle.header.stamp = msg.clock
            self.pub.publish(idle)
            return
        step = self.replay.step(t)
        for cmd in step.commands:
            self.pub.publish(m.trajectory_msg(t, cmd.names, cmd.points, cmd.frame_id))
        if step.finished:
            self.set_playing(False)
            self.get_logger().info(f"replay of {self.replay.bag} finished at t={t:.3f} s")

    def _on_start(self, request, response):
        response.success, response.message = self.start()
        return response

    def _on_stop(self, request, response):
        was = self.playing
        self.set_playing(False)
        response.success, response.message = True, "stopped" if was else "was not playing"
        return response


def main(args=None) -> int:
    return run_node(ReplayNode, spin_until_shutdown, args)


if __name__ == "__main__":
    raise SystemExit(main())
