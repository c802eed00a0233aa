"""From standing into the CPG's gait: the commands a CPG sends, tick by tick (no ROS).

A learned network (``HopfCpg``, reproduction: F = 0, eqs. 3.26-3.28) would make the robot jump
from StandInit into the middle of a gait cycle. The player starts it gently instead:

1. ``move_s`` (1 s): a minimum-jerk move from the robot's posture S to the learned means c, the
   oscillators held (the gait's phase does not run yet);
2. then the oscillators run and the output's swing is faded in: q = c + s(t)·(Q − c), s a 0 -> 1
   minimum-jerk ramp over ``ramp_cycles`` (2) gait periods (Q = c + Σ αᵢ xᵢ, so this scales
   Σ αᵢ xᵢ);
3. then q = Q.

Jumping straight into the gait walks too, but a small error in the learned signal can then make the
robot fall at the start; the ramp lets it settle into the gait first.
"""
from __future__ import annotations

import numpy as np

from .network import HopfCpg


def minimum_jerk(u: float) -> float:
    """0 -> 1 with zero velocity and acceleration at both ends, u clipped to [0, 1]."""
    u = min(max(float(u), 0.0), 1.0)
    return u * u * u * (10.0 + u * (-15.0 + 6.0 * u))


class CpgPlayer:
    """``step()`` gives the next tick's angles for ``cpg.joints``. ``start_posture`` (J,) is where
    the robot is (its measured angles, or StandInit); ``period_s`` the gait period the ramp counts
    in (default: 1 / cpg.fundamental_hz). The network is advanced in place: pass a copy to keep it."""

    def __init__(self, cpg: HopfCpg, start_posture, dt: float, period_s: float | None = None,
                 move_s: float = 1.0, ramp_cycles: float = 2.0):
        if not dt > 0:
            raise ValueError(f"dt must be > 0, got {dt}")
        if move_s < 0 or ramp_cycles < 0:
            raise ValueError(f"move_s and ramp_cycles must be >= 0, got {move_s}, {ramp_cycles}")
        if period_s is None:
            if not cpg.fundamental_hz:
                raise ValueError("period_s not given and the network has no fundamental frequency")
            period_s = 1.0 / cpg.fundamental_hz
        start = np.asarray(start_posture, float)
        if start.shape != (cpg.n_joints,) or not np.isfinite(start).all():
            raise ValueError(f"start_posture must be {cpg.n_joints} finite angles, got {start!r}")
        self.cpg, self.dt, self.start = cpg, float(dt), start
        self.move_s, self.ramp_s = float(move_s), float(ramp_cycles) * float(period_s)
        self.time = 0.0

    @classmethod
    def from_sim(cls, cpg: HopfCpg, sim, **kwargs) -> "CpgPlayer":
        """A player starting from ``sim``'s measured posture (anything with NaoSim's ``joint_names``,
        ``joint_state()`` and ``control_hz``), one step per control tick."""
        q = dict(zip(sim.joint_names, sim.joint_state()[0]))
        return cls(cpg, [q[j] for j in cpg.joints], 1.0 / sim.control_hz, **kwargs)

    @property
    def ramped_in(self) -> bool:
        return self.time >= self.move_s + self.ramp_s - 1e-9

    @property
    def swing(self) -> float:
        """How much of the gait's swing the angles have now: 0 until ``move_s``, then ramped to 1."""
        if self.time <= self.move_s + 1e-9:
            return 0.0
        return minimum_jerk((self.time - self.move_s) / self.ramp_s) if self.ramp_s > 0 else 1.0

    def step(self) -> np.ndarray:
        t = self.time + self.dt
        c = self.cpg.offset
        if t <= self.move_s + 1e-9:
            q = self.start + minimum_jerk(t / self.move_s if self.move_s > 0 else 1.0) * (c - self.start)
        else:
            self.cpg.reproduce_step(self.dt)
            s = minimum_jerk((t - self.move_s) / self.ramp_s) if self.ramp_s > 0 else 1.0
            q = c + s * (self.cpg.output() - c)
        self.time = t
        return q
