"""The CPG walker: a learned network driving the robot tick by tick with its modulation inputs and
its sensory feedback (no ROS import). What cpg_node, the calibration and the studies walk with.

``Walker(net, start_posture, dt, feedback)`` wraps ``CpgPlayer`` (from the posture into the gait),
``DriveFilter`` (the inputs, ``target``) and the feedback ``Feedback`` switches on, each fed by the
``Senses`` of the tick: the IMU yaw for the heading hold (``HeadingHold``), the gyro for the balance
reflex, the FSRs for the phase resetting at foot contact (``PhaseReset``). ``Feedback()`` (all
off) is the open-loop CPG of the thesis.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .drive import Drive, DriveFilter
from .feedback import HeadingHold, PhaseReset
from .network import HopfCpg
from .parameters import check, is_number
from .player import CpgPlayer


@dataclass(frozen=True)
class Feedback:
    """Which feedback acts, with its gains (0 = off).

    body_tau: the body rhythm's pull on each joint's phase (1/s, ``HopfCpg.form_body``).
    heading_kp, heading_ki: the heading hold's gains (turn input per rad, per rad·s).
    phase_reset: the fraction of the body phase's error at a foot contact that is corrected at once.
    balance_pitch, balance_roll: ankle pitch / roll offset per rad/s of torso pitch / roll rate.
    """

    body_tau: float = 0.0
    heading_kp: float = 0.0
    heading_ki: float = 0.2
    phase_reset: float = 0.0
    balance_pitch: float = 0.0
    balance_roll: float = 0.0

    def __post_init__(self):
        for name in ("body_tau", "heading_kp", "heading_ki", "phase_reset", "balance_pitch", "balance_roll"):
            v = getattr(self, name)
            check(is_number(v) and math.isfinite(v) and v >= 0, f"feedback {name} must be a number >= 0, got {v!r}")
        check(self.phase_reset <= 1.0, f"feedback phase_reset must be <= 1, got {self.phase_reset}")
        check(self.phase_reset == 0.0 or self.body_tau > 0,
              "feedback phase_reset acts on the body rhythm: it needs body_tau > 0")


@dataclass(frozen=True)
class Senses:
    """What the walker reads each tick: ``yaw`` (rad, from the IMU orientation), ``gyro`` (3,) the
    torso's angular velocity in its own frame (rad/s), ``fsr`` (8,) the foot forces (N, left foot's
    four first)."""
    yaw: float
    gyro: np.ndarray
    fsr: np.ndarray


class Walker:
    """``step(senses)`` gives the next tick's angles for ``net.joints`` (a copy of ``net`` walks);
    ``target`` is the inputs asked for, ``wz`` the turn rate the heading hold tracks (rad/s)."""

    def __init__(self, net: HopfCpg, start_posture, dt: float, feedback: Feedback = Feedback(),
                 settle_cycles: float = 1.0, move_s: float = 1.0, ramp_cycles: float = 2.0,
                 start: Drive | None = None):
        walker = net.copy()
        walker.body_tau = feedback.body_tau
        self.player = CpgPlayer(walker, start_posture, dt, move_s=move_s, ramp_cycles=ramp_cycles)
        self.drive = DriveFilter(1.0 / net.fundamental_hz, settle_cycles, start=start)
        self.feedback = feedback
        self.heading = HeadingHold(feedback.heading_kp, feedback.heading_ki) if feedback.heading_kp > 0 else None
        self.reset = PhaseReset(feedback.phase_reset) if feedback.phase_reset > 0 else None
        self.wz = 0.0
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
            if senses is not None and self.heading is not None:
                turn = self.heading.update(senses.yaw, self.wz, p.dt)
            self.drive.step(p.cpg, p.dt, turn)
            if senses is not None:
                self._reflexes(senses)
        return p.step()

    def _reflexes(self, senses: Senses) -> None:
        f = self.feedback
        if self.reset is not None:
            self.reset.update(self.cpg, senses.fsr, self.player.ramped_in)
        if f.balance_pitch or f.balance_roll:
            # the torso pitching forward (gyro y > 0) is caught by the ankles pitching the feet down
            # (AnklePitch +), rolling left (gyro x > 0) by the ankles rolling the soles right (−)
            for j, axis in self._ankles:
                gain, rate = (f.balance_pitch, senses.gyro[1]) if axis == "Pitch" else (f.balance_roll,
                                                                                         -senses.gyro[0])
                self.cpg.posture_offset[j] += gain * rate
