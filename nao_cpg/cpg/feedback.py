"""Sensory feedback of the CPG walker, each part switchable with its gains (no ROS import).

``HeadingHold``: the torso's yaw (IMU orientation) held on a reference that turns at the commanded
rate, through the walker's ``turn`` input: a PI controller, turn = kp·e + ki·∫e with e the heading
error. A walk asked to go straight keeps its heading instead of drifting with the gait's small
left/right asymmetries, and a turn asked for is tracked rather than taken from the calibration
alone. (Heading control through a steering input of the CPG, as in Ijspeert's review, "Central
pattern generators for locomotion control in animals and robots", Neural Networks 21, 2008, §4:
the CPG's modulation inputs as the place where feedback and descending commands meet.)
"""
from __future__ import annotations

import math

from .parameters import check, is_number


def wrap(angle: float) -> float:
    """``angle`` into (−π, π]."""
    return math.pi - (math.pi - angle) % (2.0 * math.pi)


class HeadingHold:
    """turn correction from the measured yaw; ``kp`` (per rad of error), ``ki`` (per rad·s), the
    correction clipped to ±``limit`` (the integral held where it would push past it)."""

    def __init__(self, kp: float = 1.0, ki: float = 0.2, limit: float = 0.3):
        for name, v in (("kp", kp), ("ki", ki), ("limit", limit)):
            check(is_number(v) and math.isfinite(v) and v >= 0, f"heading {name} must be a number >= 0, got {v!r}")
        self.kp, self.ki, self.limit = float(kp), float(ki), float(limit)
        self.reference: float | None = None
        self.integral = 0.0

    def reset(self, yaw: float) -> None:
        self.reference, self.integral = float(yaw), 0.0

    def update(self, yaw: float, wz: float, dt: float) -> float:
        """The turn correction after ``dt`` more seconds at the commanded rate ``wz`` (rad/s), the torso
        now at ``yaw`` (rad)."""
        if self.reference is None:
            self.reset(yaw)
        self.reference = wrap(self.reference + wz * dt)
        error = wrap(self.reference - yaw)
        integral = self.integral + error * dt
        out = self.kp * error + self.ki * integral
        if abs(out) <= self.limit or abs(self.kp * error + self.ki * self.integral) > abs(out):
            self.integral = integral  # no wind-up: the integral only grows while the output is not saturated
        return max(-self.limit, min(self.limit, self.kp * error + self.ki * self.integral))
