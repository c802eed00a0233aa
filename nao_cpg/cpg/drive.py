"""The CPG walker's modulation inputs: a few named signals that reshape the learned gait while the
oscillators keep running (no ROS import).

``Drive`` names them: the cadence (a scale on every ω), the swing amplitude of three joint groups,
two posture offsets and a turning input; ``Drive()``, every input neutral, is the learned gait (the
thesis' CPG). ``DriveFilter`` moves the inputs a network runs with towards the ones asked for through a
critically damped second-order filter, so that the joint angles and their velocities stay continuous
whatever the command does (a step of the command settles to 2 % in ``settle_cycles`` gait periods,
at least one). How far each input can go without a fall, as measured: docs/cpg.md, "The walker's inputs".

Turning drives LHipYawPitch, the joint the thesis' CPG leaves out (NAO's two hip yaw-pitch joints
are one motor, RHipYawPitch copies it): the hips open during one leg's swing, so that the foot lands
turned, and close during the other's, which brings the body round onto it (``hip_yaw_pitch``).
"""
from __future__ import annotations

import math
from dataclasses import astuple, dataclass, fields, replace

import numpy as np

from .network import HopfCpg
from ..fields import bounded, bounds_of, check, check_bounded, is_number

SAGITTAL = ("HipPitch", "KneePitch", "AnklePitch")
LATERAL = ("HipRoll", "AnkleRoll")
ARMS = ("ShoulderPitch", "ShoulderRoll", "ElbowYaw", "ElbowRoll")


@dataclass(frozen=True)
class Drive:
    """The modulation inputs; each is checked against its bounds (``RANGES``; ValueError naming it).

    cadence: × every oscillator's ω (the steps per second), 1 = the learned pace.
    sagittal, lateral, arms: × the swing (Q − c) of the sagittal leg joints (hip, knee and ankle
        pitch), of the lateral ones (hip and ankle roll) and of the arms.
    lean_rad: added to both HipPitch (negative HipPitch bends the hip forward, so lean_rad > 0 leans
        the torso back, < 0 forward).
    width_rad: the legs apart (LHipRoll + w, RHipRoll − w), the ankle rolls opposite so the soles stay
        parallel to the ground.
    turn: how far the hips open (rad of LHipYawPitch, ``hip_yaw_pitch``) in each gait cycle; > 0 turns
        left, < 0 right.
    balance: × the gains of the walker's balance reflexes (``Feedback.balance_pitch``, ``balance_roll``),
        1 = as set: a faster gait wants a softer reflex (docs/cpg.md, "The fast gait"); no effect on a
        walker without them.
    """

    # what each input accepts (the filter and the network stay well defined over these; how far the
    # robot walks without a fall is narrower: docs/cpg.md)
    cadence: float = bounded(1.0, 0.5, 1.6)
    sagittal: float = bounded(1.0, 0.0, 2.0)
    lateral: float = bounded(1.0, 0.0, 2.0)
    arms: float = bounded(1.0, 0.0, 2.0)
    lean_rad: float = bounded(0.0, -0.3, 0.3)
    width_rad: float = bounded(0.0, -0.1, 0.2)
    turn: float = bounded(0.0, -0.4, 0.4)
    balance: float = bounded(1.0, 0.0, 2.0)

    def __post_init__(self):
        check_bounded(self)

    @property
    def neutral(self) -> bool:
        return self == Drive()


#: (low, high) of each input
RANGES = {name: (b.low, b.high) for name, b in bounds_of(Drive).items()}
SMOOTH_ABS_RAD = 0.01  # |turn| smoothed below this, so the hips' mean moves without a kink through 0


def hip_yaw_pitch(turn: float, knee_phase: float) -> float:
    """LHipYawPitch (rad, about the posture's) for the turn input ``turn`` at ``knee_phase``, the
    phase of the left knee's swing (0 when it bends most, the middle of the left leg's swing).

    Negative LHipYawPitch opens both hips. Turning left, they open during the left leg's swing (the
    left foot lands turned left) and close during the right leg's (which turns the body onto it):
    −(|turn| + turn·sin(knee_phase)) / 2, 0 at the end of the right swing, −turn at the end of the
    left one; turning right the same half a cycle later."""
    size = math.hypot(turn, SMOOTH_ABS_RAD) - SMOOTH_ABS_RAD  # 0 at turn 0, exactly
    return -0.5 * (size + turn * math.sin(knee_phase))


def _side_joint(joints: tuple[str, ...], side: str, part: str) -> int | None:
    name = side + part
    return joints.index(name) if name in joints else None


def joint_inputs(drive: Drive, joints: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """(amplitude (J,), posture offset (J,) rad) that ``drive`` gives the network's ``joints``."""
    amplitude, offset = np.ones(len(joints)), np.zeros(len(joints))
    for side, roll_sign in (("L", 1.0), ("R", -1.0)):
        for part in SAGITTAL:
            if (j := _side_joint(joints, side, part)) is not None:
                amplitude[j] = drive.sagittal
        for part in LATERAL:
            if (j := _side_joint(joints, side, part)) is not None:
                amplitude[j] = drive.lateral
        for part in ARMS:
            if (j := _side_joint(joints, side, part)) is not None:
                amplitude[j] = drive.arms
        if (j := _side_joint(joints, side, "HipPitch")) is not None:
            offset[j] += drive.lean_rad
        if (j := _side_joint(joints, side, "HipRoll")) is not None:
            offset[j] += roll_sign * drive.width_rad
        if (j := _side_joint(joints, side, "AnkleRoll")) is not None:
            offset[j] -= roll_sign * drive.width_rad
    return amplitude, offset


def critically_damped(value, rate, goal, omega: float, dt: float):
    """(value, rate) after ``dt`` of x'' = ω²(goal − x) − 2ωx', discretised exactly (stable at any dt);
    numpy arrays or floats. At the goal (within 1e-12, at rest) it stays there exactly."""
    value, rate, goal = np.asarray(value, float), np.asarray(rate, float), np.asarray(goal, float)
    if (value == goal).all() and not rate.any():
        return value, rate
    e, de = value - goal, rate
    decay = math.exp(-omega * dt)
    value = goal + (e + (de + omega * e) * dt) * decay
    rate = (de - omega * (de + omega * e) * dt) * decay
    if np.abs(value - goal).max() < 1e-12 and np.abs(rate).max() < 1e-12:
        return goal.copy(), np.zeros_like(goal)
    return value, rate


class DriveFilter:
    """Moves a network's modulation inputs towards ``target`` (a ``Drive``) tick by tick:
    x'' = ω²(target − x) − 2ωx' per input (critically damped), ω such that a step settles to 2 % in
    ``settle_cycles`` periods of ``period_s``. ``step(net, dt)`` advances the filter by ``dt`` and
    sets ``net.cadence``, ``net.amplitude`` and ``net.posture_offset``."""

    SETTLE_2PC = 5.834  # ω·t at which a critically damped step response is within 2 % of its target

    def __init__(self, period_s: float, settle_cycles: float = 1.0, start: Drive | None = None):
        check(is_number(period_s) and period_s > 0, f"period_s must be > 0, got {period_s!r}")
        check(is_number(settle_cycles) and settle_cycles >= 1.0,
              f"settle_cycles must be >= 1 (a change ramps over at least one cycle), got {settle_cycles!r}")
        self.omega = self.SETTLE_2PC / (float(settle_cycles) * float(period_s))
        self.target = start or Drive()
        self.value = np.array(astuple(self.target), float)
        self.rate = np.zeros_like(self.value)
        self._goal: tuple[Drive, np.ndarray] | None = None  # the target as an array
        self._last: tuple | None = None  # (value, joints, the Drive, amplitude, posture offset)

    @property
    def current(self) -> Drive:
        """The inputs as they are now (clipped into ``RANGES``)."""
        return Drive(*(min(max(v, RANGES[f.name][0]), RANGES[f.name][1])
                       for v, f in zip(self.value, fields(Drive))))

    def step(self, net: HopfCpg, dt: float, turn_offset: float = 0.0) -> Drive:
        """``turn_offset``: feedback added to the turn input as it is now (``nao_cpg.cpg.feedback``).
        The inputs the network runs with from now on (the turn input acts through ``hip_yaw_pitch``)."""
        if self._goal is None or self._goal[0] is not self.target:
            self._goal = self.target, np.array(astuple(self.target), float)
        self.value, self.rate = critically_damped(self.value, self.rate, self._goal[1], self.omega, dt)
        last = self._last
        if last is not None and last[1] is net.joints and np.array_equal(last[0], self.value):
            current, amplitude, offset = last[2:]  # settled: what the last tick gave (~10 % of cpg_node's time)
        else:
            current = self.current
            amplitude, offset = joint_inputs(current, net.joints)  # (the turn input acts through the hips)
            self._last = (self.value.copy(), net.joints, current, amplitude, offset)
        d = current
        if turn_offset:
            low, high = RANGES["turn"]
            d = replace(d, turn=min(max(d.turn + turn_offset, low), high))
        net.cadence = d.cadence
        net.amplitude, net.posture_offset = amplitude.copy(), offset.copy()  # the walker's reflexes add to it
        return d
