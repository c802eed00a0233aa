"""Conversions between ROS messages and the arrays of the pure modules (shared by the nodes)."""
from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PointStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from nav_msgs.msg import Odometry
from std_msgs.msg import Float32MultiArray, MultiArrayDimension
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

FSR_NAMES = ("LFsrFL", "LFsrFR", "LFsrRL", "LFsrRR", "RFsrFL", "RFsrFR", "RFsrRL", "RFsrRR")


def stamp(t: float) -> Time:
    ns = int(round(t * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def seconds(t: Time) -> float:
    return t.sec + t.nanosec * 1e-9


def duration_s(d) -> float:
    return d.sec + d.nanosec * 1e-9


def joint_state(t: float, names, position, velocity, effort) -> JointState:
    msg = JointState()
    msg.header.stamp = stamp(t)
    msg.name = list(names)
    msg.position = np.asarray(position, float).tolist()
    msg.velocity = np.asarray(velocity, float).tolist()
    msg.effort = np.asarray(effort, float).tolist()
    return msg


def set_angles_msg(t: float, names, positions) -> JointTrajectory:
    """One point with time_from_start 0: setAngles semantics on the sim."""
    msg = JointTrajectory()
    msg.header.stamp = stamp(t)
    msg.joint_names = list(names)
    msg.points = [JointTrajectoryPoint(positions=np.asarray(positions, float).tolist())]
    return msg


class TrajectoryError(ValueError):
    pass


def parse_trajectory(msg: JointTrajectory):
    """(names, times_from_start (P,), positions (P, J)) of a JointTrajectory; TrajectoryError says why
    the message is unusable."""
    names = list(msg.joint_names)
    if not names:
        raise TrajectoryError("no joint_names")
    if not msg.points:
        raise TrajectoryError("no points")
    for k, pt in enumerate(msg.points):
        if len(pt.positions) != len(names):
            raise TrajectoryError(f"point {k} has {len(pt.positions)} positions for {len(names)} joint_names")
    times = np.array([duration_s(pt.time_from_start) for pt in msg.points])
    positions = np.array([list(pt.positions) for pt in msg.points], float)
    if not np.all(np.isfinite(positions)):
        raise TrajectoryError("positions contain NaN or inf")
    return names, times, positions


def odometry(t: float, torso, rotation: np.ndarray) -> Odometry:
    """Torso pose in ``odom`` and its twist in ``base_link`` (REP 105: twist in the child frame)."""
    msg = Odometry()
    msg.header.stamp = stamp(t)
    msg.header.frame_id = "odom"
    msg.child_frame_id = "base_link"
    pp, o = msg.pose.pose.position, msg.pose.pose.orientation
    pp.x, pp.y, pp.z = (float(v) for v in torso.position)
    o.x, o.y, o.z, o.w = (float(v) for v in torso.orientation)
    lin = rotation.T @ torso.linear_velocity
    ang = rotation.T @ torso.angular_velocity
    tw = msg.twist.twist
    tw.linear.x, tw.linear.y, tw.linear.z = (float(v) for v in lin)
    tw.angular.x, tw.angular.y, tw.angular.z = (float(v) for v in ang)
    return msg


def imu(t: float, reading) -> Imu:
    msg = Imu()
    msg.header.stamp = stamp(t)
    msg.header.frame_id = "ImuTorsoAccelerometer_frame"
    o = msg.orientation
    o.x, o.y, o.z, o.w = (float(v) for v in reading.orientation)
    g, a = msg.angular_velocity, msg.linear_acceleration
    g.x, g.y, g.z = (float(v) for v in reading.angular_velocity)
    a.x, a.y, a.z = (float(v) for v in reading.linear_acceleration)
    return msg


def fsr(values) -> Float32MultiArray:
    msg = Float32MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=",".join(FSR_NAMES), size=len(FSR_NAMES), stride=len(FSR_NAMES))]
    msg.data = np.asarray(values, np.float32).tolist()
    return msg


def point(t: float, xyz, frame: str = "odom") -> PointStamped:
    msg = PointStamped()
    msg.header.stamp = stamp(t)
    msg.header.frame_id = frame
    msg.point.x, msg.point.y, msg.point.z = (float(v) for v in xyz)
    return msg


def clock(t: float) -> Clock:
    return Clock(clock=stamp(t))
