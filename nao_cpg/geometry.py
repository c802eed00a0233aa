"""Planar geometry of poses (x, y, yaw) shared by the walk, the sim's readers, the stages and the GA."""
from __future__ import annotations

import math
from typing import NamedTuple


def yaw_of_quaternion(x: float, y: float, z: float, w: float) -> float:
    """The heading (rotation about z, rad) of the orientation quaternion (x, y, z, w)."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def wrap_angle(a: float) -> float:
    """Angle in [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class Displacement(NamedTuple):
    """How far the torso went from ``start`` to ``end`` (x, y, yaw poses): straight-line distance,
    forward and lateral (+ = left) in the start heading's frame (m), heading change (rad, in (-pi, pi])."""
    distance_m: float
    forward_m: float
    lateral_m: float
    heading_change_rad: float


def displacement(start: tuple[float, float, float], end: tuple[float, float, float]) -> Displacement:
    (x0, y0, yaw0), (x1, y1, yaw1) = start, end
    c, s = math.cos(yaw0), math.sin(yaw0)
    dx, dy = x1 - x0, y1 - y0
    return Displacement(math.hypot(dx, dy), c * dx + s * dy, -s * dx + c * dy, math.remainder(yaw1 - yaw0, math.tau))


#: Horizontal push directions, as the angle (rad) from the robot's heading (counter-clockwise).
PUSH_DIRECTIONS = {"forward": 0.0, "backward": math.pi, "lateral": math.pi / 2, "right": -math.pi / 2}
