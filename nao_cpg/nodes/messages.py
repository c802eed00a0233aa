"""Conversions between ROS messages and the arrays of the pure modules (shared by the nodes)."""
from __future__ import annotations

import re

import numpy as np
from builtin_interfaces.msg import Duration, Time
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from nao_cpg.stamps import seconds, to_sec_nanosec


def stamp(t: float) -> Time:
    sec, nanosec = to_sec_nanosec(t)
    return Time(sec=sec, nanosec=nanosec)


def set_angles_msg(t: float, names, positions) -> JointTrajectory:
    """One point with time_from_start 0: setAngles semantics on the sim."""
    msg = JointTrajectory()
    msg.header.stamp = stamp(t)
    msg.joint_names = list(names)
    msg.points = [JointTrajectoryPoint(positions=np.asarray(positions, float).tolist())]
    return msg


class TrajectoryError(ValueError):
    pass


def brief(text: str, limit: int = 300) -> str:
    """``text`` cut to ``limit`` characters (a log line about a bad message stays one short line)."""
    text = " ".join(text.split())
    return text if len(text) <= limit else text[:limit - 20] + f"... ({len(text)} chars)"


def parse_trajectory(names: list[str], points: list[tuple]):
    """(names, times_from_start (P,), positions (P, J)) of a JointTrajectory's ``names`` and ``points``
    as ``cdr.read_joint_trajectory`` reads them; TrajectoryError says why the message is unusable.
    Velocities, accelerations and efforts are not used, but where a point gives them they must be one
    per joint name, as positions."""
    if not names:
        raise TrajectoryError("no joint_names")
    if not points:
        raise TrajectoryError("no points")
    for k, point in enumerate(points):
        if len(point[0]) != len(names):
            raise TrajectoryError(f"point {k} has {len(point[0])} positions for {len(names)} joint_names")
        for field, values in zip(("velocities", "accelerations", "effort"), point[1:4]):
            if len(values) and len(values) != len(names):
                raise TrajectoryError(f"point {k} has {len(values)} {field} for {len(names)} joint_names")
    times = np.array([seconds(*point[4]) for point in points])
    positions = np.array([point[0] for point in points], float)
    bad = np.argwhere(~np.isfinite(positions))
    if bad.size:
        k, j = bad[0]
        raise TrajectoryError(f"positions contain NaN or inf ({names[j]} = {positions[k, j]} in point {k})")
    return names, times, positions


#: the frames a push on sim_node's ``push`` may be given in: the world, or the robot's heading
#: (x forward, y to its left, z up, turned with the torso's yaw when the push begins)
PUSH_FRAMES = ("odom", "base_footprint")


def push_force(msg, yaw: float) -> np.ndarray:
    """The world-frame force (N, (3,)) of a geometry_msgs/WrenchStamped ``msg`` on ``push``, the torso
    at heading ``yaw`` (rad); ValueError saying what is wrong with it."""
    f, tq = msg.wrench.force, msg.wrench.torque
    force = np.array([f.x, f.y, f.z], dtype=float)
    frame = msg.header.frame_id or "base_footprint"
    if not np.isfinite(force).all():
        raise ValueError(f"the force must be finite, got {force.tolist()}")
    if (tq.x, tq.y, tq.z) != (0.0, 0.0, 0.0):
        raise ValueError("the torque must be 0: a push acts at the torso's centre of mass")
    if frame not in PUSH_FRAMES:
        raise ValueError(f"frame_id {frame!r}: use odom (the world) or base_footprint (the robot's heading)")
    if frame == "base_footprint":
        c, s = np.cos(yaw), np.sin(yaw)
        force = np.array([c * force[0] - s * force[1], s * force[0] + c * force[1], force[2]])
    return force


def pause_message(paused: bool, t: float, fallen: bool) -> str:
    """pause_physics / unpause_physics's answer: the sim time of the last state published (the one
    the physics stopped after) and whether the robot had fallen in it; ``paused_after`` reads it."""
    if not paused:
        return "physics running"
    return f"physics paused after the state of t={t:.9f} s (fallen: {str(bool(fallen)).lower()})"


_PAUSED = re.compile(r"paused after the state of t=([0-9.eE+-]+) s \(fallen: (true|false)\)")


def paused_after(message: str) -> tuple[float, bool]:
    """(t, fallen) of a ``pause_message``; ValueError for any other text."""
    found = _PAUSED.search(message)
    if not found:
        raise ValueError(f"not an answer of pause_physics: {message!r}")
    return float(found.group(1)), found.group(2) == "true"


def reset_message(posture: str, t: float) -> str:
    """reset_simulation's answer: the posture and the sim (ROS) time the reset happened at: the
    states published after it are stamped later; ``reset_at`` reads it."""
    return f"robot reset to {posture} at the origin at t={t:.9f} s"


_RESET = re.compile(r"reset to \S+ at the origin at t=([0-9.eE+-]+) s")


def reset_at(message: str) -> float:
    """The time of a ``reset_message``; ValueError for any other text."""
    found = _RESET.search(message)
    if not found:
        raise ValueError(f"not an answer of reset_simulation: {message!r}")
    return float(found.group(1))


def message_class(msgtype: str):
    """The rclpy message class of ``pkg/msg/Type`` (``sensor_msgs/msg/JointState``)."""
    import importlib
    try:
        pkg, kind, name = msgtype.split("/")
        return getattr(importlib.import_module(f"{pkg}.{kind}"), name)
    except (ValueError, ImportError, AttributeError):
        raise ValueError(f"message type {msgtype!r} is not installed") from None


def duration(t: float) -> Duration:
    sec, nanosec = to_sec_nanosec(t)
    return Duration(sec=sec, nanosec=nanosec)


def trajectory_msg(t: float, names, points, frame_id: str = "") -> JointTrajectory:
    """A JointTrajectory stamped ``t``; ``points``: [(time_from_start_s, positions, velocities,
    accelerations, effort), ...] (empty sequences stay empty)."""
    msg = JointTrajectory()
    msg.header.stamp = stamp(t)
    msg.header.frame_id = frame_id
    msg.joint_names = list(names)
    floats = lambda x: np.asarray(x, float).tolist()  # noqa: E731
    msg.points = [JointTrajectoryPoint(positions=floats(p), velocities=floats(v), accelerations=floats(a),
                                       effort=floats(e), time_from_start=duration(tfs))
                  for tfs, p, v, a, e in points]
    return msg


def parameter(name: str, value) -> Parameter:
    v = ParameterValue()
    if isinstance(value, bool):
        v.type, v.bool_value = ParameterType.PARAMETER_BOOL, value
    elif isinstance(value, int):
        v.type, v.integer_value = ParameterType.PARAMETER_INTEGER, value
    elif isinstance(value, float):
        v.type, v.double_value = ParameterType.PARAMETER_DOUBLE, value
    elif isinstance(value, str):
        v.type, v.string_value = ParameterType.PARAMETER_STRING, value
    elif isinstance(value, (list, tuple)) and all(isinstance(x, str) for x in value):
        v.type, v.string_array_value = ParameterType.PARAMETER_STRING_ARRAY, list(value)
    else:
        raise TypeError(f"parameter {name}: unsupported value {value!r}")
    return Parameter(name=name, value=v)
