"""Time profiles of the walk: ZMP reference through the footsteps and the swing-foot trajectory."""
from __future__ import annotations

import numpy as np

from nao_cpg.geometry import wrap_angle
from nao_cpg.walk.footsteps import Pose2D


def smoothstep(s):
    """Cubic blend 3s^2 - 2s^3 on [0, 1] (zero slope at both ends); clipped outside."""
    s = np.clip(s, 0.0, 1.0)
    return s * s * (3.0 - 2.0 * s)


def minimum_jerk(s):
    """Quintic 10s^3 - 15s^4 + 6s^5 on [0, 1]: zero velocity and acceleration at both ends."""
    s = np.clip(s, 0.0, 1.0)
    return s ** 3 * (10.0 + s * (-15.0 + 6.0 * s))


def swing_height(s, height: float):
    """Foot lift 64 h s^3 (1 - s)^3: 0 at lift-off and touch-down with zero velocity and acceleration,
    apex ``height`` at s = 0.5."""
    s = np.clip(s, 0.0, 1.0)
    return 64.0 * height * (s * (1.0 - s)) ** 3


def swing_foot(start: Pose2D, end: Pose2D, s: float, height: float) -> tuple[float, float, float, float]:
    """Swing foot (x, y, z above the ground, yaw) at phase ``s`` in [0, 1] of the single support:
    horizontal position and yaw follow the minimum-jerk profile, the lift ``swing_height``."""
    a = float(minimum_jerk(s))
    yaw = start.theta + a * wrap_angle(end.theta - start.theta)
    return (start.x + a * (end.x - start.x), start.y + a * (end.y - start.y),
            float(swing_height(s, height)), wrap_angle(yaw))


class ZmpReference:
    """Piecewise reference: keyframes (t_i, p_i); between two keyframes the point moves from p_i to
    p_{i+1} with the cubic ``smoothstep`` (a hold is two keyframes at the same point); before the first
    keyframe it is p_0, after the last one p_last."""

    def __init__(self, t0: float, p0):
        self.times = [float(t0)]
        self.points = [np.asarray(p0, float)]
        self._arrays = None

    def add(self, t: float, point) -> None:
        if t < self.times[-1] - 1e-12:
            raise ValueError(f"keyframe time {t} before the last one {self.times[-1]}")
        self.times.append(float(t))
        self.points.append(np.asarray(point, float))
        self._arrays = None

    def truncate(self, t: float) -> None:
        """Cut the reference at time ``t``: keyframes after it are dropped and one is put at ``t`` with
        the value the reference had there."""
        value = self(np.array([t]))[0]
        keep = [i for i, ti in enumerate(self.times) if ti < t]
        if not keep:
            keep = [0]
        self.times = [self.times[i] for i in keep] + [float(t)]
        self.points = [self.points[i] for i in keep] + [value]
        self._arrays = None

    def prune(self, t: float) -> None:
        """Forget keyframes that no longer matter for times >= ``t``."""
        k = int(np.searchsorted(np.asarray(self.times), t, side="right")) - 1
        if k > 0:
            del self.times[:k]
            del self.points[:k]
            self._arrays = None

    def __call__(self, t) -> np.ndarray:
        """Reference points (len(t), 2) at the times ``t`` (array)."""
        if self._arrays is None:
            self._arrays = (np.asarray(self.times), np.vstack(self.points))
        times, points = self._arrays
        t = np.asarray(t, float)
        if len(times) == 1:
            return np.repeat(points[:1], len(t), axis=0)
        k = np.searchsorted(times, t, side="right") - 1
        np.clip(k, 0, len(times) - 2, out=k)
        t0, t1 = times[k], times[k + 1]
        span = t1 - t0
        s = np.divide(t - t0, span, out=np.ones_like(t), where=span > 0)
        np.clip(s, 0.0, 1.0, out=s)
        a = s * s * (3.0 - 2.0 * s)
        out = points[k] + a[:, None] * (points[k + 1] - points[k])
        out[t >= times[-1]] = points[-1]
        return out

    @property
    def end_time(self) -> float:
        return self.times[-1]
