"""A controller that runs ahead of the sim: what walk_node and cpg_node send for a state (no ROS).

Answering the state of sim time ``t``, the controller is stepped (one control tick per step) until
it is ``lookahead_s`` past ``t + dt``, and everything it planned after ``t`` goes out as one
trajectory (times from the state). The sim follows that trajectory until the next command
replaces it, so a controller that is late by less than ``lookahead_s`` (a busy machine, a slow
tick) does not stall the robot, and one that falls further behind steps on by the sim time it
missed: its output follows sim time, not the count of states it answered. With ``lookahead_s`` 0
it sends one point, one tick ahead. In lockstep only that first point is ever reached (the next
command comes before the next tick), whatever the look-ahead.
"""
from __future__ import annotations

from collections import deque
from typing import Any, Callable

import numpy as np


class Ahead:
    """``step()`` -> the angles at the end of the next control tick; ``info()`` -> what to report
    of the controller after that step, kept with it (whether it still walks, its outputs), so what
    is reported for a state is what was planned for that time, not ``lookahead_s`` later."""

    def __init__(self, step: Callable[[], np.ndarray], dt: float, lookahead_s: float = 0.0,
                 info: Callable[[], Any] = lambda: None):
        if not dt > 0 or not 0 <= lookahead_s <= 5.0:
            raise ValueError(f"dt must be > 0 and lookahead_s in [0, 5], got {dt}, {lookahead_s}")
        self.step, self.info, self.dt, self.lookahead_s = step, info, float(dt), float(lookahead_s)
        self.reset(0.0)

    def reset(self, t: float) -> None:
        """The controller's time 0 is sim time ``t`` (it was just reset to the measured state)."""
        self.t0, self.last, self.ticks = float(t), float(t), 0
        self.planned: deque = deque()  # (controller time, angles, info)

    @property
    def time(self) -> float:
        """The controller's time: the end of the last tick it planned."""
        return self.ticks * self.dt

    def controller_time(self, t: float) -> float:
        """The controller's time of sim time ``t``."""
        return t - self.t0

    def answer(self, t: float) -> tuple[np.ndarray, np.ndarray, Any]:
        """For the state of sim time ``t``: (times from it (P,), angles (P, J), info at t + dt)."""
        if t < self.last:  # a restarted sim's clock: carry on from where the controller is
            self.t0 += t - self.last
        self.last = t
        now = self.controller_time(t)
        while self.time < now + self.dt + self.lookahead_s - 1e-9:
            q = self.step()
            self.ticks += 1
            self.planned.append((self.time, q, self.info()))
        while self.planned and self.planned[0][0] <= now + 1e-9:
            self.planned.popleft()
        times = np.array([p[0] - now for p in self.planned])
        return times, np.array([p[1] for p in self.planned]), self.planned[0][2]
