"""The walk's footstep plan on the plan frame: the feet, the footsteps ahead with their timing, the
ZMP reference through them, and the re-planning when the goal changes.

The plan frame is the engine's: x forward, y left, origin between the feet where the engine started.
A foot on the plan is ``Foot`` (x, y, z lift of the sole, yaw); a ``Footstep`` swings one foot from its
start to its target between ``t_lift`` and ``t_land``. The ZMP reference sits ``zmp_offset_x`` ahead of
the support ankle and ``zmp_offset_y`` toward the other foot in single support, and moves between the
feet in double support (``ZmpReference``).
"""
from __future__ import annotations

import math

import numpy as np

from nao_cpg.walk.footsteps import (SIDES, Footstep, Pose2D, first_swing_side, mid_pose, other_side,
                                    plan_to_goal, robot_frame, side_sign, step_for_velocity)
from nao_cpg.walk.goals import Goal, MoveTo, Stop, Velocity
from nao_cpg.walk.params import WalkParameters
from nao_cpg.walk.trajectory import ZmpReference, swing_foot

Foot = tuple  # (x, y, z lift of the sole, yaw) of one foot on the plan frame


def foot_pose(foot: Foot) -> Pose2D:
    """The ground-plane pose (x, y, yaw) of a foot on the plan."""
    return Pose2D(foot[0], foot[1], foot[3])


class FootstepPlan:
    """Footsteps toward the engine's goal and the ZMP reference they make.

    ``feet`` are the feet on the ground (after the last landing), ``steps`` the footsteps not landed yet
    (the first may be in the air), ``log`` every footstep landed since ``reset``; ``zmp`` the ZMP
    reference (plan frame, engine time); ``walk_end`` the time the planned walk ends (inf for a velocity
    goal). Times are engine times (s)."""

    def __init__(self, params: WalkParameters):
        self.params = params
        half = params.foot_separation / 2
        self.home = {"L": Pose2D(0.0, half, 0.0), "R": Pose2D(0.0, -half, 0.0)}
        self.log: list[Footstep] = []
        self.reset()

    def reset(self) -> None:
        """Feet at home, nothing planned, an empty log."""
        self.log = []
        self.feet = dict(self.home)
        self.steps: list[Footstep] = []
        self.last_side = None
        self.last_land = None
        self.walk_end = 0.0
        self.zmp = ZmpReference(0.0, self.stand_zmp(self.feet))

    def start(self, t: float) -> np.ndarray:
        """Stand at ``t``: the ZMP reference held between the feet from then; returns that point."""
        point = self.stand_zmp(self.feet)
        self.zmp = ZmpReference(t, point)
        self.walk_end = t
        return point

    # ------------------------------------------------------------------ the ZMP under the feet
    def zmp_point(self, side: str, pose: Pose2D) -> np.ndarray:
        """Reference ZMP (x, y) when the ``side`` foot at ``pose`` carries the weight."""
        p = self.params
        q = pose * Pose2D(p.zmp_offset_x, -side_sign(side) * p.zmp_offset_y, 0.0)
        return np.array([q.x, q.y])

    def stand_zmp(self, feet: dict[str, Pose2D]) -> np.ndarray:
        """Reference ZMP when both feet carry the weight: midway between their single-support points."""
        return 0.5 * (self.zmp_point("L", feet["L"]) + self.zmp_point("R", feet["R"]))

    def loaded_feet(self, feet: dict[str, Foot], zmp: np.ndarray) -> dict[str, Foot]:
        """The feet with their soles commanded ``sole_sink_m`` x (planned share of the weight) below
        the ground: the loaded sole sinks that much into the (compliant) ground, so the other foot
        keeps its planned height and the load moves between the feet as the ZMP reference does."""
        d = self.params.sole_sink_m
        if d <= 0.0:
            return feet
        down = [s for s in SIDES if feet[s][2] <= 0.0]
        if len(down) == 1:
            share = {down[0]: 1.0}
        elif len(down) == 2:
            a = self.zmp_point("L", foot_pose(feet["L"]))
            b = self.zmp_point("R", foot_pose(feet["R"]))
            ab = a - b
            u = float(np.clip((zmp - b) @ ab / max(ab @ ab, 1e-12), 0.0, 1.0))
            share = {"L": u, "R": 1.0 - u}
        else:
            return feet
        return {s: (f[0], f[1], f[2] - d * share.get(s, 0.0), f[3]) for s, f in feet.items()}

    # ------------------------------------------------------------------ the feet in time
    def feet_at(self, t: float) -> dict[str, Foot]:
        """Both feet at time ``t`` according to the plan (the swing foot on its trajectory)."""
        out = {s: (f.x, f.y, 0.0, f.theta) for s, f in self.feet.items()}
        for st in self.steps:
            if t >= st.t_land:
                out[st.side] = (st.target.x, st.target.y, 0.0, st.target.theta)
                continue
            if t >= st.t_lift:
                s = (t - st.t_lift) / (st.t_land - st.t_lift)
                out[st.side] = swing_foot(st.start, st.target, s, self.params.step_height)
            break
        return out

    def robot_pose(self, t: float) -> Pose2D:
        """The robot frame at ``t``: between the feet (the swing foot where it is), mean yaw."""
        feet = self.feet_at(t)
        return mid_pose(foot_pose(feet["L"]), foot_pose(feet["R"]))

    def swing_side(self, t: float) -> str | None:
        """The foot in the air at ``t`` ('L', 'R'), None in double support."""
        return next((st.side for st in self.steps[:1] if st.t_lift <= t < st.t_land), None)

    def land(self, t: float) -> bool:
        """Put down the footsteps that have landed by ``t``; True if any did."""
        landed = False
        while self.steps and self.steps[0].t_land <= t + 1e-9:
            st = self.steps.pop(0)
            self.feet[st.side] = st.target
            self.last_side = st.side
            self.last_land = st.t_land
            self.log.append(st)
            landed = True
        return landed

    # ------------------------------------------------------------------ planning
    def replan(self, goal: Goal, now: float) -> float:
        """Keep the step in the air (if any), re-plan everything after it for ``goal`` (plan frame).
        Returns the time from which the ZMP reference was re-planned."""
        p = self.params
        feet, side, t_cut, continuing = self._keep_committed(now)
        side, plan = self._steps_toward(goal, feet, side, continuing)
        self.zmp.truncate(t_cut)
        if continuing:
            t_lift = t_cut + p.double_support_s
        else:  # hold the ZMP while the preview starts the CoM moving, then shift it to the support foot
            self.zmp.add(t_cut + p.start_lead_s, self.zmp.points[-1])
            t_lift = t_cut + p.start_lead_s + p.start_double_support_s
        for s, support, target in plan:
            self._append_step(s, support, target, t_lift, feet)
            t_lift += p.step_period_s
        if isinstance(goal, Velocity):
            self.extend_velocity(now, goal, feet, side, t_lift)
        else:
            t_end = (self.steps[-1].t_land if self.steps else t_cut) + p.end_double_support_s
            self.zmp.add(t_end, self.stand_zmp(feet))
            self.walk_end = t_end
        return t_cut

    def _keep_committed(self, now: float) -> tuple[dict[str, Pose2D], str | None, float, bool]:
        """Drop the steps not lifted by ``now``. Returns the feet after the kept ones, the next swing
        side (None if free), the time the new steps start from and whether they continue a walk."""
        old_future = [st for st in self.steps if st.t_lift > now + 1e-9]
        committed = [st for st in self.steps if st.t_lift <= now + 1e-9]
        feet = dict(self.feet)
        side = other_side(self.last_side) if self.last_side else None
        for st in committed:
            feet[st.side] = st.target
            side = other_side(st.side)
        if committed:
            t_cut, continuing = committed[-1].t_land, True
        elif old_future and self.last_land is not None and now < self.last_land + self.params.double_support_s:
            t_cut, continuing = self.last_land, True  # between two steps: the next support is known
        else:
            t_cut, continuing = now, False
        self.steps = committed
        return feet, side, t_cut, continuing

    def _steps_toward(self, goal: Goal, feet: dict[str, Pose2D], side: str | None,
                      continuing: bool) -> tuple[str | None, list[tuple[str, Pose2D, Pose2D]]]:
        """The first swing side and the steps (side, support, target) to plan for ``goal``."""
        p = self.params
        if isinstance(goal, MoveTo):
            if not continuing:
                side = first_swing_side(mid_pose(feet["L"], feet["R"]).relative(goal.pose))
            return side, plan_to_goal(feet, side, goal.pose, p)
        if isinstance(goal, Stop):
            side = side or "L"
            # the next swing foot closes beside the support foot (more steps only if out of reach)
            return side, plan_to_goal(feet, side, robot_frame(feet[other_side(side)], side, p), p)
        if not continuing:
            side = first_swing_side(Pose2D(*goal.as_tuple()))
        return side, []

    def _append_step(self, side: str, support: Pose2D, target: Pose2D, t_lift: float, feet) -> None:
        st = Footstep(side, feet[side], target, support, t_lift, t_lift + self.params.single_support_s)
        zp = self.zmp_point(other_side(side), support)
        self.zmp.add(t_lift, zp)
        self.zmp.add(st.t_land, zp)
        self.steps.append(st)
        feet[side] = target

    def extend_velocity(self, now: float, goal: Velocity, feet=None, side=None, t_lift=None) -> None:
        """Keep footsteps planned for the velocity goal far enough ahead for the preview controller
        and the multibody prediction (two horizons and two steps)."""
        p = self.params
        if feet is None:
            feet = dict(self.feet)
            for st in self.steps:
                feet[st.side] = st.target
        if self.steps:
            side = other_side(self.steps[-1].side)
            t_lift = self.steps[-1].t_land + p.double_support_s
        horizon = now + 2 * (p.preview_s + p.step_period_s)
        velocity = goal.as_tuple()
        while t_lift <= horizon:
            support = feet[other_side(side)]
            target = step_for_velocity(support, side, velocity, p)
            self._append_step(side, support, target, t_lift, feet)
            side = other_side(side)
            t_lift += p.step_period_s
        self.walk_end = math.inf
