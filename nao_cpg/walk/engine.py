"""The reference walking engine: ALMotion.moveTo / move for the simulated NAO (pure numpy/scipy).

``WalkEngine`` holds the phases, the commands and the tick; its parts: the footstep plan and its ZMP
reference (``plan``), the posture solve (``posture``), the multibody ZMP correction (``multibody``), the
arm swing (``arms``) and the odometry feedback (``feedback``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from nao_cpg import model
from nao_cpg.geometry import wrap_angle
from nao_cpg.walk.arms import ArmSwing
from nao_cpg.walk.feedback import OdometryFeedback
from nao_cpg.walk.footsteps import Footstep, Pose2D, other_side
from nao_cpg.walk.goals import Goal, MoveTo, Stop, Velocity
from nao_cpg.walk.multibody import ZmpCorrection
from nao_cpg.walk.params import WalkParameters
from nao_cpg.walk.plan import FootstepPlan
from nao_cpg.walk.posture import PostureSolver
from nao_cpg.walk.preview import PreviewController
from nao_cpg.walk.trajectory import minimum_jerk


@dataclass(frozen=True)
class WalkState:
    """What the engine commanded for one tick, in the plan frame (x forward, y left, origin between
    the feet where the engine started, z up from the ground).

    ``time`` engine time (s) the posture is for; ``com`` preview-control CoM (x, y) (m); ``zmp_ref``
    reference ZMP (x, y) (m); ``zmp_correction`` the multibody correction subtracted from it for the
    cart-table (m); ``torso`` commanded torso (x, y, z, yaw); ``feet`` {side: (x, y, z, yaw)} of the
    ankles' ground projections (z = lift of the sole); ``support`` 'L', 'R' or 'both'."""

    time: float
    com: np.ndarray
    zmp_ref: np.ndarray
    zmp_correction: np.ndarray
    torso: tuple
    feet: dict
    support: str


class WalkEngine:
    """ALMotion-like walk for the NAO H25 V4: ZMP preview control of a linear inverted pendulum,
    NAOqi-style footstep planning, closed-form leg IK. No ROS, no physics: it turns goals into joint
    angles, one control tick at a time.

    Use::

        engine = WalkEngine()                      # holds StandInit
        engine.move_to(1.0, 0.0, 0.0)              # like ALMotion.moveTo (relative to the robot)
        while engine.walking:
            angles = engine.step()                 # 26 angles, NAOqi "Body" order (engine.names)
            sim.follow_trajectory(engine.names, [engine.dt], [angles]); sim.tick()

    Commands (non-blocking; each one replaces the active goal; a step in the air is finished)
        ``move_to(x, y, theta)``: walk to the pose (m, m, rad; theta in [-pi, pi]) relative to the
        current robot frame (between the feet, mean yaw of the feet); end with the feet together.
        ``move(vx, vy, wz)``: walk at a velocity (m/s, m/s, rad/s, robot frame) until told otherwise,
        clamped to what the step limits allow (``WalkParameters.max_velocity``); all zero = ``stop()``.
        ``stop()``: finish the step in the air, bring the feet together, stand.
        ``move_init()``: go to the walk posture (also done before the first walk).

    Every tick
        ``step()`` advances the engine one control period and returns the joint angles (rad, array in
        ``names`` order) for the end of that period; ``next_angles()`` the same as a dict.
        ``state`` is the last ``WalkState`` (CoM, ZMP reference, torso, feet).

    Phases: 'idle' (holding ``initial_angles``) -> 'init' (``move_init_s`` of minimum-jerk joint
    interpolation to the walk posture, like ALMotion.moveInit) -> 'ready' (walk posture; walking
    whenever footsteps are planned). ``walking`` is true from a command until the robot stands with
    the feet together and the CoM has settled over them.

    How a posture is made: the preview controller (cart-table, Kajita 2003) gives the CoM x/y for a ZMP
    reference that sits under the support foot and moves between the feet in double support. The torso
    is upright at ``torso_height``, its yaw midway between the feet; each tick its x/y is corrected
    (``com_iterations``) so that the whole-body CoM of the commanded posture (the facts' masses) equals
    the preview CoM; the legs come from the closed-form IK. With ``multibody_correction`` (default),
    the ZMP the whole multibody robot would produce along the plan (swing leg accelerations included)
    is predicted one step period at a time, one preview horizon ahead, and the difference to the
    cart-table's ZMP is subtracted from the reference the cart-table tracks (Kajita's two-stage preview
    control): without it the swing leg moves the real ZMP by up to ~2 cm and this soft-contact pybullet
    NAO falls within a few steps. Each sole is commanded ``sole_sink_m`` x its planned share of the
    weight below the ground (the compliant contact lets a loaded sole sink), so that the swing foot
    lands on time. Head, hands and (unless ``arm_swing``) arms hold StandInit.

    Feedback (optional; off by default, so that the commanded angles are a pure function of the
    commands and replay open loop): ``observe_torso(x, y, yaw)`` gives the measured torso pose in a
    fixed world frame (e.g. the sim's odometry). With ``odometry_feedback=True``, a ``move_to`` goal is
    fixed in that world frame and, each time a foot lands, the remaining footsteps are re-planned toward
    it from where the robot really is (course correction of slip and drift). Nothing else is fed back.

    Parameters
    ----------
    params : WalkParameters
        Gait parameters (NAOqi names and defaults; see its docstring).
    control_hz : float
        Control rate (100): ``step()`` is called at this rate.
    initial_angles : dict
        Posture the robot is in when the engine starts (StandInit).
    odometry_feedback : bool
        Re-plan ``move_to`` footsteps from ``observe_torso`` measurements (False).
    feedback_deadband_m, feedback_deadband_rad : float
        With ``odometry_feedback``, the footsteps are re-planned only when the goal seen from the
        measured pose has moved more than this (0.02 m, 0.035 rad): the torso's sway differs from the
        plan's by ~1 cm, which is not worth a step.
    """

    def __init__(self, params: WalkParameters | None = None, control_hz: float = 100.0,
                 initial_angles: dict[str, float] | None = None, odometry_feedback: bool = False,
                 feedback_deadband_m: float = 0.02, feedback_deadband_rad: float = 0.035):
        self.params = p = params or WalkParameters()
        if not control_hz > 0:
            raise ValueError(f"control_hz must be positive, got {control_hz}")
        self.control_hz = float(control_hz)
        self.dt = 1.0 / self.control_hz
        self.names = model.joint_names()
        self._lower, self._upper, _, _ = model.limits_arrays(self.names)
        self._initial = self._posture_from(initial_angles)
        self.feedback = OdometryFeedback(odometry_feedback, feedback_deadband_m, feedback_deadband_rad)
        self._plan = FootstepPlan(p)
        ready_point = self._plan.stand_zmp(self._plan.home)
        home = self._plan.loaded_feet({s: (f.x, f.y, 0.0, f.theta) for s, f in self._plan.home.items()},
                                      ready_point)
        self._solver = PostureSolver(self.names, p, home, ready_point)
        ready = self._solver.solve(home, ready_point, np.zeros(2), iterations=20)
        self._ready_angles = ready.angles
        self._ready_offset = ready.offset
        self._ready_torso = ready.torso
        self.com_height = float(p.com_height if p.com_height is not None else ready.com[2])
        self.preview = PreviewController(self.dt, self.com_height, p.preview_s, p.qe, 0.0, p.r)
        self._correction = ZmpCorrection(self.dt, self.preview, self._solver, self.com_height)
        self._arms = ArmSwing(p, self.names, self.dt)
        self._reset_walk_state()

    def _posture_from(self, angles: dict[str, float] | None) -> np.ndarray:
        """StandInit with ``angles`` (joint name -> rad) in place of its own, in ``names`` order."""
        start = dict(model.posture("StandInit"))
        if angles is not None:
            unknown = set(angles) - set(self.names)
            if unknown:
                raise ValueError(f"unknown joint names in initial_angles: {sorted(unknown)}")
            start.update(angles)
        return np.array([start[n] for n in self.names], float)

    def _reset_walk_state(self) -> None:
        self.time = 0.0
        self._phase = "idle"
        self._angles = self._initial.copy()
        self._pending: Goal | None = None  # a command waiting for the walk posture
        self._goal: Goal | None = None  # the active goal (MoveTo in the plan frame)
        self.feedback.reset()
        self._plan.reset()
        self._offset = self._ready_offset.copy()  # torso x/y minus the CoM target of the last posture
        self._torso_pose = self._ready_torso
        self._arms.reset()
        self._solver.set_upper_body()  # the arms back in StandInit (the swing moves them)
        self._correction.reset()
        self.state: WalkState | None = None

    # ------------------------------------------------------------------ public API
    def reset(self, angles: dict[str, float] | None = None) -> None:
        """Forget any walk: idle, feet at home, the joints at ``angles`` (the measured posture;
        joints not given: StandInit), for when the robot was put somewhere else (a sim reset, another
        controller). The next command starts with moveInit from there."""
        self._initial = self._posture_from(angles)
        self._reset_walk_state()

    @property
    def walking(self) -> bool:
        if self._phase == "init" or self._pending is not None:
            return True
        if self._phase != "ready":
            return False
        if self._plan.steps or self.time < self._plan.walk_end - 1e-9:
            return True
        c = self.preview.state
        settled = (np.linalg.norm(c[0] - self._plan.zmp(np.array([self.time]))[0]) < 1e-3
                   and np.linalg.norm(c[1]) < 5e-3)
        return not settled and self.time < self._plan.walk_end + 1.0

    @property
    def phase(self) -> str:
        """'idle', 'init' or 'ready' (see the class docstring)."""
        return self._phase

    @property
    def ready_angles(self) -> dict[str, float]:
        """The walk posture (26 joints)."""
        return dict(zip(self.names, self._ready_angles.tolist()))

    @property
    def angles(self) -> np.ndarray:
        """The last commanded angles (``names`` order)."""
        return self._angles.copy()

    @property
    def steps(self) -> list[Footstep]:
        """The planned footsteps not landed yet (the first may be in the air)."""
        return list(self._plan.steps)

    @property
    def footstep_log(self) -> list[Footstep]:
        """The footsteps landed since the engine started or was reset, in order."""
        return self._plan.log

    def move_init(self) -> None:
        """Go to the walk posture (ALMotion.moveInit), non-blocking; nothing if already there."""
        if self._phase == "idle":
            self._phase = "init"
            self._init_t0 = self.time
            self._init_from = self._angles.copy()

    def move_to(self, x: float, y: float, theta: float) -> None:
        """Walk to (x, y, theta) relative to the current robot frame; replaces the active goal."""
        if not all(math.isfinite(v) for v in (x, y, theta)):
            raise ValueError(f"move_to needs finite numbers, got {(x, y, theta)}")
        self._command(MoveTo(Pose2D(float(x), float(y), wrap_angle(float(theta)))))

    def move(self, vx: float, vy: float, wz: float) -> None:
        """Walk at (vx, vy, wz) (m/s, m/s, rad/s) in the robot frame until another command; clamped to
        the step limits. All zero stops like ``stop()``."""
        if not all(math.isfinite(v) for v in (vx, vy, wz)):
            raise ValueError(f"move needs finite numbers, got {(vx, vy, wz)}")
        if vx == 0.0 and vy == 0.0 and wz == 0.0:
            self.stop()
            return
        mx, my, mw = self.params.max_velocity()
        bx = self.params.min_step_x / self.params.step_period_s
        self._command(Velocity(min(max(vx, bx), mx), min(max(vy, -my), my), min(max(wz, -mw), mw)))

    def stop(self) -> None:
        """Finish the step in the air, bring the feet together and stand (ALMotion.stopMove)."""
        if self._phase == "idle" and self._pending is None:
            return
        self._command(Stop())

    def observe_torso(self, x: float, y: float, yaw: float, t: float | None = None) -> None:
        """Measured torso pose (m, m, rad) in a fixed world frame; used only with ``odometry_feedback``.
        ``t``: the engine time it was measured at, compared with the torso the engine planned for
        that time (a controller running ahead of the robot, ``nao_cpg.nodes.ahead``); None: now."""
        self.feedback.observe(x, y, yaw, t)

    def robot_pose(self) -> Pose2D:
        """The robot frame now (plan frame): between the feet (the swing foot where it is), mean yaw."""
        return self._plan.robot_pose(self.time)

    def next_angles(self) -> dict[str, float]:
        """``step()`` as a dict {joint name: angle}."""
        return dict(zip(self.names, self.step().tolist()))

    def step(self) -> np.ndarray:
        """Advance one control period; the joint angles (rad, ``names`` order) to reach at its end."""
        t = self.time + self.dt
        if self._phase == "idle":
            q = self._angles
        elif self._phase == "init":
            s = (t - self._init_t0) / self.params.move_init_s
            q = self._init_from + float(minimum_jerk(s)) * (self._ready_angles - self._init_from)
            if s >= 1.0 - 1e-9:
                q = self._ready_angles.copy()
                self._enter_ready(t)
        else:
            q = self._walk_tick(t)
        self.time = t
        self._angles = np.clip(q, self._lower, self._upper)
        return self._angles.copy()

    # ------------------------------------------------------------------ commands
    def _enter_ready(self, t: float) -> None:
        self._phase = "ready"
        self.preview.reset(self._plan.start(t))
        self._offset = self._ready_offset.copy()
        self._torso_pose = self._ready_torso
        self._correction.until = t
        pending, self._pending = self._pending, None
        if pending is not None:
            self._apply(pending, t)

    def _command(self, goal: Goal) -> None:
        if self._phase != "ready":
            self._pending = goal
            self.move_init()
            return
        self._apply(goal, self.time)

    def _apply(self, goal: Goal, now: float) -> None:
        self.feedback.goal_world = None
        if isinstance(goal, MoveTo):
            plan_goal = self.robot_pose() * goal.pose
            self.feedback.fix_goal(plan_goal, self._torso_pose)
            self._goal = MoveTo(plan_goal)
        elif isinstance(goal, Velocity):
            if self._goal == goal:
                return
            self._goal = goal
        else:
            self._goal = goal
        self._replan(now)

    def _replan(self, now: float) -> None:
        """Re-plan the footsteps after the one in the air for the active goal."""
        t_cut = self._plan.replan(self._goal, now)
        # the next 3 ticks do not change (step in the air, or double support, or a held ZMP): keep
        # their correction, so that the new one starts from predicted ticks only
        self._correction.cut(max(t_cut, now + 3 * self.dt))

    # ------------------------------------------------------------------ one tick of walking
    def _walk_tick(self, t: float) -> np.ndarray:
        """Posture for time ``t`` (the end of this tick)."""
        now = t - self.dt
        landed = self._plan.land(t)
        if isinstance(self._goal, Velocity):
            self._plan.extend_velocity(t, self._goal)
        elif landed and self._plan.steps and isinstance(self._goal, MoveTo):
            goal = self.feedback.corrected_goal(self._goal.pose, self._torso_pose)
            if goal is not None:
                self._goal = MoveTo(goal)
                self._replan(t)
        self._correction.extend(now, self._plan, self._offset)
        ticks = now + self.dt * np.arange(self.preview.n_preview + 1)  # k, k+1, ..., k+N
        refs = self._plan.zmp(ticks)
        corr = self._correction.values(ticks)
        cart_refs = refs - corr
        com = self.preview.update(cart_refs[1:], cart_refs[0])
        feet = self._plan.loaded_feet(self._plan.feet_at(t), refs[1])
        post = self._solver.solve(feet, com, self._offset)
        self._offset = post.offset
        self._torso_pose = post.torso
        self.feedback.record(t, post.torso)
        q = post.angles
        if self.params.arm_swing:
            q = self._arms.swing(q, feet, post.torso[3])
            self._solver.follow_upper_body(q)
        swing = self._plan.swing_side(t)
        self.state = WalkState(t, com.copy(), refs[1].copy(), corr[1].copy(), post.torso, feet,
                               "both" if swing is None else other_side(swing))
        self._plan.zmp.prune(t - 1.0)
        return q
