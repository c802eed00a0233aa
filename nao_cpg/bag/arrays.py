"""Recorded topics as numpy arrays: ``joint_states()``, ``odometry()``, ``imu()``, ``points()`` (cop,
com), ``fsr()``, ``commands()`` (joint_trajectory) and ``read_topic()`` (any topic, fields flattened
to arrays). Times: ``t`` is the message's header stamp in seconds (the sim time it was measured at),
``t_recv`` the bag's timestamp (when the recorder received it) in seconds. Pure Python, no rclpy."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from nao_cpg.stamps import stamp_seconds

from .reader import read_messages
from .store import BagError


@dataclass
class JointStates:
    """Recorded joint_states: ``t`` (T,) header stamps [s], ``names`` (J,), ``position``,
    ``velocity``, ``effort`` (T, J) (NaN where a message lacked the field), ``t_recv`` (T,) [s]."""
    t: np.ndarray
    names: tuple[str, ...]
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray
    t_recv: np.ndarray

    def joint(self, name: str) -> np.ndarray:
        return self.position[:, self.names.index(name)]

    def select(self, names) -> np.ndarray:
        """Positions (T, len(names)) of the named joints."""
        missing = [n for n in names if n not in self.names]
        if missing:
            raise BagError(f"joint_states has no joint(s) {missing}")
        return self.position[:, [self.names.index(n) for n in names]]


def joint_states(path: str | Path, topic: str = "joint_states") -> JointStates:
    t_recv, msgs = read_messages(path, topic, "sensor_msgs/msg/JointState")
    names = tuple(msgs[0].name)
    J = len(names)

    def column(field_name):
        out = np.full((len(msgs), J), np.nan)
        for k, m in enumerate(msgs):
            v = getattr(m, field_name)
            if len(v) == J:
                out[k] = v
        return out
    if any(tuple(m.name) != names for m in msgs):
        raise BagError(f"bag {path}: the joint names of {topic} change during the recording")
    t = np.array([stamp_seconds(m.header.stamp) for m in msgs])
    return JointStates(t, names, column("position"), column("velocity"), column("effort"), t_recv)


@dataclass
class Odometry:
    """Recorded odom: ``t`` (T,) [s], ``xyz`` (T, 3) [m], ``quaternion`` (T, 4) x y z w,
    ``linear`` and ``angular`` (T, 3) twist (in the child frame), ``t_recv`` (T,)."""
    t: np.ndarray
    xyz: np.ndarray
    quaternion: np.ndarray
    linear: np.ndarray
    angular: np.ndarray
    t_recv: np.ndarray


def _xyz(v) -> list[float]:
    return [v.x, v.y, v.z]


def odometry(path: str | Path, topic: str = "odom") -> Odometry:
    t_recv, msgs = read_messages(path, topic, "nav_msgs/msg/Odometry")
    return Odometry(np.array([stamp_seconds(m.header.stamp) for m in msgs]),
                    np.array([_xyz(m.pose.pose.position) for m in msgs]),
                    np.array([_xyz(m.pose.pose.orientation) + [m.pose.pose.orientation.w] for m in msgs]),
                    np.array([_xyz(m.twist.twist.linear) for m in msgs]),
                    np.array([_xyz(m.twist.twist.angular) for m in msgs]), t_recv)


@dataclass
class ImuData:
    t: np.ndarray
    orientation: np.ndarray  # (T, 4) x y z w
    angular_velocity: np.ndarray  # (T, 3) rad/s
    linear_acceleration: np.ndarray  # (T, 3) m/s^2
    t_recv: np.ndarray


def imu(path: str | Path, topic: str = "imu") -> ImuData:
    t_recv, msgs = read_messages(path, topic, "sensor_msgs/msg/Imu")
    return ImuData(np.array([stamp_seconds(m.header.stamp) for m in msgs]),
                   np.array([_xyz(m.orientation) + [m.orientation.w] for m in msgs]),
                   np.array([_xyz(m.angular_velocity) for m in msgs]),
                   np.array([_xyz(m.linear_acceleration) for m in msgs]), t_recv)


def points(path: str | Path, topic: str) -> tuple[np.ndarray, np.ndarray]:
    """(t (T,) [s], xyz (T, 3)) of a PointStamped topic (cop, com)."""
    _, msgs = read_messages(path, topic, "geometry_msgs/msg/PointStamped")
    return np.array([stamp_seconds(m.header.stamp) for m in msgs]), np.array([_xyz(m.point) for m in msgs])


def fsr(path: str | Path, topic: str = "fsr") -> tuple[np.ndarray, np.ndarray, list[str]]:
    """(t_recv (T,) [s], forces (T, 8) [N], labels) -- the FSR message has no header: its time is
    when the recorder received it."""
    t_recv, msgs = read_messages(path, topic, "std_msgs/msg/Float32MultiArray")
    dims = msgs[0].layout.dim
    labels = dims[0].label.split(",") if dims and dims[0].label else []
    return t_recv, np.array([np.asarray(m.data, float) for m in msgs]), labels


@dataclass
class Command:
    """One recorded JointTrajectory: ``t`` the sim time it was given at (its header stamp when that
    is a sim time of the recording, else its receive time mapped to sim time through the
    joint_states received around it), ``names``, ``points`` [(time_from_start_s, positions,
    velocities, accelerations, effort)], ``stamp`` its header stamp [s], ``t_recv`` [s], ``frame_id``."""
    t: float
    names: tuple[str, ...]
    points: list[tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray]]
    stamp: float
    t_recv: float
    frame_id: str = ""


def sim_time_of(t_recv: np.ndarray, states: JointStates | None) -> np.ndarray:
    """Map receive times [s] to sim time through the (receive time, stamp) pairs of joint_states."""
    t_recv = np.asarray(t_recv, float)
    if states is None or len(states.t) < 2:
        return t_recv
    order = np.argsort(states.t_recv, kind="stable")
    return np.interp(t_recv, states.t_recv[order], states.t[order])


def commands(path: str | Path, topic: str = "joint_trajectory", states: JointStates | None = None,
             required: bool = True) -> list[Command]:
    """The recorded JointTrajectory commands, in order of arrival, each with its sim time."""
    t_recv, msgs = read_messages(path, topic, "trajectory_msgs/msg/JointTrajectory", required=required)
    if states is None:
        try:
            states = joint_states(path)
        except BagError:
            states = None
    mapped = sim_time_of(t_recv, states)
    lo, hi = (states.t[0] - 1.0, states.t[-1] + 1.0) if states is not None else (np.inf, -np.inf)
    out = []
    for k, m in enumerate(msgs):
        stamp = stamp_seconds(m.header.stamp)
        t = stamp if lo <= stamp <= hi and stamp > 0 else float(mapped[k])
        pts = [(stamp_seconds(p.time_from_start), np.asarray(p.positions, float), np.asarray(p.velocities, float),
                np.asarray(p.accelerations, float), np.asarray(p.effort, float)) for p in m.points]
        out.append(Command(t, tuple(m.joint_names), pts, stamp, float(t_recv[k]), m.header.frame_id))
    return out


def _flatten(msg, prefix: str, out: dict) -> None:
    for name in msg.__dataclass_fields__:
        if name == "__msgtype__":
            continue
        v = getattr(msg, name)
        key = f"{prefix}{name}"
        if hasattr(v, "__dataclass_fields__"):
            if getattr(v, "__msgtype__", "") == "builtin_interfaces/msg/Time":
                out[key] = stamp_seconds(v)
            else:
                _flatten(v, key + ".", out)
        else:
            out[key] = v


@dataclass
class TopicData:
    """Any topic: ``t`` (header stamps where the type has a header, else receive times) [s],
    ``t_recv``, and ``fields``: every field by dotted name (``linear_acceleration.z``), as an array
    (T,) or (T, N) where each message holds a number or an equally long numeric sequence, else a list."""
    topic: str
    msgtype: str
    t: np.ndarray
    t_recv: np.ndarray
    fields: dict


def read_topic(path: str | Path, topic: str) -> TopicData:
    t_recv, msgs = read_messages(path, topic)
    rows = []
    for m in msgs:
        flat: dict = {}
        _flatten(m, "", flat)
        rows.append(flat)
    fields = {}
    for key in rows[0]:
        values = [r[key] for r in rows]
        try:
            arr = np.array(values)
            fields[key] = arr if arr.dtype.kind in "biuf" else values
        except ValueError:
            fields[key] = values
    t = np.asarray(fields.get("header.stamp", t_recv), float)
    return TopicData(topic, msgs[0].__msgtype__, t, t_recv, fields)
