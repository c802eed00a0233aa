"""Joint reference generator with ALMotion semantics (pure numpy, no pybullet).

``set_angles`` is ``ALMotion.setAngles``: non-blocking, each named joint's reference moves toward its
target at ``fraction x max_velocity``; the other joints keep theirs. ``follow`` is a timed trajectory
(reach each point at its time, linear in between, velocity capped at the joint's maximum). Targets are
clipped to the joint limits. The mimic joint (RHipYawPitch) copies its master (LHipYawPitch) whatever
it is told. The physics motors then track the reference this produces, one physics step at a time.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


class CommandError(ValueError):
    """A command that is rejected whole; the message says why."""


def _floats(values, what: str) -> np.ndarray:
    """``values`` as a float array; ragged or non-numeric input is a ``CommandError``, not numpy's error."""
    try:
        return np.asarray(values, float)
    except (TypeError, ValueError) as e:
        raise CommandError(f"{what} ({e})") from None


def _few(names: list, shown: int = 3) -> str:
    """The first ``shown`` names, and how many more (a message with 10,000 bad names stays short)."""
    head = ", ".join(repr(str(n))[:40] for n in names[:shown])
    return head + (f" and {len(names) - shown} more" if len(names) > shown else "")


@dataclass
class _Trajectory:
    joints: np.ndarray  # indices
    times: np.ndarray  # absolute sim times, increasing, shape (P,)
    positions: np.ndarray  # shape (P, len(joints))
    start: np.ndarray  # reference at the moment the trajectory was accepted
    t0: float


class JointCommander:
    """References for ``names`` joints with limits ``lower``/``upper`` and ``max_velocity`` (rad/s)."""

    def __init__(self, names, lower, upper, max_velocity, initial, mimic: dict[str, str] | None = None):
        self.names = tuple(names)
        self.index = {n: i for i, n in enumerate(self.names)}
        self.lower = np.asarray(lower, float)
        self.upper = np.asarray(upper, float)
        self.max_velocity = np.asarray(max_velocity, float)
        self.mimic = [(self.index[s], self.index[m]) for s, m in (mimic or {}).items()]
        self.reset(initial)

    def reset(self, initial) -> None:
        """Hold ``initial`` (array of all joints): reference = target = initial, nothing in motion."""
        self.reference = np.clip(np.asarray(initial, float), self.lower, self.upper)
        self.target = self.reference.copy()
        self.speed = self.max_velocity.copy()
        self.velocity = np.zeros_like(self.reference)
        self._trajectories: list[_Trajectory] = []

    def indices(self, names) -> np.ndarray:
        """Indices of ``names`` (a list of joint names, or one name as in ALMotion)."""
        names = [names] if isinstance(names, str) else list(names)
        unknown = [n for n in names if n not in self.index]
        if unknown:
            raise CommandError(f"unknown joint name(s) {_few(unknown)}")
        if len(set(names)) != len(names):
            raise CommandError(f"joint names repeated: {_few(sorted({n for n in names if names.count(n) > 1}))}")
        return np.array([self.index[n] for n in names], dtype=int)

    def set_angles(self, names, angles, fraction_max_speed: float) -> None:
        """ALMotion.setAngles: move ``names`` toward ``angles`` at the fraction of their max speed."""
        idx = self.indices(names)
        angles = _floats(angles, "angles must be numbers, one per joint name").reshape(-1)
        if angles.shape[0] != idx.shape[0]:
            raise CommandError(f"{idx.shape[0]} joint names but {angles.shape[0]} angles")
        if not np.all(np.isfinite(angles)):
            raise CommandError("angles contain NaN or inf")
        fraction = _floats(fraction_max_speed, f"fraction_max_speed must be a number, got {fraction_max_speed!r}")
        if fraction.ndim != 0 or not math.isfinite(fraction) or not 0.0 < fraction <= 1.0:
            raise CommandError(f"fraction_max_speed must be in (0, 1], got {fraction_max_speed}")
        fraction_max_speed = float(fraction)
        self._drop_from_trajectories(idx)
        self.target[idx] = np.clip(angles, self.lower[idx], self.upper[idx])
        self.speed[idx] = fraction_max_speed * self.max_velocity[idx]

    def follow(self, names, times_from_now, positions, now: float, elapsed_s: float = 0.0) -> None:
        """Timed trajectory: reach ``positions[k]`` at ``now + times_from_now[k] - elapsed_s`` (linear in
        between). ``elapsed_s``: how much of it has already passed (an answer that arrives late): the
        points before that are skipped, the reference goes on from where it is to the next one; if
        none is left, to the last point as fast as the joints go."""
        idx = self.indices(names)
        times = _floats(times_from_now, "time_from_start must be numbers").reshape(-1)
        pos = _floats(positions, f"trajectory positions must be {times.shape[0]} points x {idx.shape[0]} numbers")
        if pos.ndim != 2 or pos.shape != (times.shape[0], idx.shape[0]):
            raise CommandError(f"trajectory needs {times.shape[0]} points x {idx.shape[0]} positions, "
                               f"got shape {pos.shape}")
        if not (np.all(np.isfinite(times)) and np.all(np.isfinite(pos))):
            raise CommandError("trajectory contains NaN or inf")
        if times.shape[0] == 0 or times[0] < 0 or np.any(np.diff(times) <= 0):
            raise CommandError("time_from_start must be >= 0 and strictly increasing")
        self._drop_from_trajectories(idx)
        pos = np.clip(pos, self.lower[idx], self.upper[idx])
        start = self.reference[idx].copy()
        if times[0] == 0:  # a first point "from here" (ROS convention): where the trajectory starts
            start, times, pos = pos[0], times[1:], pos[1:]
        if elapsed_s > 0 and times.shape[0]:
            ahead = times > elapsed_s + 1e-9
            start = start if ahead.any() else pos[-1]
            times, pos = times[ahead] - elapsed_s, pos[ahead]
        if times.shape[0]:
            self._trajectories.append(_Trajectory(idx, now + times, pos, start, now))
        self.speed[idx] = self.max_velocity[idx]
        self.target[idx] = pos[-1] if times.shape[0] else start

    def _drop_from_trajectories(self, idx: np.ndarray) -> None:
        kept = []
        for tr in self._trajectories:
            keep = ~np.isin(tr.joints, idx)
            if keep.all():
                kept.append(tr)
            elif keep.any():
                kept.append(_Trajectory(tr.joints[keep], tr.times, tr.positions[:, keep], tr.start[keep], tr.t0))
        self._trajectories = kept

    def advance(self, now: float, dt: float) -> np.ndarray:
        """Move the references to time ``now`` (one step of ``dt``); returns the references."""
        desired = self.target.copy()
        live = []
        for tr in self._trajectories:
            times = np.concatenate(([tr.t0], tr.times))
            pts = np.vstack((tr.start, tr.positions))
            k = int(np.clip(np.searchsorted(times, now, side="right") - 1, 0, len(times) - 2))
            a = np.clip((now - times[k]) / (times[k + 1] - times[k]), 0.0, 1.0)
            desired[tr.joints] = pts[k] + a * (pts[k + 1] - pts[k])
            if now < tr.times[-1]:
                live.append(tr)
        self._trajectories = live
        step = np.clip(desired - self.reference, -self.speed * dt, self.speed * dt)
        new = self.reference + step
        for slave, master in self.mimic:
            new[slave] = new[master]
            self.target[slave] = self.target[master]
        self.velocity = (new - self.reference) / dt
        self.reference = new
        return self.reference

    @property
    def moving(self) -> bool:
        return bool(self._trajectories) or not np.allclose(self.reference, self.target, atol=1e-9)
