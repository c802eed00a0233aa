"""Tests of nao_cpg.walk, the reference walking engine (no rclpy; in-process NaoSim on sim time).

Pure parts first (kinematics against pybullet, IK(FK(q)) = q, preview control, footstep planner,
swing trajectory), then walks in the default NaoSim (200 Hz physics, 100 Hz control) with the
issue's acceptance thresholds: moveTo accuracy, speed, a 60 s velocity walk, stop, goal replacement,
and open-loop replay of the recorded commands into a fresh sim. Each walk runs once per module
(fixtures); the engine sends every tick a one-point trajectory reaching its angles one control period
later, as walk_node does.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pybullet as p
import pytest

from nao_cpg import model
from nao_cpg.geometry import wrap_angle
from nao_cpg.sim import NaoSim
from nao_cpg.walk import PreviewController, WalkEngine, WalkParameters
from nao_cpg.walk import footsteps as fs
from nao_cpg.walk import kinematics as kin
from nao_cpg.walk.feedback import OdometryFeedback
from nao_cpg.walk.goals import MoveTo, Stop, Velocity
from nao_cpg.walk.multibody import multibody_zmp
from nao_cpg.walk.plan import FootstepPlan
from nao_cpg import episode
from nao_cpg.episode import torso_pose
from nao_cpg.walk.runner import drive
from nao_cpg.walk.trajectory import ZmpReference, swing_foot

REPO = Path(__file__).resolve().parents[1]
PARAMS = WalkParameters()


def relative(start, end) -> tuple[float, float, float]:
    """``end`` (x, y, yaw) in the frame of ``start``."""
    c, s = math.cos(start[2]), math.sin(start[2])
    dx, dy = end[0] - start[0], end[1] - start[1]
    return c * dx + s * dy, -s * dx + c * dy, wrap_angle(end[2] - start[2])


def foot_poses(sim: NaoSim) -> dict[str, tuple[float, float, float]]:
    """Ankle (x, y, yaw) of both feet in the sim world."""
    out = {}
    for side, link in zip("LR", sim.feet):
        s = p.getLinkState(sim.robot, link, computeForwardKinematics=True, physicsClientId=sim.client)
        r = np.array(p.getMatrixFromQuaternion(s[5])).reshape(3, 3)
        out[side] = (s[4][0], s[4][1], math.atan2(r[1, 0], r[0, 0]))
    return out


def random_leg_angles(rng) -> dict[str, float]:
    """Leg angles in a walking-like box (bent knees), shared HipYawPitch."""
    box = {"HipYawPitch": (-0.7, 0.5), "HipRoll": (-0.35, 0.35), "HipPitch": (-1.3, 0.45),
           "KneePitch": (0.05, 2.1), "AnklePitch": (-1.1, 0.9), "AnkleRoll": (-0.35, 0.35)}
    q = {}
    for side in "LR":
        for name in kin.LEG_JOINTS[side]:
            lo, hi = box[name[1:]]
            j = model.joint(name)
            q[name] = float(rng.uniform(max(lo, j.lower), min(hi, j.upper)))
    q["RHipYawPitch"] = q["LHipYawPitch"]
    return q


# ------------------------------------------------------------------ kinematics
def test_leg_geometry_comes_from_the_facts():
    g = kin.leg_geometry()
    assert (g.hip_y, g.hip_z, g.thigh, g.tibia, g.foot_height) == pytest.approx((0.05, -0.085, 0.1, 0.1029, 0.04519))


def test_fk_matches_pybullet_link_poses():
    sim = NaoSim(fixed_base=True)
    try:
        c = sim.client
        rng = np.random.default_rng(1)
        info = p.getDynamicsInfo(sim.robot, -1, physicsClientId=c)
        to_link = p.invertTransform(info[3], info[4])
        worst = 0.0
        for _ in range(10):
            q = {j.name: float(rng.uniform(j.lower, j.upper)) for j in model.joints()}
            q["RHipYawPitch"] = q["LHipYawPitch"]
            for name, i in zip(sim.joint_names, sim.joint_list):
                p.resetJointState(sim.robot, i, q[name], 0.0, physicsClientId=c)
            base = p.getBasePositionAndOrientation(sim.robot, physicsClientId=c)
            tpos, torn = p.multiplyTransforms(*base, *to_link)
            rt = np.array(p.getMatrixFromQuaternion(torn)).reshape(3, 3)
            frames = kin.forward_kinematics(q)
            checked = 0
            for link, idx in sim.link_index.items():
                if idx < 0 or link not in frames:
                    continue
                s = p.getLinkState(sim.robot, idx, computeForwardKinematics=True, physicsClientId=c)
                pos = rt.T @ (np.array(s[4]) - np.array(tpos))
                rot = rt.T @ np.array(p.getMatrixFromQuaternion(s[5])).reshape(3, 3)
                worst = max(worst, np.abs(pos - frames[link][:3, 3]).max(), np.abs(rot - frames[link][:3, :3]).max())
                checked += 1
            assert checked >= 20
        assert worst < 1e-5
    finally:
        sim.close()


def test_ik_inverts_fk_over_random_reachable_poses():
    rng = np.random.default_rng(0)
    tested, worst = 0, 0.0
    while tested < 500:
        q = random_leg_angles(rng)
        frames = kin.forward_kinematics(q)
        reachable = True  # the closed form's domain: each ankle below its hip, seen from hip and foot
        for pelvis, ankle in (("LPelvis", "l_ankle"), ("RPelvis", "r_ankle")):
            hip, foot = frames[pelvis], frames[ankle]
            reachable &= (foot[:3, :3].T @ (hip[:3, 3] - foot[:3, 3]))[2] > 0
            reachable &= (hip[:3, :3].T @ (foot[:3, 3] - hip[:3, 3]))[2] < 0
        if not reachable:
            continue
        out = kin.legs_ik((frames["l_ankle"][:3, :3], frames["l_ankle"][:3, 3]),
                          (frames["r_ankle"][:3, :3], frames["r_ankle"][:3, 3]))
        worst = max(worst, max(abs(out[n] - q[n]) for n in out))
        tested += 1
    assert worst < 1e-9


def test_ik_shares_hip_yaw_pitch_and_reaches_turned_feet():
    # feet yawed +-0.2 rad about a torso midway between them: one HipYawPitch serves both legs
    left = (kin.rot_z(0.2), np.array([0.02, 0.06, -0.23]))
    right = (kin.rot_z(-0.2), np.array([-0.02, -0.06, -0.23]))
    q = kin.legs_ik(left, right)
    assert q["LHipYawPitch"] == q["RHipYawPitch"] < 0  # toes out: negative HipYawPitch
    frames = kin.forward_kinematics(q)
    for (rot, pos), ankle in ((left, "l_ankle"), (right, "r_ankle")):
        got = frames[ankle][:3, :3]
        assert np.allclose(frames[ankle][:3, 3], pos, atol=1e-9)  # ankle position exact
        assert np.allclose(got[:, 2], [0, 0, 1], atol=1e-9)  # sole flat, exact
        yaw_error = math.atan2(got[1, 0], got[0, 0]) - math.atan2(rot[1, 0], rot[0, 0])
        assert abs(yaw_error) < 0.01  # what one shared HipYawPitch cannot give: a little foot yaw


def test_center_of_mass_of_the_walk_posture_is_over_the_feet():
    engine = WalkEngine()
    angles = engine.ready_angles
    frames = kin.forward_kinematics(angles)
    com = kin.center_of_mass(angles)
    sole = frames["l_sole"][:3, 3]
    assert -sole[2] == pytest.approx(PARAMS.torso_height + PARAMS.sole_sink_m / 2, abs=1e-6)
    # over the standing ZMP: between the soles, zmp_offset_x ahead of the ankles
    assert com[:2] - 0.5 * (frames["l_sole"][:2, 3] + frames["r_sole"][:2, 3]) == pytest.approx(
        [PARAMS.zmp_offset_x, 0], abs=1e-5)
    assert 0.26 < com[2] - frames["l_sole"][2, 3] < 0.27  # docs/environment.md: the CoM height, 0.26-0.27 m
    assert engine.com_height == PARAMS.com_height == 0.25  # the LIPM's z_c, chosen a little lower
    for ankle in ("l_ankle", "r_ankle"):  # soles flat, torso upright
        assert np.allclose(frames[ankle][:3, :3], np.eye(3), atol=1e-6)


# ------------------------------------------------------------------ preview control
def test_preview_controller_moves_the_com_to_a_zmp_step_ahead_of_time():
    pc = PreviewController(0.01, 0.265, preview_s=1.2)
    assert pc.n_preview == 120
    ref = np.zeros((600, 2))
    ref[200:, 0] = 0.05  # ZMP steps 5 cm forward at t = 2 s
    com, zmp = [], []
    for k in range(450):
        com.append(pc.update(ref[k + 1:k + 1 + pc.n_preview], ref[k]))
        zmp.append(pc.zmp)
    com, zmp = np.array(com), np.array(zmp)
    assert 0.002 < com[198, 0] < 0.045  # the CoM starts moving before the ZMP step
    assert abs(com[-1, 0] - 0.05) < 1e-4 and abs(com[-1, 1]) < 1e-9
    assert np.abs(zmp[300:, 0] - 0.05).max() < 1e-3  # tracks the reference after the step
    assert np.abs(zmp[:190, 0]).max() < 0.01 and zmp[:, 0].min() > -0.03


def test_preview_prediction_equals_running_it():
    pc = PreviewController(0.01, 0.265)
    ref = np.zeros((400, 2))
    ref[100:, 1] = -0.05
    predicted = pc.predict(ref, 150)
    run = np.array([pc.update(ref[k + 1:k + 1 + pc.n_preview], ref[k]) for k in range(150)])
    assert np.abs(predicted[:, 0] - run).max() < 1e-12


def test_zmp_reference_blends_smoothly_between_keyframes():
    z = ZmpReference(0.0, [0.0, 0.0])
    z.add(0.5, [0.0, 0.0])
    z.add(1.0, [0.0, -0.05])
    t = np.linspace(0, 1.5, 1501)
    v = z(t)
    assert v[0] == pytest.approx([0, 0]) and v[-1] == pytest.approx([0, -0.05])
    assert np.all(np.diff(v[:, 1]) <= 1e-12)  # monotonic, no overshoot
    speed = np.diff(v[:, 1]) / np.diff(t)
    assert np.abs(np.diff(speed)).max() < 2e-3  # continuous velocity (cubic blend, no kinks)
    assert abs(speed[499]) < 1e-3 and abs(speed[1000]) < 1e-3  # at rest where the blend starts and ends
    assert z(np.array([0.75]))[0, 1] == pytest.approx(-0.025)


# ------------------------------------------------------------------ footsteps and swing
GOALS = [(1.0, 0.0, 0.0), (0.0, 0.3, 0.0), (0.0, -0.3, 0.0), (0.0, 0.0, math.pi / 2), (0.0, 0.0, -math.pi),
         (-0.3, 0.0, 0.0), (0.5, 0.2, -1.0), (0.3, -0.4, 2.5)]


@pytest.mark.parametrize("goal", GOALS)
def test_footstep_plan_respects_the_step_limits_and_reaches_the_goal(goal):
    feet = {"L": fs.Pose2D(0, 0.05, 0), "R": fs.Pose2D(0, -0.05, 0)}
    target = fs.Pose2D(*goal)
    side = fs.first_swing_side(target)
    plan = fs.plan_to_goal(feet, side, target, PARAMS)
    assert plan
    for k, (s, support, foot) in enumerate(plan):
        step = support.relative(foot)
        assert s == (side if k % 2 == 0 else fs.other_side(side))  # feet alternate
        assert fs.step_within_limits(step, s, PARAMS), step
        assert not fs.feet_collide(s, step)
        feet[s] = foot
    assert fs.feet_at_goal(feet, target, PARAMS)  # last step brings the feet together at the goal
    # no more steps than the limits require (lateral and turning move on every second step)
    per_axis = (abs(goal[0]) / 0.035, abs(goal[1]) / 0.02, abs(goal[2]) / (PARAMS.max_step_theta / 2) * 1.4)
    assert len(plan) <= sum(per_axis) + 4  # never worse than one axis after the other


def test_velocity_steps_respect_the_limits_and_go_at_the_speed():
    support, side = fs.Pose2D(0, -0.05, 0), "L"
    feet = {"L": fs.Pose2D(0, 0.05, 0), "R": support}
    for _ in range(20):
        target = fs.step_for_velocity(feet[fs.other_side(side)], side, (0.08, 0.02, 0.2), PARAMS)
        assert fs.step_within_limits(feet[fs.other_side(side)].relative(target), side, PARAMS)
        feet[side] = target
        side = fs.other_side(side)
    mid = fs.mid_pose(feet["L"], feet["R"])
    assert mid.theta == pytest.approx(20 * PARAMS.step_period_s * 0.2, abs=0.02)
    assert math.hypot(mid.x, mid.y) > 0.5 * 20 * PARAMS.step_period_s * 0.08


def test_clip_step_is_naoqis():
    p_ = PARAMS
    big = fs.clip_step(fs.Pose2D(0.5, 0.5, 1.0), "L", p_)  # box, then ellipse: (x, y - 0.088) scaled
    assert big.as_array() == pytest.approx([0.04 / 2 ** 0.5, 0.088 + 0.052 / 2 ** 0.5, 0.349], abs=1e-6)
    assert fs.clip_step(fs.Pose2D(0.0, 0.0, 0.0), "R", p_).y == pytest.approx(-0.088)  # MinFootSeparation
    straight = fs.clip_step(fs.Pose2D(0.04, 0.1, 0.0), "L", p_)  # the ellipse trims a full step
    assert 0.038 < straight.x < 0.04 and straight.y == pytest.approx(0.1, abs=5e-4)


def test_swing_foot_trajectory_starts_and_ends_at_rest_with_apex_step_height():
    a, b, h = fs.Pose2D(0.0, 0.05, 0.0), fs.Pose2D(0.08, 0.06, 0.3), 0.02
    s = np.linspace(0, 1, 2001)
    traj = np.array([swing_foot(a, b, x, h) for x in s])
    assert traj[0] == pytest.approx([0.0, 0.05, 0.0, 0.0], abs=1e-12)
    assert traj[-1] == pytest.approx([0.08, 0.06, 0.0, 0.3], abs=1e-12)
    assert traj[:, 2].max() == pytest.approx(h) and traj[1000, 2] == pytest.approx(h)
    vel = np.diff(traj, axis=0) / np.diff(s)[:, None]
    assert np.abs(vel[:3]).max() < 1e-3 and np.abs(vel[-3:]).max() < 1e-3  # zero velocity at the ends
    assert traj[:, 2].min() >= 0.0


def test_parameters_have_naoqis_names_and_defaults():
    steps = (PARAMS.max_step_x, PARAMS.min_step_x, PARAMS.max_step_y, PARAMS.max_step_theta)
    assert steps == (0.04, -0.04, 0.14, 0.349)
    assert (PARAMS.step_height, PARAMS.foot_separation, PARAMS.torso_height) == (0.02, 0.1, 0.315)
    assert 0.42 <= PARAMS.step_period_s <= 0.6 and PARAMS.double_support_ratio == pytest.approx(1 / 3)
    assert PARAMS.preview_s == 1.2 and (PARAMS.qe, PARAMS.r) == (1.0, 1e-6)
    assert WalkParameters.__doc__.count("Default") >= 20
    with pytest.raises(ValueError, match="step_period_s"):
        WalkParameters(step_period_s=0.0)


# ------------------------------------------------------------------ the engine's parts
def test_replanning_keeps_the_step_in_the_air_and_stops_beside_the_support_foot():
    plan = FootstepPlan(PARAMS)
    plan.start(0.0)
    assert plan.replan(MoveTo(fs.Pose2D(1.0, 0.0, 0.0)), 0.0) == 0.0
    first = plan.steps[0]
    assert first.side == "L" and first.t_lift == pytest.approx(PARAMS.start_lead_s + PARAMS.start_double_support_s)
    assert len(plan.steps) > 20 and plan.walk_end == plan.steps[-1].t_land + PARAMS.end_double_support_s
    mid_swing = 0.5 * (first.t_lift + first.t_land)
    assert plan.swing_side(mid_swing) == "L" and plan.swing_side(first.t_lift - 0.01) is None
    assert plan.replan(Stop(), mid_swing) == first.t_land  # the new steps start where the kept one lands
    assert plan.steps[0] == first and len(plan.steps) == 2  # the right foot closes beside the left one
    closing = plan.steps[1]
    assert closing.side == "R" and closing.t_lift == pytest.approx(first.t_land + PARAMS.double_support_s)
    assert fs.feet_at_goal({"L": first.target, "R": closing.target},
                           fs.robot_frame(first.target, "R", PARAMS), PARAMS)
    assert plan.land(closing.t_land) and not plan.steps and plan.log == [first, closing]
    assert plan.zmp(np.array([plan.walk_end]))[0] == pytest.approx(plan.stand_zmp(plan.feet))


def test_velocity_goal_keeps_steps_planned_ahead_and_equal_goals_are_equal():
    assert Velocity(0.05, 0.0, 0.1) == Velocity(0.05, 0.0, 0.1) != Velocity(0.05, 0.0, 0.0)
    plan = FootstepPlan(PARAMS)
    plan.start(0.0)
    goal = Velocity(0.08, 0.0, 0.0)
    plan.replan(goal, 0.0)
    horizon = 2 * (PARAMS.preview_s + PARAMS.step_period_s)
    assert plan.walk_end == math.inf and plan.steps[-1].t_lift > horizon - PARAMS.step_period_s
    plan.land(3.0)
    plan.extend_velocity(3.0, goal)
    assert plan.steps[-1].t_lift > 3.0 + horizon - PARAMS.step_period_s
    lifts = [st.t_lift for st in plan.log + plan.steps]
    assert np.diff(lifts) == pytest.approx(PARAMS.step_period_s)  # one step after the other, no gap


def test_multibody_zmp_is_the_com_at_rest_and_moves_against_a_horizontal_acceleration():
    masses = np.array([1.0, 3.0])
    rest = np.tile([[0.0, 0.1, 0.5], [0.2, -0.1, 0.3]], (3, 1, 1))  # 3 samples, 2 parts
    assert multibody_zmp(rest, masses, 0.02)[0] == pytest.approx([0.15, -0.05])
    h, ax = 0.02, 1.0  # one mass at height 0.25 accelerating forward: x_zmp = x - z ax / g
    moving = np.array([[[0.5 * ax * t * t, 0.0, 0.25]] for t in (-h, 0.0, h)])
    assert multibody_zmp(moving, np.array([2.0]), h)[0] == pytest.approx([-0.25 * ax / 9.81, 0.0])


def test_odometry_feedback_reaims_the_goal_beyond_its_deadband_only():
    fb = OdometryFeedback(enabled=True, deadband_m=0.02, deadband_rad=0.035)
    torso = (0.1, 0.0, 0.315, 0.0)
    fb.observe(1.1, 2.0, 0.5)  # the plan frame is the world frame moved by (1, 2) and turned by 0.5 rad
    goal = fs.Pose2D(1.0, 0.0, 0.0)
    fb.fix_goal(goal, torso)
    assert fb.corrected_goal(goal, torso) is None
    fb.observe(1.1 + 0.01 * math.cos(0.5), 2.0 + 0.01 * math.sin(0.5), 0.5)  # 1 cm ahead: in the deadband
    assert fb.corrected_goal(goal, torso) is None
    fb.record(1.0, (0.1, 0.0, 0.315, 0.0))
    fb.record(1.01, (0.15, 0.0, 0.315, 0.0))
    fb.observe(1.1 + 0.05 * math.cos(0.5), 2.0 + 0.05 * math.sin(0.5), 0.5, t=1.005)  # 5 cm ahead at t = 1.0
    assert fb.corrected_goal(goal, torso).as_array() == pytest.approx([0.95, 0.0, 0.0])
    off = OdometryFeedback(enabled=False)
    off.observe(0.0, 0.0, 0.0)
    off.fix_goal(goal, torso)
    assert off.goal_world is None and off.corrected_goal(goal, torso) is None


# ------------------------------------------------------------------ the engine alone
def test_engine_moves_smoothly_from_stand_init_to_the_walk_posture_and_plans_on_command():
    engine = WalkEngine()
    stand = np.array([model.posture("StandInit")[n] for n in engine.names])
    assert np.allclose(engine.step(), stand) and not engine.walking and engine.phase == "idle"
    engine.move_to(0.2, 0.0, 0.0)
    assert engine.walking and engine.phase == "init"
    qs = [engine.step() for _ in range(int(PARAMS.move_init_s * 100) + 50)]
    dq = np.abs(np.diff(np.array([stand] + qs), axis=0))
    assert dq.max() < 0.01  # <= 1 rad/s in any joint (the moveInit interpolation)
    assert engine.phase == "ready" and engine.steps
    ready = np.array([engine.ready_angles[n] for n in engine.names])
    assert np.abs(qs[int(PARAMS.move_init_s * 100) - 1] - ready).max() < 1e-9
    assert qs[-1][engine.names.index("LHipYawPitch")] == qs[-1][engine.names.index("RHipYawPitch")]


def test_engine_commands_the_planned_feet_and_com():
    engine = WalkEngine()
    engine.move_to(0.3, 0.0, 0.3)
    worst_foot, worst_com = 0.0, 0.0
    for _ in range(900):
        q = engine.step()
        st = engine.state
        if st is None:
            continue
        frames = kin.forward_kinematics(dict(zip(engine.names, q)))
        tx, ty, tz, yaw = st.torso
        rz, origin = kin.rot_z(yaw), np.array([tx, ty, tz])
        for side, sole in (("L", "l_sole"), ("R", "r_sole")):
            x, y, z, fyaw = st.feet[side]
            world = origin + rz @ frames[sole][:3, 3]
            worst_foot = max(worst_foot, np.abs(world[:2] - [x, y]).max(), abs(world[2] - z))
        com = origin + rz @ kin.center_of_mass(dict(zip(engine.names, q)))
        worst_com = max(worst_com, np.abs(com[:2] - st.com).max())
    assert worst_foot < 1e-6 and worst_com < 2e-4
    assert not engine.walking


def test_arm_swing_is_smooth_opposite_to_the_legs_and_bends_the_forward_elbow():
    engine = WalkEngine(WalkParameters(arm_swing=True))
    engine.move_to(1.0, 0.0, 0.0)
    stand = model.posture("StandInit")
    idx = {n: engine.names.index(n) for n in ("LShoulderPitch", "RShoulderPitch", "LElbowRoll", "RElbowRoll")}
    q, lead = [], []
    while engine.walking:
        q.append(engine.step())
        if engine.state is not None:
            lead.append(engine.state.feet["R"][0] - engine.state.feet["L"][0])
        else:
            lead.append(0.0)
    q, lead = np.array(q), np.array(lead)
    lsp = q[:, idx["LShoulderPitch"]] - stand["LShoulderPitch"]
    rsp = q[:, idx["RShoulderPitch"]] - stand["RShoulderPitch"]
    assert 0.08 < lsp.max() < 0.2 and -0.2 < lsp.min() < -0.08  # about ±3 rad/m x 0.04 m of lead
    assert np.corrcoef(lsp, rsp)[0, 1] < -0.99
    # left arm forward (ShoulderPitch down) as the right foot leads, ~50 deg behind it (the filter's lag)
    assert np.corrcoef(lsp, lead)[0, 1] < -0.6
    assert np.abs(np.diff(lsp, 2)).max() < 0.002  # no corner: at most 0.2 rad/s change per 10 ms tick
    lel = q[:, idx["LElbowRoll"]] - stand["LElbowRoll"]
    rel = q[:, idx["RElbowRoll"]] - stand["RElbowRoll"]
    assert np.allclose(lel[lsp >= 0], 0.0) and np.allclose(lel[lsp < 0], 0.5 * lsp[lsp < 0])
    assert np.allclose(rel[rsp >= 0], 0.0) and np.allclose(rel[rsp < 0], -0.5 * rsp[rsp < 0])
    assert np.allclose(q[-1], [stand[n] if n in idx else q[-1][k] for k, n in enumerate(engine.names)], atol=1e-3)


def test_engine_rejects_bad_commands():
    engine = WalkEngine()
    for bad in ((math.nan, 0, 0), (0, math.inf, 0)):
        with pytest.raises(ValueError):
            engine.move_to(*bad)
        with pytest.raises(ValueError):
            engine.move(*bad)
    with pytest.raises(ValueError, match="unknown joint"):
        WalkEngine(initial_angles={"Knee": 0.0})


# ------------------------------------------------------------------ walking in the sim
def walk(command, seconds: float = 40.0, params: WalkParameters | None = None, **engine_kw):
    sim = NaoSim()
    engine = WalkEngine(params, **engine_kw)
    start = torso_pose(sim)
    getattr(engine, command[0])(*command[1:])
    run = drive(sim, engine, seconds, until_stopped=command[0] == "move_to",
                feedback=engine_kw.get("odometry_feedback", False))
    end = torso_pose(sim)
    feet = foot_poses(sim)
    sim.close()
    return dict(engine=engine, run=run, start=start, end=end, rel=relative(start, end), feet=feet)


@pytest.fixture(scope="module")
def forward_1m():
    return walk(("move_to", 1.0, 0.0, 0.0))


def test_move_to_1m_forward_reaches_the_goal_without_a_fall(forward_1m):
    r = forward_1m
    x, y, yaw = r["rel"]
    print(f"moveTo(1, 0, 0): end {x:.3f} {y:.3f} m {math.degrees(yaw):.1f} deg, error "
          f"{math.hypot(x - 1.0, y):.3f} m")
    assert not r["run"].fell and not r["engine"].walking
    assert math.hypot(x - 1.0, y) <= 0.10
    assert abs(math.degrees(yaw)) <= 10.0
    assert min(r["run"].torso_z) > 0.29


def test_move_to_1m_forward_is_at_least_as_fast_as_required(forward_1m):
    r = forward_1m
    log = r["engine"].footstep_log
    times, torso, _ = r["run"].arrays()
    t_first, t_last = log[0].t_lift, log[-1].t_land
    at_first = torso[int(np.searchsorted(times, t_first))]
    distance = relative(at_first, r["end"])[0]
    speed = distance / (t_last - t_first)
    print(f"speed {speed:.4f} m/s ({distance:.3f} m from first lift-off to the end, "
          f"{t_last - t_first:.2f} s from first lift-off to last touch-down, {len(log)} steps)")
    assert speed >= 0.08  # NAOqi on the real robot: 0.095 m/s


def test_recorded_commands_walk_open_loop_in_a_fresh_sim(forward_1m, sim):
    r = forward_1m
    start = torso_pose(sim)
    commands = episode.RecordedCommands(r["run"].names, r["run"].commands, r["run"].dt)
    run = episode.run(sim, commands, commands.ticks)
    x, y, _ = relative(start, torso_pose(sim))
    ratio = x / r["rel"][0]
    print(f"replay: {x:.3f} m of {r['rel'][0]:.3f} m ({ratio:.1%})")
    assert not run.fell
    assert ratio >= 0.8


@pytest.mark.parametrize("goal", [(0.0, 0.3, 0.0), (0.0, 0.0, math.pi / 2)], ids=["sideways", "turn"])
def test_move_to_sideways_and_turning_reach_the_goal(goal):
    r = walk(("move_to", *goal))
    x, y, yaw = r["rel"]
    err_m, err_deg = math.hypot(x - goal[0], y - goal[1]), abs(math.degrees(wrap_angle(yaw - goal[2])))
    print(f"moveTo{goal}: end {x:.3f} {y:.3f} m {math.degrees(yaw):.1f} deg; error {err_m:.3f} m {err_deg:.1f} deg")
    assert not r["run"].fell and not r["engine"].walking
    assert err_m <= 0.10 and err_deg <= 15.0


def test_velocity_walk_60s_does_not_fall_and_advances():
    r = walk(("move", 0.08, 0.0, 0.0), seconds=60.0)
    x, y, yaw = r["rel"]
    print(f"move(0.08, 0, 0) 60 s: {x:.3f} m forward, {y:.3f} m sideways, {math.degrees(yaw):.1f} deg")
    assert not r["run"].fell
    assert 0.6 * 0.08 * 60 <= x <= 1.1 * 0.08 * 60
    assert r["engine"].walking  # a velocity command walks until told otherwise


def stopped_feet_together(feet) -> tuple[float, float, float]:
    rel = relative(feet["R"], feet["L"])  # left foot in the right foot's frame
    return rel[0], rel[1], math.degrees(rel[2])


def test_stop_mid_walk_ends_standing_with_the_feet_together(sim):
    engine = WalkEngine()
    engine.move(0.08, 0.0, 0.0)
    run = drive(sim, engine, 3.5)
    assert engine.walking and engine.footstep_log  # mid-walk
    t_stop = sim.time
    engine.stop()
    run = drive(sim, engine, 5.0, run=run, until_stopped=True)
    feet = foot_poses(sim)
    after = [st for st in engine.footstep_log if st.t_lift > t_stop]
    z = sim.torso().position[2]
    dx, dy, dyaw = stopped_feet_together(feet)
    print(f"stop: {len(after)} step(s) after stop(), feet dx {dx * 1000:.1f} mm dy {dy * 1000:.1f} mm "
          f"dyaw {dyaw:.2f} deg, stood at {run.times[-1] - t_stop:.2f} s after stop()")
    assert not run.fell and not engine.walking and len(after) <= 2
    assert abs(dx) < 0.01 and abs(dy - PARAMS.foot_separation) < 0.01 and abs(dyaw) < 2.0
    assert abs(z - PARAMS.torso_height) < 0.01


def test_a_new_goal_replaces_the_active_one(sim):
    engine = WalkEngine()
    engine.move_to(1.0, 0.0, 0.0)
    run = drive(sim, engine, 4.0)
    at_call = torso_pose(sim)
    engine.move_to(0.0, 0.2, 0.0)
    run = drive(sim, engine, 30.0, run=run, until_stopped=True)
    x, y, yaw = relative(at_call, torso_pose(sim))
    print(f"new goal (0, 0.2, 0) given at {at_call[0]:.3f} m: moved {x:.3f} {y:.3f} m {math.degrees(yaw):.1f} deg")
    assert not run.fell and not engine.walking
    assert math.hypot(x, y - 0.2) <= 0.10 and abs(math.degrees(yaw)) <= 10.0


def test_odometry_feedback_walks_to_the_goal():
    r = walk(("move_to", 0.5, 0.0, 0.5), odometry_feedback=True)
    x, y, yaw = r["rel"]
    assert not r["run"].fell and not r["engine"].walking
    assert math.hypot(x - 0.5, y) <= 0.10 and abs(math.degrees(wrap_angle(yaw - 0.5))) <= 10.0
