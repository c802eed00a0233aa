"""walk_node: the reference walk (our ALMotion.moveTo / move) as a ROS 2 node.

Each ``joint_states`` from the sim is answered with the engine's angles from that state's sim time
to ``lookahead_s`` ahead, as a JointTrajectory (its first point one control tick on) stamped like
the state (lockstep-friendly; see ``nao_cpg.nodes.ahead``). Only the newest state is kept: behind
the sim, the node skips the states it missed and the engine steps on by the sim time they spanned.
While the robot stands idle the node answers with an empty JointTrajectory, which commands nothing.
When ``fallen`` turns true the walk ends at once (like NAOqi's fall manager); goals are refused
until a reset stands the robot up.
"""
from __future__ import annotations

import math
from dataclasses import fields

from geometry_msgs.msg import Pose2D, PoseStamped, Twist
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from nao_cpg.nodes import messages as m
from nao_cpg.nodes.ahead import Ahead
from nao_cpg.nodes.common import (LATCHED, NEWEST, STREAM, ParameterError, StatePublisher, declare, number, run_node,
                                  spin_until_shutdown)
from nao_cpg.geometry import wrap_angle, yaw_of_quaternion
from nao_cpg.stamps import stamp_seconds
from nao_cpg.walk.engine import WalkEngine
from nao_cpg.walk.params import WalkParameters


class WalkNode(Node):
    def __init__(self):
        super().__init__("walk_node")
        control_hz = declare(self, "control_hz", 100, "the sim's control rate (commands per second)")
        feedback = declare(self, "odometry_feedback", True,
                           "re-plan moveTo steps from measured odometry (false: open loop, repeatable)")
        lookahead = declare(self, "lookahead_s", 0.3, "each command plans this far ahead (s): a late "
                            "command does not stall the robot", check=number(0.0, 2.0))
        self.gait = {}
        for f in fields(WalkParameters):
            if f.default is not None:
                self.gait[f.name] = declare(self, f.name, f.default, f"WalkParameters.{f.name} (see nao_cpg.walk."
                                            "params); a change takes effect at the next goal from standing", False)
        if control_hz <= 0:
            raise ParameterError(f"control_hz must be > 0, got {control_hz}")
        try:
            params = WalkParameters(**self.gait)
        except ValueError as exc:
            raise ParameterError(f"walk parameters: {exc}") from None
        self.control_hz, self.odometry_feedback = control_hz, feedback
        self.engine = WalkEngine(params, control_hz=control_hz, odometry_feedback=feedback)
        self.gait_changed = False
        self.add_on_set_parameters_callback(self._check_gait)
        self.add_post_set_parameters_callback(self._set_gait)
        self.ahead = Ahead(lambda: self.engine.step(), 1.0 / control_hz, lookahead, lambda: self.engine.walking)
        self.pub_cmd = self.create_publisher(JointTrajectory, "joint_trajectory", STREAM)
        self.walking = StatePublisher(self, "~/walking")
        self.fallen = False
        self.create_subscription(JointState, "joint_states", self._on_state, NEWEST)
        self.create_subscription(Bool, "fallen", self._on_fallen, LATCHED)
        self.create_subscription(Pose2D, "move_to", self._on_move_to, 10)
        self.create_subscription(Twist, "cmd_vel", self._on_cmd_vel, 10)
        self.create_subscription(PoseStamped, "move_base_simple/goal", self._on_goal_pose, 10)
        self.feedback = feedback
        self.pose: tuple[float, float, float] | None = None  # the torso's (x, y, yaw) in odom, last seen
        self.odom_goal: tuple[float, float, float] | None = None  # an odom goal, until the next odometry
        self.create_subscription(Odometry, "odom", self._on_odom, 10)
        self.create_service(Trigger, "~/stop", self._on_stop)
        self.was_walking = False
        self.goal = None  # a goal received while standing, applied with the next joint_states

    def _check_gait(self, params) -> SetParametersResult:
        """A set of gait parameters is refused, whole, if WalkParameters refuses what it makes."""
        changed = {p.name: p.value for p in params if p.name in self.gait}
        if changed:
            try:
                WalkParameters(**{**self.gait, **changed})
            except (TypeError, ValueError) as exc:
                return SetParametersResult(successful=False, reason=f"walk parameters: {exc}")
        return SetParametersResult(successful=True)

    def _set_gait(self, params) -> None:
        changed = {p.name: p.value for p in params if p.name in self.gait}
        if changed:
            self.gait.update(changed)
            self.gait_changed = True
            self.get_logger().info(f"gait {', '.join(f'{k} {v}' for k, v in changed.items())}: from the next goal")

    def _on_move_to(self, msg: Pose2D) -> None:
        self._goal("move_to", msg.x, msg.y, msg.theta)

    def _on_goal_pose(self, msg: PoseStamped) -> None:
        """A goal pose as naoqi_driver takes it (RViz's goal tool): in odom (placed against the next
        odometry), or relative to the robot in base_link / base_footprint (an empty frame_id counts as
        base_link); walked as moveTo."""
        frame = msg.header.frame_id.lstrip("/")
        p, q = msg.pose.position, msg.pose.orientation
        x, y, yaw = p.x, p.y, yaw_of_quaternion(q.x, q.y, q.z, q.w)
        if frame == "odom":
            self.odom_goal = (x, y, yaw)  # placed against the next odometry (the first may not have come)
        elif frame in ("", "base_link", "base_footprint"):
            self._goal("move_to", x, y, yaw)
        else:
            self.get_logger().warning(f"move_base_simple/goal rejected: frame_id {frame!r} is not odom, base_link "
                                      "or base_footprint")

    def _place_odom_goal(self) -> None:
        """The odom goal waiting, relative to the torso's pose now."""
        (x, y, yaw), (px, py, pyaw) = self.odom_goal, self.pose
        self.odom_goal = None
        dx, dy = x - px, y - py
        self._goal("move_to", math.cos(pyaw) * dx + math.sin(pyaw) * dy, -math.sin(pyaw) * dx + math.cos(pyaw) * dy,
                   wrap_angle(yaw - pyaw))

    def _on_cmd_vel(self, msg: Twist) -> None:
        self._goal("move", msg.linear.x, msg.linear.y, msg.angular.z)

    def _goal(self, command: str, *args: float) -> None:
        """While walking a goal replaces the active one at once; while standing it waits for the
        next joint_states, whose measured posture the walk then starts from (as moveInit does) -- not
        the end of the last walk: the sim may have been reset since."""
        if not all(math.isfinite(v) for v in args):
            self.get_logger().warning(f"{command} rejected: needs finite numbers, got {args}")
        elif self.engine.walking and not self.fallen:
            self._apply(command, args)
        else:
            self.goal = (command, args)

    def _apply(self, command: str, args) -> None:
        try:
            getattr(self.engine, command)(*args)
            self.get_logger().info(f"{'moveTo' if command == 'move_to' else 'move'}"
                                   f"({', '.join(f'{v:.3f}' for v in args)})")
        except ValueError as exc:
            self.get_logger().warning(f"{command} rejected: {exc}")

    def _on_odom(self, msg: Odometry) -> None:
        q = msg.pose.pose.orientation
        self.pose = (msg.pose.pose.position.x, msg.pose.pose.position.y, yaw_of_quaternion(q.x, q.y, q.z, q.w))
        if self.odom_goal is not None:
            self._place_odom_goal()
        if self.feedback:
            self.engine.observe_torso(*self.pose, self.ahead.controller_time(stamp_seconds(msg.header.stamp)))

    def _on_fallen(self, msg: Bool) -> None:
        was, self.fallen = self.fallen, msg.data
        if self.fallen and not was and self.engine.walking:
            self.get_logger().warning("the robot has fallen: walk stopped (a new goal after reset_simulation)")
        if self.fallen and self.engine.walking:
            self.engine.reset(dict(zip(self.engine.names, self.engine.angles.tolist())))
            self.was_walking = False
            self.walking.set(False)

    def _on_stop(self, request, response):
        self.goal = None
        self.engine.stop()
        response.success, response.message = True, "stopping: feet together, then stand"
        return response

    def _on_state(self, msg: JointState) -> None:
        t = stamp_seconds(msg.header.stamp)
        cmd = JointTrajectory()
        cmd.header.stamp = msg.header.stamp
        if self.goal is not None and self.fallen:  # decided now: a reset's word may arrive just after the goal
            self.get_logger().warning(f"{self.goal[0]} rejected: the robot has fallen; reset_simulation first")
            self.goal = None
        if self.goal is not None:
            if self.gait_changed:  # standing: the engine is built anew for the changed gait
                self.engine = WalkEngine(WalkParameters(**self.gait), control_hz=self.control_hz,
                                         odometry_feedback=self.odometry_feedback)
                self.gait_changed = False
            known = set(self.engine.names)
            self.engine.reset({n: q for n, q in zip(msg.name, msg.position) if n in known})
            self.ahead.reset(t)
            self._apply(*self.goal)
            self.goal = None
        walking = self.engine.walking
        if walking or self.was_walking:  # one more answer after the walk ends: its final posture
            times, angles, walking = self.ahead.answer(t)
            cmd.joint_names = list(self.engine.names)
            cmd.points = [JointTrajectoryPoint(positions=q.tolist(), time_from_start=m.duration(dt))
                          for dt, q in zip(times, angles)]
        self.pub_cmd.publish(cmd)
        self.walking.set(walking)
        self.was_walking = walking


def main(args=None) -> int:
    return run_node(WalkNode, spin_until_shutdown, args)


if __name__ == "__main__":
    raise SystemExit(main())
