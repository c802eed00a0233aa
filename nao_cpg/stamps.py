"""Seconds <-> ROS time stamps (sec, nanosec), the one conversion every node, bag and stage uses."""
from __future__ import annotations


def to_sec_nanosec(t: float) -> tuple[int, int]:
    """``t`` seconds as (sec, nanosec), rounded to the nanosecond."""
    return divmod(int(round(t * 1e9)), 1_000_000_000)


def seconds(sec: int, nanosec: int) -> float:
    return sec + nanosec * 1e-9


def stamp_seconds(stamp) -> float:
    """The seconds of anything with ``sec`` and ``nanosec`` (builtin_interfaces Time or Duration,
    of rclpy or of rosbags)."""
    return stamp.sec + stamp.nanosec * 1e-9
