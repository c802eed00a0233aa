"""The goals a ``WalkEngine`` walks toward: a pose, a velocity, or standing still."""
from __future__ import annotations

from dataclasses import dataclass

from nao_cpg.walk.footsteps import Pose2D


@dataclass(frozen=True)
class MoveTo:
    """Walk to ``pose`` and end with the feet together there (``moveTo``). As a command the pose is
    relative to the robot frame; as the engine's active goal it is in the plan frame."""

    pose: Pose2D


@dataclass(frozen=True)
class Velocity:
    """Walk at ``vx``, ``vy`` (m/s) and ``wz`` (rad/s) in the robot frame until told otherwise (``move``)."""

    vx: float
    vy: float
    wz: float

    def as_tuple(self) -> tuple[float, float, float]:
        return (self.vx, self.vy, self.wz)


@dataclass(frozen=True)
class Stop:
    """Finish the step in the air, bring the feet together, stand (``stopMove``)."""


Goal = MoveTo | Velocity | Stop
