"""Odometry feedback of the walk: a ``moveTo`` goal fixed in the measured world frame and re-aimed from
where the robot really is (course correction of slip and drift)."""
from __future__ import annotations

from collections import deque

from nao_cpg.geometry import wrap_angle
from nao_cpg.walk.footsteps import Pose2D

Torso = tuple  # (x, y, z, yaw) of the torso on the plan frame


class OdometryFeedback:
    """The last measured torso pose (world frame) and the plan-frame torso it is compared with.

    ``enabled``: re-aim ``moveTo`` goals from the measurements (else they are only kept);
    ``deadband_m``, ``deadband_rad``: the goal seen from the measured pose must have moved more than
    this before the footsteps are re-planned (the torso's sway differs from the plan's by ~1 cm, which
    is not worth a step)."""

    def __init__(self, enabled: bool = False, deadband_m: float = 0.02, deadband_rad: float = 0.035):
        self.enabled = bool(enabled)
        self.deadband_m = float(deadband_m)
        self.deadband_rad = float(deadband_rad)
        self.reset()

    def reset(self) -> None:
        self.goal_world = None  # the active moveTo goal in the world frame (None: not fixed there)
        self._measured = None
        self._measured_plan = None
        self._torso_log: deque = deque(maxlen=200)  # (t, torso) of the last ticks walked

    def observe(self, x: float, y: float, yaw: float, t: float | None = None) -> None:
        """Measured torso pose (m, m, rad, world frame), taken at engine time ``t`` (None: now)."""
        self._measured = Pose2D(float(x), float(y), float(yaw))
        self._measured_plan = self._planned_torso(t) if t is not None else None

    def record(self, t: float, torso: Torso) -> None:
        """The torso the engine planned for the tick ending at ``t``."""
        self._torso_log.append((t, torso))

    def _planned_torso(self, t: float):
        """The torso pose planned for the latest tick at or before ``t`` (None if none is kept)."""
        for tk, torso in reversed(self._torso_log):
            if tk <= t + 1e-9:
                return torso
        return None

    def plan_to_world(self, torso: Torso) -> Pose2D:
        """Transform from the plan frame to the measured world frame (from the last observation);
        ``torso``: the planned torso now, used when the observation was for now."""
        tx, ty, _, tyaw = torso if self._measured_plan is None else self._measured_plan
        return self._measured * Pose2D(tx, ty, tyaw).inverse()

    def fix_goal(self, plan_goal: Pose2D, torso: Torso) -> None:
        """A new ``moveTo`` goal (plan frame): fixed in the world frame if feedback is on and measured."""
        self.goal_world = None
        if self.enabled and self._measured is not None:
            self.goal_world = self.plan_to_world(torso) * plan_goal

    def corrected_goal(self, goal: Pose2D, torso: Torso) -> Pose2D | None:
        """The world-fixed goal seen in the plan frame now, if it moved from ``goal`` by more than the
        deadband (else, or without a world-fixed goal or a measurement, None)."""
        if self.goal_world is None or self._measured is None:
            return None
        moved = self.plan_to_world(torso).inverse() * self.goal_world
        if (moved.distance(goal) > self.deadband_m
                or abs(wrap_angle(moved.theta - goal.theta)) > self.deadband_rad):
            return moved
        return None
