"""One in-process episode loop: a controller walks an in-process simulator, tick by tick (no ROS).

In the style of Gymnasium's reset/step: the caller resets the sim and builds a controller; ``run``
then repeats "the controller's next angles -> the sim -> one control tick -> record -> check for the
end" and returns the ``Episode``. Every in-process walk of the package goes through it: the reference
walk (``walk.runner.drive``), replays of recorded commands, the terrain and push studies' trials and
the GA's in-process episode.

The sim is anything with NaoSim's interface (``control_hz``, ``time``, ``tick()``,
``follow_trajectory(names, times_from_now, positions)``, ``torso()``, ``fallen``, and
``support_margin()`` when asked for); nothing here imports pybullet or ROS.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Iterable, Protocol, Sequence

import numpy as np

from nao_cpg.geometry import Displacement, displacement, yaw_of_quaternion


class Controller(Protocol):
    """What ``run`` drives the sim with: ``names`` the joints it commands, ``dt`` the control period
    (s) and ``step()`` the angles (rad, ``names`` order) for the next tick. ``WalkEngine`` is one; a
    ``CpgPlayer`` is one through ``StepController`` (its joints are its network's)."""

    names: Sequence[str]
    dt: float

    def step(self) -> Sequence[float]: ...


@dataclass(frozen=True)
class StepController:
    """A controller made of its parts: ``names``, ``dt`` (s) and the ``step`` function giving the next
    tick's angles (e.g. ``StepController(net.joints, player.dt, player.step)`` for a ``CpgPlayer``)."""

    names: Sequence[str]
    dt: float
    step: Callable[[], Sequence[float]]


class RecordedCommands:
    """A controller that sends recorded ``commands`` (one row of angles per tick, ``names`` order) in
    turn, open loop; ``ticks`` is how many there are (a replay runs that many ticks at most)."""

    def __init__(self, names: Sequence[str], commands: Iterable[Sequence[float]], dt: float):
        self.names, self.dt = tuple(names), float(dt)
        self._rows = list(commands)
        self._next = 0

    @property
    def ticks(self) -> int:
        return len(self._rows)

    def step(self) -> np.ndarray:
        row = self._rows[self._next]
        self._next += 1
        return np.asarray(row)


def send(sim, names: Sequence[str], angles: Sequence[float], dt: float) -> None:
    """The command of one tick: a one-point timed trajectory reaching ``angles`` in ``dt`` seconds (what
    ``walk_node`` sends as a JointTrajectory with ``time_from_start`` = 1 / control_hz)."""
    sim.follow_trajectory(list(names), [dt], [list(map(float, angles))])


def torso_pose(sim) -> tuple[float, float, float]:
    """Measured torso (x, y, yaw) of a NaoSim (m, m, rad; yaw from its orientation quaternion x, y, z, w)."""
    t = sim.torso()
    yaw = yaw_of_quaternion(*(float(v) for v in t.orientation))
    return float(t.position[0]), float(t.position[1]), yaw


@dataclass
class Episode:
    """What one run recorded, one row per control tick.

    names: the joints commanded; dt: the control period (s).
    start: the torso pose (x m, y m, yaw rad) before the first tick; t0: the sim time then (s).
    ticks: control ticks run.
    times: sim time after each tick (s); torso: measured torso (x, y, yaw) after each tick;
        torso_z: the torso's height (m, world) after each tick.
    commands: the angles sent each tick (``names`` order), when ``run`` was asked to keep them.
    fell: the sim's ``fallen`` after the last tick.
    terminated: why the episode ended before its tick limit: ``"fell"`` or the reason ``until``
        gave; None when it ran all its ticks (truncated).
    min_support_margin_m: the smallest finite ``sim.support_margin()`` seen after a tick (m, > 0: the
        CoP inside the support polygon), when ``run`` was asked to measure it; None if none was finite.

    Termination: after each tick the episode ends when the sim has fallen, else when ``until`` names a
    reason, else when it has run ``ticks`` ticks.
    """

    names: tuple
    dt: float
    start: tuple
    t0: float
    ticks: int = 0
    times: list = field(default_factory=list)
    torso: list = field(default_factory=list)
    torso_z: list = field(default_factory=list)
    commands: list = field(default_factory=list)
    fell: bool = False
    terminated: str | None = None
    min_support_margin_m: float | None = None

    @property
    def duration_s(self) -> float:
        """Sim seconds from the start to the end of the last tick."""
        return self.times[-1] - self.t0 if self.times else 0.0

    @property
    def moved(self) -> Displacement:
        """The torso's displacement from ``start`` to after the last tick."""
        return displacement(self.start, self.torso[-1] if self.torso else self.start)

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """times (T,), torso poses (T, 3) and commands (T, J) as arrays."""
        return np.array(self.times), np.array(self.torso), np.array(self.commands)

    def _record(self, sim, angles, keep_command: bool, support_margin: bool) -> None:
        self.ticks += 1
        if keep_command:
            self.commands.append(angles)
        self.times.append(sim.time)
        self.torso.append(torso_pose(sim))
        self.torso_z.append(float(sim.torso().position[2]))
        self.fell = bool(sim.fallen)
        if support_margin:
            m = sim.support_margin()
            if math.isfinite(m):
                low = self.min_support_margin_m
                self.min_support_margin_m = m if low is None else min(low, m)


def run(sim, controller: Controller, ticks: int | None, until: Callable[[Episode], str | None] | None = None,
        before_tick: Callable[[int], None] | None = None, keep_commands: bool = False,
        support_margin: bool = False, episode: Episode | None = None) -> Episode:
    """Drive ``sim`` with ``controller`` for at most ``ticks`` control ticks (None: until ``until`` or a
    fall ends it); returns the ``Episode`` (see its termination rule).

    until(episode): after each tick that did not fall, a reason to end now (a string) or None.
    before_tick(k): runs before the k-th tick of this call (k from 0), before the controller's step
        (to push the robot, give the controller feedback or new goals).
    keep_commands: record the angles sent each tick. support_margin: measure ``sim.support_margin()``
        after each tick (``Episode.min_support_margin_m``).
    episode: an episode to go on recording into (its start stays), else a new one from here.
    """
    names, dt = controller.names, controller.dt
    if episode is None:
        episode = Episode(tuple(names), dt, torso_pose(sim), sim.time)
    episode.terminated = None
    k = 0
    while ticks is None or k < ticks:
        if before_tick is not None:
            before_tick(k)
        angles = controller.step()
        send(sim, names, angles, dt)
        sim.tick()
        k += 1
        episode._record(sim, angles, keep_commands, support_margin)
        if episode.fell:
            episode.terminated = "fell"
            break
        if until is not None and (reason := until(episode)):
            episode.terminated = reason
            break
    return episode


def senses(sim):
    """What the CPG walker reads from an in-process sim this tick (``nao_cpg.cpg.walker.Senses``)."""
    from nao_cpg.cpg.walker import Senses
    imu = sim.imu()
    return Senses(yaw_of_quaternion(*(float(v) for v in imu.orientation)), imu.angular_velocity, sim.fsr())


def walker_on(sim, net, feedback, start=None):
    """(controller, walker): the CPG walker of ``net`` (copied) with ``feedback`` (a ``Feedback``) on an
    in-process ``sim``, from its measured posture, fed the sim's senses each tick; ``start``: the
    inputs (a ``Drive``) it walks with from the first tick (default: the learned gait's)."""
    from nao_cpg.cpg.walker import Walker
    q = dict(zip(sim.joint_names, sim.joint_state()[0]))
    walker = Walker(net, [q[j] for j in net.joints], 1.0 / sim.control_hz, feedback, start=start,
                    hip_yaw_pitch=q["LHipYawPitch"])
    if start is not None:
        walker.target = start
    return StepController(walker.names, walker.dt, lambda: walker.step(senses(sim))), walker
