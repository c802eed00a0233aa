"""The reference walking engine: ALMotion.moveTo / move for the simulated NAO (pure numpy/scipy)."""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from nao_cpg import model
from nao_cpg.walk import kinematics as kin
from nao_cpg.walk.footsteps import (SIDES, Footstep, Pose2D, first_swing_side, mid_pose, other_side,
                                    plan_to_goal, robot_frame, side_sign, step_for_velocity, wrap_angle)
from nao_cpg.walk.params import WalkParameters
from nao_cpg.walk.preview import GRAVITY, PreviewController
from nao_cpg.walk.trajectory import ZmpReference, minimum_jerk, swing_foot, yaw_matrix

LEG_NAMES = kin.LEG_JOINTS["L"] + kin.LEG_JOINTS["R"]
Foot = tuple  # (x, y, z lift of the sole, yaw) of one foot on the plan frame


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


@dataclass
class _Posture:
    angles: np.ndarray  # 26, engine.names order
    com: np.ndarray  # whole-body CoM (3,) of the last evaluation
    torso: tuple  # (x, y, z, yaw)
    offset: np.ndarray  # torso x/y minus the CoM target
    q_legs: tuple  # (left 6, right 6)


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
        self._index = {n: i for i, n in enumerate(self.names)}
        self._lower, self._upper, _, _ = model.limits_arrays(self.names)
        self._leg_idx = np.array([self._index[n] for n in LEG_NAMES])
        self._initial = self._posture_from(initial_angles)
        self._stand_init = model.posture("StandInit")
        self._upper_body = {n: v for n, v in self._stand_init.items() if n not in LEG_NAMES}
        self._body_com = kin.BodyCom(self._upper_body)
        self._kin = kin.kinematics()
        leg = [self._kin.masses[n] for side in SIDES for n, _, _ in kin.leg_link_frames(side, np.zeros(6))]
        self._part_masses = np.array(leg + [self._kin.total_mass - sum(leg)])  # legs' links, the rest
        self._foot_height = kin.leg_geometry().foot_height
        self.odometry_feedback = bool(odometry_feedback)
        self.feedback_deadband_m = float(feedback_deadband_m)
        self.feedback_deadband_rad = float(feedback_deadband_rad)

        half = p.foot_separation / 2
        self._home_feet = {"L": Pose2D(0.0, half, 0.0), "R": Pose2D(0.0, -half, 0.0)}
        ready_point = self._stand_zmp(self._home_feet)
        home = self._loaded_feet({s: (f.x, f.y, 0.0, f.theta) for s, f in self._home_feet.items()},
                                 ready_point)
        self._com_gain = 1.0
        self._com_gain = self._com_sensitivity(home, ready_point)
        ready = self._posture(home, ready_point, np.zeros(2), iterations=20)
        self._ready_angles = ready.angles
        self._ready_offset = ready.offset
        self._ready_torso = ready.torso
        self.com_height = float(p.com_height if p.com_height is not None else ready.com[2])
        self.preview = PreviewController(self.dt, self.com_height, p.preview_s, p.qe, 0.0, p.r)
        self._window = np.arange(-1, self.preview.n_preview)  # ticks k, k+1, ..., k+N
        self.footstep_log: list[Footstep] = []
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

    # ------------------------------------------------------------------ public API
    def reset(self, angles: dict[str, float] | None = None) -> None:
        """Forget any walk: idle, feet at home, the joints at ``angles`` (the measured posture;
        joints not given: StandInit), for when the robot was put somewhere else (a sim reset, another
        controller). The next command starts with moveInit from there."""
        self._initial = self._posture_from(angles)
        self.footstep_log = []
        self._reset_walk_state()

    @property
    def walking(self) -> bool:
        if self._phase == "init" or self._pending is not None:
            return True
        if self._phase != "ready":
            return False
        if self._steps or self.time < self._walk_end - 1e-9:
            return True
        c = self.preview.state
        settled = (np.linalg.norm(c[0] - self._zmp(np.array([self.time]))[0]) < 1e-3
                   and np.linalg.norm(c[1]) < 5e-3)
        return not settled and self.time < self._walk_end + 1.0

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
        return list(self._steps)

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
        self._command(("to", Pose2D(float(x), float(y), wrap_angle(float(theta)))))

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
        v = (min(max(vx, bx), mx), min(max(vy, -my), my), min(max(wz, -mw), mw))
        self._command(("velocity", v))

    def stop(self) -> None:
        """Finish the step in the air, bring the feet together and stand (ALMotion.stopMove)."""
        if self._phase == "idle" and self._pending is None:
            return
        self._command(("stop", None))

    def observe_torso(self, x: float, y: float, yaw: float, t: float | None = None) -> None:
        """Measured torso pose (m, m, rad) in a fixed world frame; used only with ``odometry_feedback``.
        ``t``: the engine time it was measured at, compared with the torso the engine planned for
        that time (a controller running ahead of the robot, ``nao_cpg.nodes.ahead``); None: now."""
        self._measured = Pose2D(float(x), float(y), float(yaw))
        self._measured_plan = self._planned_torso(t) if t is not None else None

    def _planned_torso(self, t: float):
        """The torso pose planned for the latest tick at or before ``t`` (None if none is kept)."""
        for tk, torso in reversed(self._torso_log):
            if tk <= t + 1e-9:
                return torso
        return None

    def robot_pose(self) -> Pose2D:
        """The robot frame now (plan frame): between the feet (the swing foot where it is), mean yaw."""
        feet = self._feet_at(self.time)
        return mid_pose(self._pose_of(feet["L"]), self._pose_of(feet["R"]))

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

    # ------------------------------------------------------------------ postures
    def _reset_walk_state(self) -> None:
        self.time = 0.0
        self._phase = "idle"
        self._angles = self._initial.copy()
        self._pending = None
        self._goal = None  # ('to', Pose2D plan frame) | ('velocity', (vx, vy, wz)) | ('stop', None)
        self._goal_world = None
        self._measured = None
        self._measured_plan = None
        self._torso_log: deque = deque(maxlen=200)  # (t, torso pose) of the last ticks walked
        self._feet = dict(self._home_feet)
        self._steps: list[Footstep] = []
        self._last_side = None
        self._last_land = None
        self._walk_end = 0.0
        self._zmp = ZmpReference(0.0, self._stand_zmp(self._feet))
        self._offset = self._ready_offset.copy()
        self._torso_pose = self._ready_torso
        self._arm_lead = np.zeros(2)  # filtered foot lead (m) and its rate (m/s), for the arm swing
        self._body_com.set_upper_body(self._upper_body)  # the arms back in StandInit (the swing moves them)
        self._corr_t = np.zeros(0)
        self._corr_v = np.zeros((0, 2))
        self._corr_until = 0.0
        self.state = None

    def _zmp_point(self, side: str, pose: Pose2D) -> np.ndarray:
        p = self.params
        q = pose * Pose2D(p.zmp_offset_x, -side_sign(side) * p.zmp_offset_y, 0.0)
        return np.array([q.x, q.y])

    def _stand_zmp(self, feet: dict[str, Pose2D]) -> np.ndarray:
        return 0.5 * (self._zmp_point("L", feet["L"]) + self._zmp_point("R", feet["R"]))

    @staticmethod
    def _pose_of(foot: Foot) -> Pose2D:
        return Pose2D(foot[0], foot[1], foot[3])

    def _posture(self, feet: dict[str, Foot], com_xy, offset: np.ndarray,
                 iterations: int | None = None) -> _Posture:
        """Joint angles for the feet (plan frame) with the torso upright at ``torso_height``, its yaw
        midway between the feet, its x/y = ``com_xy + offset`` corrected by Newton steps so that the
        whole-body CoM is at ``com_xy``."""
        p = self.params
        yaw = feet["R"][3] + 0.5 * wrap_angle(feet["L"][3] - feet["R"][3])
        rz = yaw_matrix(yaw)
        rel = {s: yaw_matrix(wrap_angle(feet[s][3] - yaw)) for s in SIDES}
        com_xy = np.asarray(com_xy, float)
        torso_xy = com_xy + offset
        n = p.com_iterations if iterations is None else iterations
        com = None
        for k in range(n + 1):
            torso = np.array([torso_xy[0], torso_xy[1], p.torso_height])
            targets = {}
            for s in SIDES:
                ankle = np.array([feet[s][0], feet[s][1], feet[s][2] + self._foot_height])
                targets[s] = (rel[s], rz.T @ (ankle - torso))
            legs = kin.legs_ik(targets["L"], targets["R"])
            ql = np.array([legs[j] for j in kin.LEG_JOINTS["L"]])
            qr = np.array([legs[j] for j in kin.LEG_JOINTS["R"]])
            if k < n or iterations is not None:
                com = torso + rz @ self._body_com.com(ql, qr)
            if k < n:
                torso_xy = torso_xy + (com_xy - com[:2]) / self._com_gain
        q = np.array([self._upper_body.get(nm, 0.0) for nm in self.names])
        q[self._leg_idx] = np.concatenate([ql, qr])
        return _Posture(q, com, (float(torso_xy[0]), float(torso_xy[1]), p.torso_height, yaw),
                        torso_xy - com_xy, (ql, qr))

    def _com_sensitivity(self, feet: dict[str, Foot], point) -> float:
        """How far the whole-body CoM moves per metre of torso shift with the feet fixed (~0.76): the
        Newton gain of the torso correction."""
        c0 = self._posture(feet, point, np.zeros(2), iterations=0).com
        c1 = self._posture(feet, point, np.array([0.01, 0.0]), iterations=0).com
        return float((c1[0] - c0[0]) / 0.01)

    def _link_masses_world(self, posture: _Posture) -> np.ndarray:
        """CoM positions (world, (K, 3)) of the body parts: the 12 leg links and the rest of the body
        lumped at its CoM (it moves rigidly with the upright torso)."""
        tx, ty, tz, yaw = posture.torso
        rz = yaw_matrix(yaw)
        origin = np.array([tx, ty, tz])
        pts = []
        for side, q in zip(SIDES, posture.q_legs):
            for name, r, pos in kin.leg_link_frames(side, q):
                pts.append(r @ self._kin.coms[name] + pos)
        pts.append(self._body_com.rest_com())
        return origin + np.array(pts) @ rz.T

    # ------------------------------------------------------------------ multibody ZMP correction
    def _correction(self, times: np.ndarray) -> np.ndarray:
        if not len(self._corr_t):
            return np.zeros((len(times), 2))
        return np.stack([np.interp(times, self._corr_t, self._corr_v[:, 0], 0.0, 0.0),
                         np.interp(times, self._corr_t, self._corr_v[:, 1], 0.0, 0.0)], axis=1)

    def _cut_correction(self, t: float) -> None:
        keep = self._corr_t <= t + 1e-9
        self._corr_t, self._corr_v = self._corr_t[keep], self._corr_v[keep]
        self._corr_until = min(self._corr_until, t)

    def _extend_correction(self, now: float) -> None:
        """Predict the multibody ZMP one step period at a time until one preview horizon ahead."""
        p = self.params
        if not p.multibody_correction:
            return
        h = 2 * self.dt  # sample spacing of the prediction
        # the first sample's neighbour (a - h) must be a predicted tick (>= now + dt)
        self._corr_until = max(self._corr_until, now + h + self.dt)
        horizon = now + p.preview_s
        while self._corr_until < horizon - 1e-9:
            a = self._corr_until
            b = a + p.step_period_s
            # the CoM the preview controller will produce (with the corrections known so far)
            n = int(math.ceil((b + h - now) / self.dt)) + 1
            ticks = now + self.dt * np.arange(n + self.preview.n_preview + 1)
            refs = self._zmp(ticks) - self._correction(ticks)
            states = self.preview.predict(refs, n)  # states at now + dt, ..., now + n dt
            sample_t = a + h * np.arange(-1, int(round((b - a) / h)) + 2)
            idx = np.clip(np.round((sample_t - now) / self.dt).astype(int) - 1, 0, n - 1)
            com = states[idx, 0]  # (S, 2)
            cart = com - (self.com_height / GRAVITY) * states[idx, 2]
            offset = self._offset.copy()
            pts = []
            for tj, cj in zip(sample_t, com):
                post = self._posture(self._loaded_feet(self._feet_at(tj), self._zmp(np.array([tj]))[0]),
                                     cj, offset)
                offset = post.offset
                pts.append(self._link_masses_world(post))
            pts = np.array(pts)  # (S, K, 3)
            masses = self._part_masses
            acc = (pts[2:] - 2 * pts[1:-1] + pts[:-2]) / (h * h)
            pos = pts[1:-1]
            load = masses * (acc[:, :, 2] + GRAVITY)
            den = load.sum(axis=1)
            zmp = np.stack([(load * pos[:, :, 0] - masses * pos[:, :, 2] * acc[:, :, 0]).sum(axis=1) / den,
                            (load * pos[:, :, 1] - masses * pos[:, :, 2] * acc[:, :, 1]).sum(axis=1) / den],
                           axis=1)
            delta = zmp - cart[1:-1]
            t_new = sample_t[1:-1]
            keep = self._corr_t < t_new[0] - 1e-9
            self._corr_t = np.concatenate([self._corr_t[keep], t_new])
            self._corr_v = np.vstack([self._corr_v[keep], delta])
            self._corr_until = float(t_new[-1])
        old = self._corr_t < now - 1.0
        if old.any():
            self._corr_t, self._corr_v = self._corr_t[~old], self._corr_v[~old]

    # ------------------------------------------------------------------ commands and planning
    def _enter_ready(self, t: float) -> None:
        self._phase = "ready"
        point = self._stand_zmp(self._feet)
        self.preview.reset(point)
        self._zmp = ZmpReference(t, point)
        self._offset = self._ready_offset.copy()
        self._torso_pose = self._ready_torso
        self._walk_end = t
        self._corr_until = t
        pending, self._pending = self._pending, None
        if pending is not None:
            self._apply(pending, t)

    def _command(self, goal) -> None:
        if self._phase != "ready":
            self._pending = goal
            self.move_init()
            return
        self._apply(goal, self.time)

    def _apply(self, goal, now: float) -> None:
        kind, value = goal
        self._goal_world = None
        if kind == "to":
            plan_goal = self.robot_pose() * value
            if self.odometry_feedback and self._measured is not None:
                self._goal_world = self._plan_to_world() * plan_goal
            self._goal = ("to", plan_goal)
        elif kind == "velocity":
            if self._goal is not None and self._goal[0] == "velocity" and self._goal[1] == value:
                return
            self._goal = ("velocity", value)
        else:
            self._goal = ("stop", None)
        self._replan(now)

    def _plan_to_world(self) -> Pose2D:
        """Transform from the plan frame to the measured world frame (from the last observation)."""
        tx, ty, _, tyaw = self._torso_pose if self._measured_plan is None else self._measured_plan
        return self._measured * Pose2D(tx, ty, tyaw).inverse()

    def _replan(self, now: float) -> None:
        """Keep the step in the air (if any), re-plan everything after it for the current goal."""
        p = self.params
        old_future = [st for st in self._steps if st.t_lift > now + 1e-9]
        committed = [st for st in self._steps if st.t_lift <= now + 1e-9]
        feet = dict(self._feet)
        side = other_side(self._last_side) if self._last_side else None
        for st in committed:
            feet[st.side] = st.target
            side = other_side(st.side)
        if committed:
            t_cut, continuing = committed[-1].t_land, True
        elif old_future and self._last_land is not None and now < self._last_land + p.double_support_s:
            t_cut, continuing = self._last_land, True  # between two steps: the next support is known
        else:
            t_cut, continuing = now, False
        kind, value = self._goal
        if kind == "to":
            if not continuing:
                side = first_swing_side(mid_pose(feet["L"], feet["R"]).relative(value))
            plan = plan_to_goal(feet, side, value, p)
        elif kind == "stop":
            side = side or "L"
            # the next swing foot closes beside the support foot (more steps only if out of reach)
            plan = plan_to_goal(feet, side, robot_frame(feet[other_side(side)], side, p), p)
        else:
            if not continuing:
                side = first_swing_side(Pose2D(*value))
            plan = []
        self._steps = committed
        self._zmp.truncate(t_cut)
        # the next 3 ticks do not change (step in the air, or double support, or a held ZMP): keep
        # their correction, so that the new one starts from predicted ticks only
        self._cut_correction(max(t_cut, now + 3 * self.dt))
        if continuing:
            t_lift = t_cut + p.double_support_s
        else:  # hold the ZMP while the preview starts the CoM moving, then shift it to the support foot
            self._zmp.add(t_cut + p.start_lead_s, self._zmp.points[-1])
            t_lift = t_cut + p.start_lead_s + p.start_double_support_s
        for s, support, target in plan:
            self._append_step(s, support, target, t_lift, feet)
            t_lift += p.step_period_s
        if kind == "velocity":
            self._extend_velocity(now, feet, side, t_lift)
        else:
            t_end = (self._steps[-1].t_land if self._steps else t_cut) + p.end_double_support_s
            self._zmp.add(t_end, self._stand_zmp(feet))
            self._walk_end = t_end

    def _append_step(self, side: str, support: Pose2D, target: Pose2D, t_lift: float, feet) -> None:
        st = Footstep(side, feet[side], target, support, t_lift, t_lift + self.params.single_support_s)
        zp = self._zmp_point(other_side(side), support)
        self._zmp.add(t_lift, zp)
        self._zmp.add(st.t_land, zp)
        self._steps.append(st)
        feet[side] = target

    def _extend_velocity(self, now: float, feet=None, side=None, t_lift=None) -> None:
        """Keep footsteps planned for the velocity goal far enough ahead for the preview controller
        and the multibody prediction (two horizons and two steps)."""
        p = self.params
        if feet is None:
            feet = dict(self._feet)
            for st in self._steps:
                feet[st.side] = st.target
        if self._steps:
            side = other_side(self._steps[-1].side)
            t_lift = self._steps[-1].t_land + p.double_support_s
        horizon = now + 2 * (p.preview_s + p.step_period_s)
        _, velocity = self._goal
        while t_lift <= horizon:
            support = feet[other_side(side)]
            target = step_for_velocity(support, side, velocity, p)
            self._append_step(side, support, target, t_lift, feet)
            side = other_side(side)
            t_lift += p.step_period_s
        self._walk_end = math.inf

    # ------------------------------------------------------------------ one tick of walking
    def _feet_at(self, t: float) -> dict[str, Foot]:
        """Both feet at time ``t`` according to the plan (the swing foot on its trajectory)."""
        out = {s: (f.x, f.y, 0.0, f.theta) for s, f in self._feet.items()}
        for st in self._steps:
            if t >= st.t_land:
                out[st.side] = (st.target.x, st.target.y, 0.0, st.target.theta)
                continue
            if t >= st.t_lift:
                s = (t - st.t_lift) / (st.t_land - st.t_lift)
                out[st.side] = swing_foot(st.start, st.target, s, self.params.step_height)
            break
        return out

    def _loaded_feet(self, feet: dict[str, Foot], zmp: np.ndarray) -> dict[str, Foot]:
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
            a = self._zmp_point("L", self._pose_of(feet["L"]))
            b = self._zmp_point("R", self._pose_of(feet["R"]))
            ab = a - b
            u = float(np.clip((zmp - b) @ ab / max(ab @ ab, 1e-12), 0.0, 1.0))
            share = {"L": u, "R": 1.0 - u}
        else:
            return feet
        return {s: (f[0], f[1], f[2] - d * share.get(s, 0.0), f[3]) for s, f in feet.items()}

    def _land_steps(self, t: float) -> bool:
        landed = False
        while self._steps and self._steps[0].t_land <= t + 1e-9:
            st = self._steps.pop(0)
            self._feet[st.side] = st.target
            self._last_side = st.side
            self._last_land = st.t_land
            self.footstep_log.append(st)
            landed = True
        return landed

    def _walk_tick(self, t: float) -> np.ndarray:
        """Posture for time ``t`` (the end of this tick)."""
        p = self.params
        now = t - self.dt
        landed = self._land_steps(t)
        if self._goal is not None and self._goal[0] == "velocity":
            self._extend_velocity(t)
        elif landed and self._goal_world is not None and self._measured is not None and self._steps:
            goal = self._plan_to_world().inverse() * self._goal_world
            old = self._goal[1]
            if (goal.distance(old) > self.feedback_deadband_m
                    or abs(wrap_angle(goal.theta - old.theta)) > self.feedback_deadband_rad):
                self._goal = ("to", goal)
                self._replan(t)
        self._extend_correction(now)
        ticks = now + self.dt * np.arange(self.preview.n_preview + 1)  # k, k+1, ..., k+N
        refs = self._zmp(ticks)
        corr = self._correction(ticks)
        cart_refs = refs - corr
        com = self.preview.update(cart_refs[1:], cart_refs[0])
        feet = self._loaded_feet(self._feet_at(t), refs[1])
        post = self._posture(feet, com, self._offset)
        self._offset = post.offset
        self._torso_pose = post.torso
        self._torso_log.append((t, post.torso))
        q = post.angles
        if p.arm_swing:
            q = self._swing_arms(q, feet)
        swing = next((st.side for st in self._steps[:1] if st.t_lift <= t < st.t_land), None)
        self.state = WalkState(t, com.copy(), refs[1].copy(), corr[1].copy(), post.torso, feet,
                               "both" if swing is None else other_side(swing))
        self._zmp.prune(t - 1.0)
        return q

    def _swing_arms(self, q: np.ndarray, feet: dict[str, Foot]) -> np.ndarray:
        """ShoulderPitch opposite to the legs (the left arm forward when the right foot leads), the
        elbow bending as its arm comes forward. The foot lead goes through a critically damped
        second-order filter first: it moves only while a foot swings, and a pendulum-like arm keeps
        swinging through double support instead of stopping with the feet."""
        p = self.params
        yaw = self._torso_pose[3]
        c, s = math.cos(yaw), math.sin(yaw)
        lead = {k: c * f[0] + s * f[1] for k, f in feet.items()}
        w = 2.0 * math.pi * p.arm_swing_filter_hz
        d, rate = self._arm_lead
        rate += self.dt * (w * w * (lead["R"] - lead["L"] - d) - 2.0 * w * rate)  # semi-implicit Euler
        d += self.dt * rate
        self._arm_lead = np.array([d, rate])
        q = q.copy()
        for side, sign in (("L", -1.0), ("R", 1.0)):
            swing = sign * p.arm_swing_rad_per_m * d  # < 0: this arm forward
            q[self._index[f"{side}ShoulderPitch"]] = self._stand_init[f"{side}ShoulderPitch"] + swing
            # ElbowRoll bends towards negative (left) / positive (right) angles
            bend = p.elbow_swing_ratio * min(swing, 0.0)
            q[self._index[f"{side}ElbowRoll"]] = self._stand_init[f"{side}ElbowRoll"] - sign * bend
        self._body_com.set_upper_body({n: q[self._index[n]] for n in self._upper_body})
        return q
