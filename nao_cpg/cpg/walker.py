"""The CPG walker: a learned network driving the robot tick by tick with its modulation inputs and
its sensory feedback (no ROS import). What cpg_node, the calibration and the studies walk with.

``Walker(net, start_posture, dt, feedback)`` wraps ``CpgPlayer`` (from the posture into the gait),
``DriveFilter`` (the inputs, ``target``) and the feedback ``Feedback`` switches on, each fed by the
``Senses`` of the tick: the IMU yaw for the heading hold (``HeadingHold``), the gyro for the balance
reflex, the FSRs for the phase resetting at foot contact (``PhaseReset``). ``Feedback()`` (all
off) is the open-loop CPG of the thesis.

The walker drives LHipYawPitch too (``names``, the network's joints and it) when the network has the
left knee to time it by: the turn input opens and closes the hips in step with the knee's swing
(``nao_cpg.cpg.drive.hip_yaw_pitch``); the joint holds its posture while the turn input is 0.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..fields import bounded, check, check_bounded
from .drive import Drive, DriveFilter, critically_damped, hip_yaw_pitch
from .feedback import HeadingHold, NominalGyro, PhaseReset
from .network import HopfCpg
from .player import CpgPlayer


@dataclass(frozen=True)
class Feedback:
    """Which feedback acts, with its gains (0 = off).

    body_tau: the body rhythm's pull on each joint's phase (1/s, ``HopfCpg.form_body``); on (> 0), every
        oscillator runs at a whole multiple of the body's frequency (``HopfCpg.whole_harmonics``).
    heading_kp, heading_ki: the heading hold's gains (turn input per rad, per rad·s).
    phase_reset: the fraction of the body phase's error at a foot contact that is corrected at once.
    balance_pitch, balance_roll: ankle pitch / roll offset per rad/s of torso pitch / roll rate beyond
        the gait's own at that phase of its cycle (``NominalGyro``).
    """

    body_tau: float = bounded(0.0, 0.0)
    heading_kp: float = bounded(0.0, 0.0)
    heading_ki: float = bounded(0.2, 0.0)
    phase_reset: float = bounded(0.0, 0.0, 1.0)
    balance_pitch: float = bounded(0.0, 0.0)
    balance_roll: float = bounded(0.0, 0.0)

    def __post_init__(self):
        check_bounded(self, "feedback ")
        check(self.phase_reset == 0.0 or self.body_tau > 0,
              "feedback phase_reset acts on the body rhythm: it needs body_tau > 0")

    @property
    def senses(self) -> tuple[str, ...]:
        """What this feedback reads: ``imu`` (the heading hold, the balance reflexes; ``Senses`` carries
        it with any other), ``fsr`` (phase resetting); none for the open-loop CPG and the body rhythm alone."""
        fsr = self.phase_reset > 0
        imu = fsr or self.heading_kp > 0 or self.balance_pitch > 0 or self.balance_roll > 0
        return ("imu",) * imu + ("fsr",) * fsr


#: the steered walker's feedback (``nao-cpg walk --course``, the studies' ``walker`` gait): one body
#: rhythm, the heading held from the IMU, the ankles' pitch reflex (docs/cpg.md, "Feedback off and on")
STEERED = Feedback(body_tau=4.0, heading_kp=1.0, balance_pitch=0.05)


@dataclass(frozen=True)
class Senses:
    """What the walker reads each tick: ``yaw`` (rad, from the IMU orientation), ``gyro`` (3,) the
    torso's angular velocity in its own frame (rad/s), ``fsr`` (8,) the foot forces (N, left foot's
    four first; None where the feedback does not read them: ``Feedback.senses``); ``age_s``: how long
    before the tick being planned they were measured (a controller that runs ahead of the sim)."""
    yaw: float
    gyro: np.ndarray
    fsr: np.ndarray | None
    age_s: float = 0.0


HIP_YAW_PITCH = "LHipYawPitch"
KNEE = "LKneePitch"


def walker_joints(joints) -> tuple[str, ...]:
    """The joints a walker of a network of ``joints`` commands: they, and LHipYawPitch to turn with
    where the left knee is there to time it."""
    steers = KNEE in joints and HIP_YAW_PITCH not in joints
    return tuple(joints) + ((HIP_YAW_PITCH,) if steers else ())


def knee_swing_phase(net: HopfCpg, dt: float) -> float:
    """θ₀ of ``net``'s left knee at which its fundamental swing bends the knee most (rad): one cycle of
    an unmodulated copy reproduced, the knee's angle fitted by c + a·cos θ₀ + b·sin θ₀."""
    c = net.copy()
    c.cadence, c.body_tau = 1.0, 0.0
    c.amplitude, c.posture_offset = np.ones(c.n_joints), np.zeros(c.n_joints)
    k = c.joints.index(KNEE)
    theta, knee = [], []
    for _ in range(max(8, int(round(1.0 / (net.fundamental_hz * dt))))):
        c.reproduce_step(dt)
        theta.append(float(c.theta0[k]))
        knee.append(float(c.output()[k]))
    theta = np.asarray(theta)
    _, a, b = np.linalg.lstsq(np.c_[np.ones_like(theta), np.cos(theta), np.sin(theta)], knee, rcond=None)[0]
    return math.atan2(b, a)


class Walker:
    """``step(senses)`` gives the next tick's angles for ``names`` (a copy of ``net`` walks); ``target``
    is the inputs asked for, ``wz`` the turn rate the heading hold tracks (rad/s). ``hip_yaw_pitch``:
    the posture's LHipYawPitch, about which the turning moves it (the measured angle)."""

    def __init__(self, net: HopfCpg, start_posture, dt: float, feedback: Feedback = Feedback(),
                 settle_cycles: float = 1.0, move_s: float = 1.0, ramp_cycles: float = 2.0,
                 start: Drive | None = None, hip_yaw_pitch: float = 0.0):
        self.names = walker_joints(net.joints)
        steers = len(self.names) > net.n_joints
        self._knee = (net.joints.index(KNEE), knee_swing_phase(net, dt)) if steers else None
        self._hips = float(hip_yaw_pitch)
        self._turn = 0.0  # the turn input the hips move with (the filtered target + the heading hold)
        self._balance = 1.0  # the balance input the reflexes' gains are scaled by (filtered)
        walker = net.copy()
        walker.body_tau = feedback.body_tau
        if feedback.body_tau > 0:
            walker.whole_harmonics()
        self.player = CpgPlayer(walker, start_posture, dt, move_s=move_s, ramp_cycles=ramp_cycles)
        self.drive = DriveFilter(1.0 / net.fundamental_hz, settle_cycles, start=start)
        self.feedback = feedback
        cycle = max(1, int(round(1.0 / (net.fundamental_hz * dt))))
        self.heading = HeadingHold(feedback.heading_kp, feedback.heading_ki, window=cycle) \
            if feedback.heading_kp > 0 else None
        self.reset = PhaseReset(feedback.phase_reset) if feedback.phase_reset > 0 else None
        self.wz = 0.0
        self._wz = np.zeros(2)  # wz as the turn input follows it (the drive filter's ramp): value, rate
        self.nominal = NominalGyro(cycle) if feedback.balance_pitch or feedback.balance_roll else None
        joints = walker.joints
        self._ankles = [(joints.index(f"{s}Ankle{a}"), a) for s in "LR" for a in ("Pitch", "Roll")
                        if f"{s}Ankle{a}" in joints]

    @property
    def cpg(self) -> HopfCpg:
        return self.player.cpg

    @property
    def dt(self) -> float:
        return self.player.dt

    @property
    def target(self) -> Drive:
        return self.drive.target

    @target.setter
    def target(self, drive: Drive) -> None:
        self.drive.target = drive

    def step(self, senses: Senses | None = None) -> np.ndarray:
        p = self.player
        if p.time >= p.move_s:
            turn = 0.0
            value, rate = critically_damped(self._wz[0], self._wz[1], self.wz, self.drive.omega, p.dt)
            self._wz = np.array([value, rate])
            if senses is not None and self.heading is not None:
                if self.target.sagittal > 0 or self.wz != 0:
                    turn = self.heading.update(senses.yaw, self.wz, p.dt, rate=float(value),
                                               age=round(senses.age_s / p.dt))
                else:  # asked to stand: no turning on the spot; the heading held from where it stops
                    self.heading.reset(senses.yaw)
            now = self.drive.step(p.cpg, p.dt, turn)
            self._turn, self._balance = now.turn, now.balance
            if senses is not None:
                self._reflexes(senses)
        q = p.step()
        return q if self._knee is None else np.append(q, self.hip_angle())

    def hip_angle(self) -> float:
        """LHipYawPitch now (rad): the posture's, moved by the turn input in step with the left knee."""
        knee, phase = self._knee
        return self._hips + self.player.swing * hip_yaw_pitch(self._turn, float(self.cpg.theta0[knee]) - phase)

    def output(self) -> np.ndarray:
        """The network's output for ``names`` (the hips' angle where the walker drives them)."""
        q = self.cpg.output()
        return q if self._knee is None else np.append(q, self.hip_angle())

    def _reflexes(self, senses: Senses) -> None:
        f = self.feedback
        if self.reset is not None:
            self.reset.update(self.cpg, senses.fsr, self.player.ramped_in)
        if self.nominal is not None and self._knee is not None and self.player.ramped_in:
            knee, phase = self._knee
            # the gyro at the gait's phase when it was measured (senses ``age_s`` old: a controller ahead of the sim)
            lag = float(self.cpg.omega[knee, 0]) * self.cpg.cadence * senses.age_s
            deviation = self.nominal.deviation(float(self.cpg.theta0[knee]) - phase - lag, senses.gyro)
            if deviation is None:
                return
            # the torso pitching forward (gyro y > 0) is caught by the ankles pitching the feet down
            # (AnklePitch +), rolling left (gyro x > 0) by the ankles rolling the soles right (−)
            for j, axis in self._ankles:
                gain, rate = (f.balance_pitch, deviation[1]) if axis == "Pitch" else (f.balance_roll, -deviation[0])
                self.cpg.posture_offset[j] += self._balance * gain * rate
