"""Drive an in-process simulator with a ``WalkEngine`` (for tests, benchmarks and scripts).

The sim is anything with NaoSim's interface (``control_hz``, ``time``, ``tick()``,
``follow_trajectory(names, times_from_now, positions)``, ``torso()``, ``fallen``); nothing here
imports pybullet or ROS. Each tick the engine's angles go to the sim as a one-point timed trajectory
that reaches them one control period later — what ``walk_node`` sends as a JointTrajectory with
``time_from_start`` = 1 / control_hz.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from .kinematics import yaw_of_quaternion


def torso_pose(sim) -> tuple[float, float, float]:
    """Measured torso (x, y, yaw) of a NaoSim (yaw from its orientation quaternion x, y, z, w)."""
    t = sim.torso()
    yaw = yaw_of_quaternion(*(float(v) for v in t.orientation))
    return float(t.position[0]), float(t.position[1]), yaw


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


def send(sim, names, angles, dt: float) -> None:
    """One-point timed trajectory: reach ``angles`` in ``dt`` seconds."""
    sim.follow_trajectory(list(names), [dt], [list(map(float, angles))])


@dataclass
class WalkRun:
    """What one driven run recorded, one row per control tick."""

    names: tuple
    dt: float
    commands: list = field(default_factory=list)  # commanded angles (names order)
    times: list = field(default_factory=list)  # sim time after the tick (s)
    torso: list = field(default_factory=list)  # measured torso (x, y, yaw) after the tick
    torso_z: list = field(default_factory=list)
    fallen: bool = False

    def record(self, sim, angles) -> bool:
        """Log the tick just run; True when the robot has fallen (the run ends)."""
        self.commands.append(angles)
        self.times.append(sim.time)
        self.torso.append(torso_pose(sim))
        self.torso_z.append(float(sim.torso().position[2]))
        self.fallen = bool(sim.fallen)
        return self.fallen

    def arrays(self):
        return np.array(self.times), np.array(self.torso), np.array(self.commands)


def drive(sim, engine, seconds: float, run: WalkRun | None = None, until_stopped: bool = False,
          feedback: bool = False, callback=None) -> WalkRun:
    """Tick ``sim`` with ``engine`` for up to ``seconds`` of sim time (stop at a fall, or, with
    ``until_stopped``, when the engine no longer walks). ``feedback`` passes the measured torso pose to
    ``engine.observe_torso`` every tick. ``callback(tick_index)`` runs before each tick (to send
    commands mid-run). Appends to ``run`` if given."""
    if run is None:
        run = WalkRun(tuple(engine.names), engine.dt)
    n = int(round(seconds * sim.control_hz))
    for k in range(n):
        if callback is not None:
            callback(k)
        if feedback:
            engine.observe_torso(*torso_pose(sim))
        angles = engine.step()
        send(sim, engine.names, angles, engine.dt)
        sim.tick()
        if run.record(sim, angles):
            break
        if until_stopped and not engine.walking:
            break
    return run


def replay(sim, names, commands, dt: float) -> WalkRun:
    """Send recorded commands open loop, one per tick; stop at a fall."""
    run = WalkRun(tuple(names), dt)
    for angles in commands:
        send(sim, names, angles, dt)
        sim.tick()
        if run.record(sim, np.asarray(angles)):
            break
    return run
