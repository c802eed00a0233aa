"""Footstep planning like ALMotion's: poses on the ground plane, NAOqi's step clipping, and the next
step toward a goal pose (``moveTo``) or for a velocity (``move``). Pure Python/numpy.

A step is the pose of the swing foot relative to the support foot (ALMotion's Pose2D convention,
``control-walk.html``): translation (x, y), then rotation theta about the vertical. Feet poses are
ankle positions on the ground plane with the foot's yaw.

The planner works in the *robot frame* of a step: the support foot's pose moved half the foot
separation toward the swing side (the point between the feet when they stand together). Each step
moves that frame by at most one step's worth (``delta``): x on every step, y and theta only on steps
of the foot on the side of the motion (the outer foot steps out, the other closes in), so the feet
never cross and never toe in. The resulting swing-foot pose is then clipped as ALMotion does:
x, y, theta to the gait limits, (x, y) to the ellipse of ``clipFootStepWithEllipse``, and theta
reduced if the foot boxes would overlap (``avoidFootCollision``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from nao_cpg import model
from nao_cpg.geometry import wrap_angle
from nao_cpg.walk.params import WalkParameters

SIDES = ("L", "R")


@dataclass(frozen=True)
class Pose2D:
    """A pose on the ground plane: position (m) and yaw ``theta`` (rad)."""

    x: float = 0.0
    y: float = 0.0
    theta: float = 0.0

    def __mul__(self, other: "Pose2D") -> "Pose2D":
        """Composition: ``other`` expressed in this pose's frame, taken to the parent frame."""
        c, s = math.cos(self.theta), math.sin(self.theta)
        return Pose2D(self.x + c * other.x - s * other.y, self.y + s * other.x + c * other.y,
                      wrap_angle(self.theta + other.theta))

    def inverse(self) -> "Pose2D":
        c, s = math.cos(self.theta), math.sin(self.theta)
        return Pose2D(-c * self.x - s * self.y, s * self.x - c * self.y, wrap_angle(-self.theta))

    def relative(self, other: "Pose2D") -> "Pose2D":
        """``other`` in this pose's frame."""
        return self.inverse() * other

    def distance(self, other: "Pose2D") -> float:
        return math.hypot(self.x - other.x, self.y - other.y)

    def as_array(self) -> np.ndarray:
        return np.array([self.x, self.y, self.theta])


def side_sign(side: str) -> float:
    if side not in SIDES:
        raise ValueError(f"side must be 'L' or 'R', got {side!r}")
    return 1.0 if side == "L" else -1.0


def other_side(side: str) -> str:
    return "R" if side == "L" else "L"


def mid_pose(left: Pose2D, right: Pose2D) -> Pose2D:
    """Point between the feet, yaw midway between theirs."""
    yaw = right.theta + 0.5 * wrap_angle(left.theta - right.theta)
    return Pose2D(0.5 * (left.x + right.x), 0.5 * (left.y + right.y), wrap_angle(yaw))


@dataclass(frozen=True)
class Footstep:
    """One step of the plan: ``side`` swings from ``start`` to ``target`` while the other foot stands at
    ``support``; the foot leaves the ground at ``t_lift`` and lands at ``t_land`` (s, engine time)."""

    side: str
    start: Pose2D
    target: Pose2D
    support: Pose2D
    t_lift: float
    t_land: float

    @property
    def relative(self) -> Pose2D:
        """The step as ALMotion writes it: the target relative to the support foot."""
        return self.support.relative(self.target)


# ------------------------------------------------------------------ NAOqi's footstep clipping
def _foot_box(side: str) -> np.ndarray:
    s = model.sole(side)
    return np.array([[s["x_max"], s["y_max"]], [s["x_max"], s["y_min"]],
                     [s["x_min"], s["y_min"]], [s["x_min"], s["y_max"]]])


_BOXES = {"L": _foot_box("left"), "R": _foot_box("right")}


def _overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Separating-axis test of two convex polygons (corners in order)."""
    for poly in (a, b):
        for i in range(len(poly)):
            edge = poly[(i + 1) % len(poly)] - poly[i]
            axis = np.array([-edge[1], edge[0]])
            pa, pb = a @ axis, b @ axis
            if pa.max() < pb.min() or pb.max() < pa.min():
                return False
    return True


def feet_collide(side: str, move: Pose2D, margin: float = 0.0) -> bool:
    """Would the ``side`` foot at ``move`` (relative to the other foot) overlap it? ``margin`` (m)
    grows both boxes."""
    grow = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]]) * margin
    swing = _BOXES[side] + grow
    support = _BOXES[other_side(side)] + grow
    c, s = math.cos(move.theta), math.sin(move.theta)
    placed = swing @ np.array([[c, s], [-s, c]]) + np.array([move.x, move.y])
    return _overlap(placed, support)


def clip_step(move: Pose2D, side: str, p: WalkParameters, collision_margin: float = 0.005) -> Pose2D:
    """ALMotion's three clippings of a step of the ``side`` foot (relative to the support foot):
    gait limits, ellipse, foot collision (theta reduced until the boxes, grown by
    ``collision_margin``, do not overlap)."""
    sign = side_sign(side)
    x = min(max(move.x, p.min_step_x), p.max_step_x)
    y_abs = min(max(sign * move.y, p.min_foot_separation), p.max_step_y)
    theta = min(max(move.theta, -p.max_step_theta), p.max_step_theta)
    # clipFootStepWithEllipse: (x, |y| - min separation) inside the ellipse of the step limits
    ex = p.max_step_x if x >= 0 else -p.min_step_x
    ey = p.max_step_y - p.min_foot_separation
    dy = y_abs - p.min_foot_separation
    r = math.hypot(x / ex, dy / ey) if ex > 0 and ey > 0 else 0.0
    if r > 1.0:
        x, dy = x / r, dy / r
    y = sign * (p.min_foot_separation + dy)
    # avoidFootCollision: reduce the rotation until the feet do not overlap
    step = Pose2D(x, y, theta)
    for k in range(1, 21):
        if not feet_collide(side, step, collision_margin):
            break
        step = Pose2D(x, y, theta * (1.0 - k / 20.0))
    return step


def step_within_limits(move: Pose2D, side: str, p: WalkParameters, tol: float = 1e-9) -> bool:
    """Does the step respect the gait limits (the box of ``clip_step``'s first clipping)?"""
    sign = side_sign(side)
    return (p.min_step_x - tol <= move.x <= p.max_step_x + tol
            and p.min_foot_separation - tol <= sign * move.y <= p.max_step_y + tol
            and abs(move.theta) <= p.max_step_theta + tol)


# ------------------------------------------------------------------ choosing the next step
def robot_frame(support: Pose2D, swing_side: str, p: WalkParameters) -> Pose2D:
    """The robot frame of a step: the support foot moved half the separation toward the swing side."""
    return support * Pose2D(0.0, side_sign(swing_side) * p.foot_separation / 2, 0.0)


def limit_delta(delta: Pose2D, swing_side: str, p: WalkParameters) -> Pose2D:
    """One step's worth of robot-frame motion: x within [MinStepX, MaxStepX]; y and theta only toward
    the swing side, at most the lateral reach and MaxStepTheta."""
    sign = side_sign(swing_side)
    x = min(max(delta.x, p.min_step_x), p.max_step_x)
    y = sign * min(max(sign * delta.y, 0.0), p.max_step_y - p.foot_separation)
    theta = sign * min(max(sign * delta.theta, 0.0), p.max_step_theta)
    return Pose2D(x, y, theta)


def next_step(support: Pose2D, swing_side: str, delta: Pose2D, p: WalkParameters) -> Pose2D:
    """Where the ``swing_side`` foot lands (world) for a robot-frame motion ``delta`` (limited)."""
    half = Pose2D(0.0, side_sign(swing_side) * p.foot_separation / 2, 0.0)
    target = robot_frame(support, swing_side, p) * limit_delta(delta, swing_side, p) * half
    return support * clip_step(support.relative(target), swing_side, p)


def first_swing_side(goal_in_robot: Pose2D, eps: float = 1e-3) -> str:
    """Which foot starts: the one on the side of a sideways goal, else of the turn, else the left."""
    if abs(goal_in_robot.y) > eps:
        return "L" if goal_in_robot.y > 0 else "R"
    if abs(goal_in_robot.theta) > eps:
        return "L" if goal_in_robot.theta > 0 else "R"
    return "L"


def feet_at_goal(feet: dict[str, Pose2D], goal: Pose2D, p: WalkParameters, tol_m: float = 1e-4,
                 tol_rad: float = 1e-3) -> bool:
    for side in SIDES:
        want = goal * Pose2D(0.0, side_sign(side) * p.foot_separation / 2, 0.0)
        if feet[side].distance(want) > tol_m or abs(wrap_angle(feet[side].theta - want.theta)) > tol_rad:
            return False
    return True


def plan_to_goal(feet: dict[str, Pose2D], swing_side: str, goal: Pose2D, p: WalkParameters,
                 max_steps: int = 2000) -> list[tuple[str, Pose2D, Pose2D]]:
    """Steps (side, support pose, target pose) that take the feet from ``feet`` to ``goal`` (the robot
    frame at the end: feet at ``goal * (0, +-FootSeparation/2, 0)``), starting with ``swing_side``. The
    last step brings the feet together. Empty if they are there already."""
    feet = dict(feet)
    out = []
    side = swing_side
    while not feet_at_goal(feet, goal, p) and len(out) < max_steps:
        support = feet[other_side(side)]
        delta = robot_frame(support, side, p).relative(goal)
        target = next_step(support, side, delta, p)
        out.append((side, support, target))
        feet[side] = target
        side = other_side(side)
    return out


def step_for_velocity(support: Pose2D, swing_side: str, velocity: tuple[float, float, float],
                      p: WalkParameters) -> Pose2D:
    """Target of the next step for a robot velocity (vx, vy, wz) in m/s, m/s, rad/s (``move``): x moves
    every step, y and theta on every second step, so they take twice a step's share."""
    vx, vy, wz = velocity
    t = p.step_period_s
    return next_step(support, swing_side, Pose2D(vx * t, 2 * vy * t, 2 * wz * t), p)
