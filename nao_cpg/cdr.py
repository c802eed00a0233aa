"""ROS 2 messages as CDR bytes, packed and read by hand: the one encoder of the graph's messages
(the nodes publish its bytes, ``Publisher.publish`` takes bytes; tests and bags write them) and the
readers of the few the nodes take raw (``create_subscription(..., raw=True)`` hands over bytes).

Building rclpy message objects and converting them costs the sim node more per tick than its
physics does; packing the same fields with ``struct`` costs a few microseconds. The same holds for
taking them: converting a JointState to its Python object costs cpg_node more per tick than its
CPG does. The layouts are the standard ROS 2 ones (XCDR1 little endian: a 4-byte encapsulation
header, every primitive aligned to its size from the start of the payload, strings as length +
bytes + NUL, sequences as count + elements, the end padded to 4 bytes); test/test_cdr.py checks
each against rosbags' deserialiser and serialiser. Pure Python (struct + numpy), no rclpy.
"""
from __future__ import annotations

import struct
from functools import lru_cache

import numpy as np

from nao_cpg.stamps import seconds, to_sec_nanosec

_HEADER = b"\x00\x01\x00\x00"  # CDR_LE
_ZEROS9 = (0.0,) * 9
_ZEROS36 = (0.0,) * 36


class CdrWriter:
    def __init__(self):
        self.buf = bytearray(_HEADER)

    def align(self, n: int) -> None:
        pad = -(len(self.buf) - 4) % n
        if pad:
            self.buf += b"\x00" * pad

    def u32(self, v: int) -> None:
        self.align(4)
        self.buf += struct.pack("<I", v)

    def time(self, t: float) -> None:
        """A builtin_interfaces Time (or Duration) of ``t`` seconds, rounded to the nanosecond."""
        self.align(4)
        self.buf += struct.pack("<iI", *to_sec_nanosec(t))

    def string(self, s: str) -> None:
        b = s.encode() + b"\x00"
        self.u32(len(b))
        self.buf += b

    def header(self, t: float, frame_id: str) -> None:
        self.time(t)
        self.string(frame_id)

    def f64(self, values) -> None:
        self.align(8)
        self.buf += struct.pack(f"<{len(values)}d", *values)

    def f64_seq(self, values: np.ndarray) -> None:
        self.u32(len(values))
        if len(values):
            self.align(8)
            self.buf += np.asarray(values, "<f8").tobytes()

    def f32_seq(self, values) -> None:
        self.u32(len(values))
        self.buf += np.asarray(values, "<f4").tobytes()

    def bytes(self) -> bytes:
        self.align(4)
        return bytes(self.buf)


@lru_cache(maxsize=8)
def _frame_and_names(names: tuple[str, ...]) -> bytes:
    """The bytes after the stamp of a JointState: empty frame_id and the joint names (constant)."""
    w = CdrWriter()
    w.time(0.0)
    w.string("")
    w.u32(len(names))
    for n in names:
        w.string(n)
    return bytes(w.buf[len(_HEADER) + 8:])


def joint_state(t: float, names, position, velocity=(), effort=()) -> bytes:
    """sensor_msgs/JointState stamped ``t`` [s], empty frame_id; ``velocity``, ``effort`` may be empty."""
    w = CdrWriter()
    w.time(t)
    w.buf += _frame_and_names(tuple(names))
    for values in (position, velocity, effort):
        w.f64_seq(values)
    return w.bytes()


def odometry(t: float, position, orientation, linear=(0.0, 0.0, 0.0), angular=(0.0, 0.0, 0.0),
             frame: str = "odom", child: str = "base_link") -> bytes:
    """nav_msgs/Odometry: pose (``position``, ``orientation`` x y z w) in ``frame``, twist
    (``linear``, ``angular``) in ``child``; zero covariance."""
    w = CdrWriter()
    w.header(t, frame)
    w.string(child)
    w.f64((*position, *orientation))
    w.f64(_ZEROS36)
    w.f64((*linear, *angular))
    w.f64(_ZEROS36)
    return w.bytes()


def imu(t: float, orientation, angular_velocity, linear_acceleration, frame: str) -> bytes:
    """sensor_msgs/Imu (orientation x y z w, rad/s, m/s^2); zero covariances."""
    w = CdrWriter()
    w.header(t, frame)
    w.f64(tuple(orientation) + _ZEROS9 + tuple(angular_velocity) + _ZEROS9 + tuple(linear_acceleration) + _ZEROS9)
    return w.bytes()


def float32_multi_array(values, label: str = "") -> bytes:
    """std_msgs/Float32MultiArray with one dimension named ``label``."""
    w = CdrWriter()
    w.u32(1)
    w.string(label)
    w.u32(len(values))
    w.u32(len(values))
    w.u32(0)  # data_offset
    w.f32_seq(values)
    return w.bytes()


def point_stamped(t: float, xyz, frame: str = "odom") -> bytes:
    """geometry_msgs/PointStamped."""
    w = CdrWriter()
    w.header(t, frame)
    w.f64(tuple(float(v) for v in xyz))
    return w.bytes()


def joint_trajectory(sec: int, nanosec: int, names, times_s=(), positions=()) -> bytes:
    """trajectory_msgs/JointTrajectory stamped (sec, nanosec), empty frame_id, with one point per
    ``times_s`` (its time_from_start, s) and row of ``positions`` (only positions); no names and no
    point when ``names`` is empty."""
    w = CdrWriter()
    w.buf += struct.pack("<iI", sec, nanosec)
    w.string("")
    w.u32(len(names))
    for n in names:
        w.string(n)
    if not len(names):
        w.u32(0)
        return w.bytes()
    w.u32(len(times_s))
    if len(times_s):
        times, q = np.asarray(times_s, float), np.asarray(positions, float).reshape(len(times_s), -1)
        w.f64_seq(q[0])  # the first point: its positions may need padding to 8 bytes
        w.buf += struct.pack("<3IiI", 0, 0, 0, *to_sec_nanosec(float(times[0])))  # (no velocities, ...)
        w.buf += _points(times[1:], q[1:])  # after a point the offset is 4 mod 8: the rest need none
    return w.bytes()


def _points(times: np.ndarray, q: np.ndarray) -> bytes:
    """JointTrajectoryPoints with positions only, packed at an offset of 4 mod 8 (one numpy block: a
    point at a time cost cpg_node a tenth of its time)."""
    block = np.zeros(len(times), np.dtype([("n", "<u4"), ("q", "<f8", (q.shape[1],)), ("unused", "<u4", (3,)),
                                           ("sec", "<i4"), ("nanosec", "<u4")]))
    block["n"], block["q"] = q.shape[1], q
    block["sec"], block["nanosec"] = np.divmod(np.rint(times * 1e9).astype(np.int64), 1_000_000_000)
    return block.tobytes()


class CdrReader:
    """Reads the CDR layout ``CdrWriter`` writes (XCDR1 little endian)."""

    def __init__(self, data: bytes):
        if data[:4] != _HEADER:
            raise ValueError(f"not little-endian CDR (encapsulation {bytes(data[:4]).hex()})")
        self.data, self.pos = memoryview(data), 4

    def align(self, n: int) -> None:
        self.pos += -(self.pos - 4) % n

    def unpack(self, fmt: str, size: int, align: int) -> tuple:
        self.align(align)
        v = struct.unpack_from(fmt, self.data, self.pos)
        self.pos += size
        return v

    def u32(self) -> int:
        return self.unpack("<I", 4, 4)[0]

    def stamp(self) -> tuple[int, int]:
        return self.unpack("<iI", 8, 4)

    def string(self) -> str:
        n = self.u32()
        s = bytes(self.data[self.pos:self.pos + n - 1]).decode()
        self.pos += n
        return s

    def strings(self) -> list[str]:
        return [self.string() for _ in range(self.u32())]

    def f64(self, n: int) -> tuple:
        return self.unpack(f"<{n}d", 8 * n, 8)

    def f64_seq(self) -> np.ndarray:
        n = self.u32()
        if not n:
            return np.empty(0)
        self.align(8)
        v = np.frombuffer(self.data, "<f8", n, self.pos)
        self.pos += 8 * n
        return v


def read_joint_state(data: bytes) -> tuple[tuple[int, int], list[str], np.ndarray]:
    """sensor_msgs/JointState bytes: ((sec, nanosec), names, positions)."""
    r = CdrReader(data)
    stamp = r.stamp()
    r.string()
    return stamp, r.strings(), r.f64_seq()


def read_joint_trajectory(data: bytes) -> tuple[tuple[int, int], list[str], list[tuple]]:
    """trajectory_msgs/JointTrajectory bytes: ((sec, nanosec), joint names, points), each point
    (positions (n,), velocities (n,), accelerations (n,), effort (n,), (sec, nanosec) from start)."""
    r = CdrReader(data)
    stamp = r.stamp()
    r.string()
    names = r.strings()
    points = [(r.f64_seq(), r.f64_seq(), r.f64_seq(), r.f64_seq(), r.stamp()) for _ in range(r.u32())]
    return stamp, names, points


def read_trajectory_head(data: bytes) -> tuple[float, int]:
    """trajectory_msgs/JointTrajectory bytes: (stamp in s, how many joints it names); the points unread."""
    r = CdrReader(data)
    sec, nanosec = r.stamp()
    r.string()
    return seconds(sec, nanosec), r.u32()


def read_odometry(data: bytes) -> tuple[float, tuple]:
    """nav_msgs/Odometry bytes: (stamp in s, (x, y, z, qx, qy, qz, qw) of the pose)."""
    r = CdrReader(data)
    sec, nanosec = r.stamp()
    r.string()
    r.string()
    return seconds(sec, nanosec), r.f64(7)


def read_imu(data: bytes) -> tuple[tuple[int, int], tuple, tuple]:
    """sensor_msgs/Imu bytes: ((sec, nanosec), orientation (x, y, z, w), angular velocity (rad/s))."""
    r = CdrReader(data)
    stamp = r.stamp()
    r.string()
    values = r.f64(4 + 9 + 3)
    return stamp, values[:4], values[13:16]


def read_float32_multi_array(data: bytes) -> np.ndarray:
    """std_msgs/Float32MultiArray bytes: the data (the layout skipped)."""
    r = CdrReader(data)
    for _ in range(r.u32()):  # dimensions: label, size, stride
        r.string()
        r.unpack("<II", 8, 4)
    r.u32()  # data_offset
    n = r.u32()
    values = np.frombuffer(r.data, "<f4", n, r.pos)
    return values.astype(float)


def read_string(data: bytes) -> str:
    """std_msgs/String bytes: the text."""
    return CdrReader(data).string()


def read_float32(data: bytes) -> float:
    """std_msgs/Float32 bytes: the value."""
    return CdrReader(data).unpack("<f", 4, 4)[0]


def float32(value: float) -> bytes:
    """std_msgs/Float32."""
    return _HEADER + struct.pack("<f", value)


def tf_message(t: float, transforms) -> bytes:
    """tf2_msgs/TFMessage: every transform (parent, child, (x, y, z), (qx, qy, qz, qw)) stamped ``t``."""
    w = CdrWriter()
    w.u32(len(transforms))
    for parent, child, xyz, q in transforms:
        w.header(t, parent)
        w.string(child)
        w.f64((*xyz, *q))
    return w.bytes()


def string(text: str) -> bytes:
    """std_msgs/String (unpadded, as rosbags and rclpy serialise it)."""
    w = CdrWriter()
    w.string(text)
    return bytes(w.buf)


def clock(t: float) -> bytes:
    """rosgraph_msgs/Clock."""
    w = CdrWriter()
    w.time(t)
    return w.bytes()
