"""The walk's arm swing: ShoulderPitch opposite to the legs, the elbow bending as its arm comes forward."""
from __future__ import annotations

import math

import numpy as np

from nao_cpg import model
from nao_cpg.walk.params import WalkParameters
from nao_cpg.walk.plan import Foot


class ArmSwing:
    """The left arm forward when the right foot leads, and the other way round. The foot lead goes
    through a critically damped second-order filter first: it moves only while a foot swings, and a
    pendulum-like arm keeps swinging through double support instead of stopping with the feet.

    ``names``: the joint order of the angles ``swing`` changes; ``dt``: the control period (s)."""

    def __init__(self, params: WalkParameters, names: list[str], dt: float):
        self.params = params
        self.dt = dt
        self._index = {n: i for i, n in enumerate(names)}
        self._stand_init = model.posture("StandInit")
        self.reset()

    def reset(self) -> None:
        """Arms at rest: no filtered lead."""
        self._lead = np.zeros(2)  # filtered foot lead (m) and its rate (m/s)

    def swing(self, q: np.ndarray, feet: dict[str, Foot], torso_yaw: float) -> np.ndarray:
        """``q`` with the shoulders and elbows of this tick, for the feet on the plan and the torso's yaw."""
        p = self.params
        c, s = math.cos(torso_yaw), math.sin(torso_yaw)
        lead = {k: c * f[0] + s * f[1] for k, f in feet.items()}
        w = 2.0 * math.pi * p.arm_swing_filter_hz
        d, rate = self._lead
        rate += self.dt * (w * w * (lead["R"] - lead["L"] - d) - 2.0 * w * rate)  # semi-implicit Euler
        d += self.dt * rate
        self._lead = np.array([d, rate])
        q = q.copy()
        for side, sign in (("L", -1.0), ("R", 1.0)):
            swing = sign * p.arm_swing_rad_per_m * d  # < 0: this arm forward
            q[self._index[f"{side}ShoulderPitch"]] = self._stand_init[f"{side}ShoulderPitch"] + swing
            # ElbowRoll bends towards negative (left) / positive (right) angles
            bend = p.elbow_swing_ratio * min(swing, 0.0)
            q[self._index[f"{side}ElbowRoll"]] = self._stand_init[f"{side}ElbowRoll"] - sign * bend
        return q
