"""Unit tests of nao_cpg.sim: the pybullet NAO, ALMotion-like commands, sensors, terrain (no rclpy).

Everything runs in pybullet DIRECT mode on sim time; no assertion depends on wall-clock speed.
The sims are shared per module (``free_sim`` stands on the ground, ``fixed_sim`` hangs on a stand);
each test starts with ``reset()``, which restores the initial state bit for bit (see the determinism
tests), so the order of the tests does not matter.
"""
from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
import pybullet as p
import pytest

from nao_cpg import model
from nao_cpg.sim import CommandError, NaoSim, Terrain, default_urdf, support

G = 9.81
WEIGHT_N = model.total_mass() * G
NAMES = model.joint_names()
IDX = {n: i for i, n in enumerate(NAMES)}
LOWER, UPPER, MAX_VELOCITY, _ = model.limits_arrays()
STAND_INIT = np.array([model.posture("StandInit")[n] for n in NAMES])


@pytest.fixture(scope="module")
def free_sim():
    sim = NaoSim()
    yield sim
    sim.close()


@pytest.fixture(scope="module")
def fixed_sim():
    sim = NaoSim(fixed_base=True)
    yield sim
    sim.close()


def q_of(sim: NaoSim, *names: str) -> np.ndarray:
    q = sim.joint_state()[0]
    return np.array([q[IDX[n]] for n in names])


def run_recording(sim: NaoSim, seconds: float, *names: str) -> tuple[np.ndarray, np.ndarray]:
    """Tick for ``seconds``; returns sim times (with the current one first) and the measured angles."""
    times, qs = [sim.time], [q_of(sim, *names)]
    for _ in range(int(round(seconds * sim.control_hz))):
        sim.tick()
        times.append(sim.time)
        qs.append(q_of(sim, *names))
    return np.array(times), np.array(qs)


def crossing_time(times: np.ndarray, progress: np.ndarray, level: float) -> float:
    """First time ``progress`` reaches ``level``, linearly interpolated between control ticks."""
    i = int(np.argmax(progress >= level))
    assert progress[i] >= level > progress[0], f"never crossed {level}"
    a, b = progress[i - 1], progress[i]
    return float(times[i - 1] + (level - a) / (b - a) * (times[i] - times[i - 1]))


def mean_speed(times: np.ndarray, q: np.ndarray, q0: float, target: float) -> float:
    """Mean speed (rad/s) between the 2 % and 98 % crossings of the way from ``q0`` to ``target``."""
    progress = (q - q0) / (target - q0)
    t02, t98 = crossing_time(times, progress, 0.02), crossing_time(times, progress, 0.98)
    return 0.96 * abs(target - q0) / (t98 - t02)


def sole_corners(sim: NaoSim) -> np.ndarray:
    """World xy of the 8 sole corners (both feet), from the ankle link poses and the facts' sole boxes."""
    out = []
    for link, side in (("l_ankle", "left"), ("r_ankle", "right")):
        state = p.getLinkState(sim.robot, sim.link_index[link], computeForwardKinematics=True,
                               physicsClientId=sim.client)
        s = model.sole(side)
        for x in (s["x_min"], s["x_max"]):
            for y in (s["y_min"], s["y_max"]):
                out.append(p.multiplyTransforms(state[4], state[5], [x, y, model.sole_z()], [0, 0, 0, 1])[0])
    return np.array(out)[:, :2]


def inside_convex_hull(point: np.ndarray, pts: np.ndarray, margin: float = 0.0) -> bool:
    """True if 2-D ``point`` lies inside the convex hull of ``pts`` by at least ``margin`` (m)
    (nao_cpg.sim.support, tested on known polygons in test_support_polygon_and_margin)."""
    return support.margin(point, support.convex_hull(pts)) >= margin


def test_support_polygon_and_margin():
    square = [[0, 0], [0.1, 0], [0.1, 0.1], [0, 0.1]]
    hull = support.convex_hull(square + [[0.05, 0.05], [0.05, 0.0], [0.1, 0.1]])  # inner, collinear, repeated
    assert hull.tolist() == [[0, 0], [0.1, 0], [0.1, 0.1], [0, 0.1]]  # counter-clockwise from the lowest
    assert support.margin([0.05, 0.05], hull) == pytest.approx(0.05)
    assert support.margin([0.02, 0.07], hull) == pytest.approx(0.02)
    assert support.margin([0.1, 0.05], hull) == pytest.approx(0.0, abs=1e-12)
    assert support.margin([0.13, 0.05], hull) == pytest.approx(-0.03)
    triangle = support.convex_hull([[0, 0], [0.2, 0], [0, 0.2]])
    assert support.margin([0.05, 0.05], triangle) == pytest.approx(min(0.05, (0.2 - 0.1) / math.sqrt(2)))
    assert math.isnan(support.margin([0, 0], support.convex_hull([[0, 0], [1, 1]])))
    assert math.isnan(support.margin([float("nan"), 0], hull))


# ================================================================ 2. standing in StandInit for 60 s
@dataclasses.dataclass
class StandRecord:
    times: np.ndarray
    torso_xyz: np.ndarray  # (ticks, 3)
    fallen_any: bool
    fsr: np.ndarray
    cop: np.ndarray
    com: np.ndarray
    gyro: np.ndarray
    accel: np.ndarray
    orientation_rotation: np.ndarray
    sole_xy: np.ndarray
    support_margin: float


@pytest.fixture(scope="module")
def stand(free_sim) -> StandRecord:
    sim = free_sim
    sim.reset()
    times, xyz, fallen = [], [], False
    for _ in range(60 * sim.control_hz):
        sim.tick()
        times.append(sim.time)
        xyz.append(sim.torso().position.copy())
        fallen |= sim.fallen
    imu = sim.imu()
    return StandRecord(np.array(times), np.array(xyz), fallen, sim.fsr(), sim.cop(), sim.com(),
                       imu.angular_velocity, imu.linear_acceleration,
                       np.array(p.getMatrixFromQuaternion(imu.orientation.tolist())).reshape(3, 3),
                       sole_corners(sim), sim.support_margin())


def test_stand_60s_does_not_fall(stand):
    assert stand.times[-1] == pytest.approx(60.0)
    assert not stand.fallen_any


def test_stand_60s_torso_height_drifts_less_than_5mm(stand):
    settled = stand.torso_xyz[np.searchsorted(stand.times, 1.0 - 1e-9):]
    z = settled[:, 2]
    assert abs(z[-1] - z[0]) < 0.005, f"drift {1000 * (z[-1] - z[0]):.2f} mm from 1 s to 60 s"
    assert np.abs(z - z[0]).max() < 0.005, f"max deviation {1000 * np.abs(z - z[0]).max():.2f} mm"
    assert 0.28 < z[-1] < 0.36  # StandInit torso height (knees bent), not crouched or on the stand


def test_stand_60s_torso_xy_moves_less_than_1cm(stand):
    settled = stand.torso_xyz[np.searchsorted(stand.times, 1.0 - 1e-9):]
    moved = np.linalg.norm(settled[:, :2] - settled[0, :2], axis=1).max()
    assert moved < 0.01, f"torso slid {1000 * moved:.2f} mm"
    assert np.linalg.norm(stand.torso_xyz[-1, :2]) < 0.01  # and it started at the origin


# ================================================================ 8. sensors, standing still
def test_fsr_sum_to_the_robot_weight_shared_by_both_feet(stand):
    total = stand.fsr.sum()
    assert total == pytest.approx(WEIGHT_N, rel=0.03)
    assert np.all(stand.fsr >= 0)
    left = stand.fsr[:4].sum() / total
    assert 0.3 <= left <= 0.7, f"left foot carries {100 * left:.0f} %"


def test_cop_inside_the_support_polygon_near_the_com_projection(stand):
    cop, com = stand.cop, stand.com
    assert abs(cop[2]) < 0.002  # on the ground
    left_y, right_y = stand.sole_xy[:4, 1].mean(), stand.sole_xy[4:, 1].mean()
    assert right_y < cop[1] < left_y
    assert inside_convex_hull(cop[:2], stand.sole_xy, margin=0.005)
    assert not inside_convex_hull(cop[:2] + [0.15, 0.0], stand.sole_xy)  # (the check can say no)
    assert np.linalg.norm(cop[:2] - com[:2]) < 0.02
    # the margin NaoSim reports is the CoP's distance to that polygon's nearest edge
    m = stand.support_margin
    assert 0.04 < m < 0.12, m
    assert inside_convex_hull(cop[:2], stand.sole_xy, m - 1e-6)
    assert not inside_convex_hull(cop[:2], stand.sole_xy, m + 1e-6)


def test_imu_reads_gravity_and_no_rotation(stand):
    assert np.linalg.norm(stand.accel) == pytest.approx(G, rel=0.02)
    world_accel = stand.orientation_rotation @ stand.accel  # torso frame -> world
    assert world_accel[2] == pytest.approx(G, rel=0.02)  # +g upward, like a real accelerometer at rest
    assert np.linalg.norm(world_accel[:2]) < 0.2
    assert np.linalg.norm(stand.gyro) < 0.05


def test_com_height(stand):
    # facts: StandInit CoM 0.2718 m above the sole for the computed posture; the robot sags a bit
    assert 0.24 < stand.com[2] < 0.29
    assert inside_convex_hull(stand.com[:2], stand.sole_xy, margin=0.01)


def test_fsr_read_zero_in_the_air(fixed_sim):
    fixed_sim.reset()
    fixed_sim.run(0.5)
    assert np.array_equal(fixed_sim.fsr(), np.zeros(8))
    assert np.all(np.isnan(fixed_sim.cop()))
    assert math.isnan(fixed_sim.support_margin())
    assert fixed_sim.torso().position[2] > 0.4  # hanging 15 cm up, as documented
    assert np.linalg.norm(fixed_sim.imu().linear_acceleration) == pytest.approx(G, rel=0.02)


def test_weight_shift_moves_the_load_to_one_foot(free_sim, stand):
    sim = free_sim
    sim.reset()
    sim.run(1.0)
    before = sim.fsr()
    # lean the legs to the right (roll), as a walk does before lifting the left foot
    sim.set_angles(["LHipRoll", "RHipRoll", "LAnkleRoll", "RAnkleRoll"], [0.15, 0.15, -0.15, -0.15], 0.1)
    sim.run(2.0)
    after, cop, com = sim.fsr(), sim.cop(), sim.com()
    assert not sim.fallen
    assert after.sum() == pytest.approx(WEIGHT_N, rel=0.03)
    assert 0.3 < before[:4].sum() / before.sum() < 0.7
    assert after[4:].sum() > 0.6 * after.sum()  # the right foot carries most of the weight
    assert cop[1] < stand.cop[1] - 0.02  # the CoP went right with the load
    assert np.linalg.norm(cop[:2] - com[:2]) < 0.02


# ================================================================ 3. setAngles speed = fraction x max velocity
# (start, target) of each left joint; right joints mirror the roll/yaw ones. Far moves inside the
# limits that keep the legs and arms clear of each other.
_MOVES_LEFT = {
    "ShoulderPitch": (1.8, -1.8), "ShoulderRoll": (-0.2, 1.2), "ElbowYaw": (-1.9, 1.9),
    "ElbowRoll": (-0.1, -1.45), "WristYaw": (-1.7, 1.7), "HipYawPitch": (0.5, -1.0),
    "HipRoll": (0.0, 0.7), "HipPitch": (0.3, -1.4), "KneePitch": (0.0, 2.0), "AnklePitch": (0.8, -1.1),
    "AnkleRoll": (-0.3, 0.7),
}
_PITCH = ("ShoulderPitch", "HipPitch", "KneePitch", "AnklePitch")
MOVES = {}
for _j, (_a, _b) in _MOVES_LEFT.items():
    MOVES["L" + _j] = (_a, _b)
    if _j != "HipYawPitch":  # RHipYawPitch is slaved to LHipYawPitch
        MOVES["R" + _j] = (_a, _b) if _j in _PITCH else (-_a, -_b)
# Joints in different chains (arms, legs) do not load each other with the torso held, so one arm joint
# and one leg joint per side move together; LHipYawPitch moves both legs, so it moves alone.
_ARM = ("ShoulderPitch", "ShoulderRoll", "ElbowYaw", "ElbowRoll", "WristYaw")
_LEG = ("HipRoll", "HipPitch", "KneePitch", "AnklePitch", "AnkleRoll")
SPEED_ROUNDS = [tuple(s + j for j in pair for s in "LR") for pair in zip(_ARM, _LEG)] + [("LHipYawPitch",)]
FRACTIONS = (0.1, 0.3, 1.0)


def test_speed_moves_are_far_and_inside_limits():
    assert sorted(n for r in SPEED_ROUNDS for n in r) == sorted(MOVES) and len(MOVES) == 21
    for name, (start, target) in MOVES.items():
        j = model.joint(name)
        assert j.lower < start < j.upper and j.lower < target < j.upper, name
        assert abs(target - start) >= 0.7, name


@pytest.fixture(scope="module")
def speed_results(fixed_sim):
    """fraction -> {joint: (ratio of mean speed to fraction x max velocity, final error rad)}."""

    @functools.lru_cache(maxsize=None)
    def measure(fraction: float) -> dict[str, tuple[float, float]]:
        sim = fixed_sim
        out = {}
        for names in SPEED_ROUNDS:
            sim.reset()
            sim.set_angles(names, [MOVES[n][0] for n in names], 1.0)
            sim.run(0.5)
            q0 = q_of(sim, *names)
            targets = np.array([MOVES[n][1] for n in names])
            speeds = fraction * np.array([MAX_VELOCITY[IDX[n]] for n in names])
            sim.set_angles(names, targets, fraction)
            times, q = run_recording(sim, float(np.max(np.abs(targets - q0) / speeds)) + 0.3, *names)
            for k, n in enumerate(names):
                out[n] = (mean_speed(times, q[:, k], q0[k], targets[k]) / speeds[k], abs(q[-1, k] - targets[k]))
        return out

    return measure


@pytest.mark.parametrize("joint", sorted(MOVES))
@pytest.mark.parametrize("fraction", FRACTIONS)
def test_set_angles_speed_is_fraction_of_max_velocity(speed_results, fraction, joint):
    ratio, error = speed_results(fraction)[joint]
    assert error < 0.01, f"{joint} ended {error:.4f} rad from its target"
    assert ratio == pytest.approx(1.0, abs=0.15), f"{joint} at {fraction}: {ratio:.3f} x fraction x max_velocity"


# ================================================================ 4. HipYawPitch: one motor
def test_rhipyawpitch_alone_does_not_move(fixed_sim):
    sim = fixed_sim
    sim.reset()
    sim.set_angles(["RHipYawPitch"], [-0.8], 1.0)
    _, q = run_recording(sim, 1.0, "LHipYawPitch", "RHipYawPitch")
    assert np.abs(q[:, 1] - q[:, 0]).max() < 0.01
    assert np.abs(q[:, 1]).max() < 0.01  # stayed at StandInit's 0 with its master


def test_lhipyawpitch_moves_both(fixed_sim):
    sim = fixed_sim
    sim.reset()
    sim.set_angles(["LHipYawPitch"], [-0.8], 0.3)
    _, q = run_recording(sim, 1.5, "LHipYawPitch", "RHipYawPitch")
    assert q[-1] == pytest.approx([-0.8, -0.8], abs=0.01)
    assert np.abs(q[:, 1] - q[:, 0]).max() < 0.01  # equal all the way, not only at the end


def test_conflicting_hipyawpitch_orders_left_wins(fixed_sim):
    sim = fixed_sim
    sim.reset()
    sim.set_angles(["LHipYawPitch", "RHipYawPitch"], [-0.5, 0.5], 0.5)
    sim.run(1.0)
    assert q_of(sim, "LHipYawPitch", "RHipYawPitch") == pytest.approx([-0.5, -0.5], abs=0.01)


# ================================================================ 5. setAngles semantics, trajectories
def test_set_angles_is_non_blocking(fixed_sim):
    sim = fixed_sim
    sim.reset()
    t0, q0 = sim.time, q_of(sim, "LShoulderPitch")[0]
    sim.set_angles(["LShoulderPitch"], [0.0], 0.3)
    assert sim.time == t0  # no sim time passed inside the call
    assert q_of(sim, "LShoulderPitch")[0] == q0
    times, q = run_recording(sim, 1.0, "LShoulderPitch")
    q = q[:, 0]
    duration = 1.4 / (0.3 * MAX_VELOCITY[IDX["LShoulderPitch"]])  # ~0.56 s

    def at(t: float) -> float:
        return q[np.searchsorted(times, t - 1e-9)]

    assert q0 - at(0.01) < 0.1  # one tick later it has barely started
    assert at(0.1) > at(duration / 2) > at(duration - 0.05) > 0.0  # still on its way over later ticks
    assert abs(q[-1]) < 0.01


def test_other_joints_keep_their_targets(fixed_sim):
    sim = fixed_sim
    sim.reset()
    sim.set_angles(["LShoulderPitch", "LKneePitch"], [0.0, 1.5], 0.3)
    sim.run(0.2)
    sim.set_angles(["RShoulderPitch"], [0.5], 0.3)  # a second command must not stop the first
    sim.run(0.2)
    sim.set_angles(["LKneePitch"], [1.2], 0.3)  # retargets the knee only
    sim.run(1.5)
    q = sim.joint_state()[0]
    expected = STAND_INIT.copy()
    expected[[IDX["LShoulderPitch"], IDX["RShoulderPitch"], IDX["LKneePitch"]]] = [0.0, 0.5, 1.2]
    off = {n: round(float(q[i] - expected[i]), 4) for i, n in enumerate(NAMES) if abs(q[i] - expected[i]) > 0.01}
    assert not off, f"joints away from their targets: {off}"


@pytest.mark.parametrize("fraction", [0.3, 1.0])
@pytest.mark.parametrize("joint, target, limit", [
    ("LShoulderPitch", 3.0, UPPER[IDX["LShoulderPitch"]]),
    ("LElbowRoll", 1.0, UPPER[IDX["LElbowRoll"]]),
    ("RElbowRoll", -1.0, LOWER[IDX["RElbowRoll"]]),
    ("LKneePitch", -1.0, LOWER[IDX["LKneePitch"]]),
    ("HeadPitch", 1.5, UPPER[IDX["HeadPitch"]]),
])
def test_targets_beyond_limits_are_clipped(fixed_sim, joint, target, limit, fraction):
    sim = fixed_sim
    sim.reset()
    sim.set_angles([joint], [target], fraction)
    _, q = run_recording(sim, 1.5, joint)
    q = q[:, 0]
    assert q[-1] == pytest.approx(limit, abs=0.01)
    beyond = ((q - limit) if target > limit else (limit - q)).max()
    # At full speed the joint runs into its stop at up to 7 rad/s and pybullet's joint limit, which acts
    # from the step the limit is crossed, lets it past by up to one physics step of travel (measured:
    # 0.026 rad for ElbowRoll/HeadPitch). At the thesis' 0.3 it stays within 0.01 rad.
    allowed = 0.01 if fraction <= 0.3 else MAX_VELOCITY[IDX[joint]] * sim.dt
    assert beyond < allowed, f"{beyond:.4f} rad past the limit"


def test_new_set_angles_mid_motion_retargets(fixed_sim):
    sim = fixed_sim
    sim.reset()
    sim.set_angles(["LShoulderPitch"], [-1.5], 0.3)  # 2.9 rad away: ~1.2 s
    sim.run(0.3)
    q_mid = q_of(sim, "LShoulderPitch")[0]
    assert -1.0 < q_mid < 1.0
    sim.set_angles(["LShoulderPitch"], [1.0], 0.3)
    _, q = run_recording(sim, 1.5, "LShoulderPitch")
    q = q[:, 0]
    assert q.min() > q_mid - 0.05  # turned back at once instead of finishing the first move
    assert q[-1] == pytest.approx(1.0, abs=0.01)


def test_follow_trajectory_reaches_each_point_at_its_time(fixed_sim):
    sim = fixed_sim
    sim.reset()
    names = ["LShoulderPitch", "RKneePitch", "LAnkleRoll"]
    times = [0.5, 1.0, 1.6]
    points = [[0.8, 1.2, 0.2], [0.2, 0.4, -0.2], [1.0, 1.5, 0.1]]
    sim.follow_trajectory(names, times, points)
    t, q = run_recording(sim, 2.0, *names)
    for when, point in zip(times, points):
        at = q[np.argmin(np.abs(t - when))]
        assert at == pytest.approx(point, abs=0.02), f"at {when} s"
    assert q[-1] == pytest.approx(points[-1], abs=0.01)  # and holds the last point


def test_follow_trajectory_speed_is_capped_at_max_velocity(fixed_sim):
    sim = fixed_sim
    sim.reset()
    start, target = 0.0, 2.0
    sim.set_angles(["LKneePitch"], [start], 1.0)
    sim.run(0.5)
    q0 = q_of(sim, "LKneePitch")[0]
    sim.follow_trajectory(["LKneePitch"], [0.05], [[target]])  # asks for ~40 rad/s
    t, q = run_recording(sim, 0.8, "LKneePitch")
    q = q[:, 0]
    vmax = MAX_VELOCITY[IDX["LKneePitch"]]
    assert mean_speed(t, q, q0, target) == pytest.approx(vmax, rel=0.15)
    assert target - q[np.argmin(np.abs(t - (t[0] + 0.05)))] > 1.0  # far from it at the requested time
    assert q[-1] == pytest.approx(target, abs=0.01)  # but gets there at max speed


def test_follow_trajectory_takes_a_first_point_at_zero_as_its_start(fixed_sim):
    """ROS convention: a first point at time_from_start 0 is where the trajectory starts."""
    sim = fixed_sim
    sim.reset()
    here = q_of(sim, "LShoulderPitch")[0]
    sim.follow_trajectory(["LShoulderPitch"], [0.0, 0.5, 1.0], [[here], [0.8], [0.2]])
    t, q = run_recording(sim, 1.2, "LShoulderPitch")
    assert q[np.argmin(np.abs(t - 0.5)), 0] == pytest.approx(0.8, abs=0.02)
    assert q[-1, 0] == pytest.approx(0.2, abs=0.01)


def test_a_late_trajectory_skips_what_it_missed(fixed_sim):
    """A trajectory of which 0.3 s has passed goes on with the point due at 0.5 s, at 0.2 s from now."""
    sim = fixed_sim
    sim.reset()
    names = ["LShoulderPitch"]
    q0 = q_of(sim, *names)[0]
    sim.follow_trajectory(names, [0.2, 0.5, 0.9], [[q0 + 0.2], [q0 - 0.2], [q0 - 0.4]], elapsed_s=0.3)
    t, q = run_recording(sim, 1.0, *names)
    assert q[:, 0].max() < q0 + 0.02  # never went to the missed point q0 + 0.2
    assert q[np.argmin(np.abs(t - 0.2)), 0] == pytest.approx(q0 - 0.2, abs=0.02)
    assert q[np.argmin(np.abs(t - 0.6)), 0] == pytest.approx(q0 - 0.4, abs=0.02)
    sim.follow_trajectory(names, [0.1, 0.2], [[q0], [q0 + 0.3]], elapsed_s=0.5)  # all of it missed
    sim.run(1.0)
    assert q_of(sim, *names)[0] == pytest.approx(q0 + 0.3, abs=0.01)  # its last point, as fast as it goes


def test_set_angles_after_follow_trajectory_takes_over(fixed_sim):
    sim = fixed_sim
    sim.reset()
    sim.follow_trajectory(["LShoulderPitch", "RShoulderPitch"], [1.0, 2.0], [[0.0, 0.0], [-1.0, -1.0]])
    sim.run(0.2)
    sim.set_angles(["LShoulderPitch"], [1.5], 0.5)  # the right arm keeps following
    sim.run(2.0)
    assert q_of(sim, "LShoulderPitch", "RShoulderPitch") == pytest.approx([1.5, -1.0], abs=0.01)


# ================================================================ 6. bad commands are rejected whole
BAD_COMMANDS = {
    "unknown joint": ("set_angles", (["LShoulderPitch", "LFoot"], [1.5, 0.0]), r"unknown joint.*LFoot"),
    "repeated joint": ("set_angles", (["LShoulderPitch", "LShoulderPitch"], [1.5, 0.0]), r"repeated"),
    "nan angle": ("set_angles", (["LShoulderPitch", "LElbowRoll"], [1.5, math.nan]), r"NaN or inf"),
    "inf angle": ("set_angles", (["LShoulderPitch", "LElbowRoll"], [1.5, -math.inf]), r"NaN or inf"),
    "fewer angles": ("set_angles", (["LShoulderPitch", "LElbowRoll"], [1.5]), r"2 joint names but 1 angles"),
    "more angles": ("set_angles", (["LShoulderPitch"], [1.5, 0.0]), r"1 joint names but 2 angles"),
    "fraction 0": ("set_angles", (["LShoulderPitch"], [1.5], 0.0), r"fraction_max_speed.*0\.0"),
    "fraction > 1": ("set_angles", (["LShoulderPitch"], [1.5], 1.5), r"fraction_max_speed.*1\.5"),
    "fraction < 0": ("set_angles", (["LShoulderPitch"], [1.5], -0.3), r"fraction_max_speed"),
    "fraction nan": ("set_angles", (["LShoulderPitch"], [1.5], math.nan), r"fraction_max_speed"),
    "traj unknown joint": ("follow_trajectory", (["LShoulderPitch", "LFoot"], [0.5], [[1.5, 0.0]]),
                           r"unknown joint.*LFoot"),
    "traj equal times": ("follow_trajectory", (["LShoulderPitch"], [0.5, 0.5], [[1.5], [1.0]]),
                         r"strictly increasing"),
    "traj decreasing times": ("follow_trajectory", (["LShoulderPitch"], [0.6, 0.4], [[1.5], [1.0]]),
                              r"strictly increasing"),
    "traj negative time": ("follow_trajectory", (["LShoulderPitch"], [-0.1, 0.4], [[1.5], [1.0]]), r">= 0"),
    "traj many unknown names": ("set_angles", ([f"Joint{k}" for k in range(10_000)], [0.0] * 10_000),
                                r"'Joint0', 'Joint1', 'Joint2' and 9997 more$"),
    "traj nan": ("follow_trajectory", (["LShoulderPitch"], [0.5, 1.0], [[1.5], [math.nan]]), r"NaN or inf"),
    "traj inf time": ("follow_trajectory", (["LShoulderPitch"], [0.5, math.inf], [[1.5], [1.0]]),
                      r"NaN or inf"),
    "traj too few positions": ("follow_trajectory", (["LShoulderPitch", "LElbowRoll"], [0.5], [[1.5]]),
                               r"1 points x 2 positions"),
    "traj too few points": ("follow_trajectory", (["LShoulderPitch"], [0.5, 1.0], [[1.5]]),
                            r"2 points x 1 positions"),
    "traj ragged points": ("follow_trajectory", (["LShoulderPitch", "LElbowRoll"], [0.5, 1.0],
                                                 [[1.5, -0.5], [1.0]]), r"positions"),
}


def _command_sequence(sim: NaoSim, bad=None) -> np.ndarray:
    """A valid command, 10 ticks, optionally a bad command, 50 ticks: every joint angle at every tick."""
    sim.reset()
    sim.set_angles(["LShoulderPitch", "RShoulderPitch"], [0.5, 0.5], 0.3)
    sim.follow_trajectory(["LElbowRoll"], [0.4], [[-0.5]])
    out = []
    for k in range(60):
        if k == 10 and bad is not None:
            method, args, match = bad
            with pytest.raises(CommandError, match=match):
                getattr(sim, method)(*args)
        sim.tick()
        out.append(sim.joint_state()[0])
    return np.array(out)


@pytest.fixture(scope="module")
def good_sequence(fixed_sim) -> np.ndarray:
    return _command_sequence(fixed_sim)


@pytest.mark.parametrize("bad", BAD_COMMANDS.values(), ids=BAD_COMMANDS.keys())
def test_bad_command_raises_and_changes_nothing(fixed_sim, good_sequence, bad):
    with_bad = _command_sequence(fixed_sim, bad)
    assert fixed_sim.time == pytest.approx(0.6)  # the sim kept stepping
    assert np.array_equal(with_bad, good_sequence), "a rejected command changed the motion"


def test_command_error_is_a_value_error():
    assert issubclass(CommandError, ValueError)


# ================================================================ 7. determinism
def _scripted_run(sim: NaoSim) -> np.ndarray:
    """~3 s: arm moves, a weight shift to the right foot, a left knee lift, more arm moves."""
    out = []
    sim.set_angles(["LShoulderPitch", "RShoulderPitch", "LElbowRoll"], [0.5, 1.0, -0.5], 0.3)
    for k in range(300):
        if k == 40:
            sim.set_angles(["LHipRoll", "RHipRoll", "LAnkleRoll", "RAnkleRoll"], [0.12, 0.12, -0.12, -0.12], 0.1)
        if k == 150:
            sim.set_angles(["LKneePitch", "LHipPitch", "LAnklePitch"], [1.0, -0.6, -0.45], 0.2)
        if k == 220:
            sim.set_angles(["LShoulderRoll", "RShoulderRoll"], [1.0, -1.0], 0.5)
        sim.tick()
        t = sim.torso()
        out.append(np.concatenate([sim.joint_state()[0], t.position, t.orientation]))
    return np.array(out)


@pytest.fixture(scope="module")
def scripted_runs():
    """The script on a fresh sim, on a second fresh sim, and on the first one after reset() twice:
    once straight after the script, once after standing still for 2 s (the feet kept their contacts)."""
    with NaoSim() as sim, NaoSim() as other:
        first = _scripted_run(sim)
        fallen = sim.fallen
        fresh = _scripted_run(other)
        sim.reset()
        again = _scripted_run(sim)
        sim.reset()
        sim.run(2.0)
        sim.reset()
        after_standing = _scripted_run(sim)
    return first, fresh, again, after_standing, fallen


def test_script_moves_the_robot_without_a_fall(scripted_runs):
    first, *_, fallen = scripted_runs
    assert np.ptp(first[:, IDX["LKneePitch"]]) > 0.25  # not a run where nothing happens
    assert np.ptp(first[:, 27]) > 0.01  # the torso (y) moved sideways with the weight shift
    assert not fallen  # the robot ends standing, its feet in contact with the ground


def test_two_fresh_sims_give_bit_identical_runs(scripted_runs):
    first, fresh, *_ = scripted_runs
    assert np.array_equal(first, fresh)


@pytest.mark.parametrize("which", [2, 3], ids=["after_the_script", "after_standing"])
def test_reset_reproduces_the_first_run_bit_for_bit(scripted_runs, which):
    first, replay = scripted_runs[0], scripted_runs[which]
    assert np.array_equal(first, replay), f"differs by up to {np.abs(first - replay).max():.2e}"


# ================================================================ 9. falling
def _make_fall(sim: NaoSim, how: str) -> None:
    if how == "knees":
        sim.set_angles(["LKneePitch", "RKneePitch", "LHipPitch", "RHipPitch"], [2.11, 2.11, 0.0, 0.0], 1.0)
    else:  # a hard push forward on the torso for 5 ticks
        for _ in range(5):
            pos = sim.torso().position.tolist()
            p.applyExternalForce(sim.robot, -1, [250.0, 0.0, 0.0], pos, p.WORLD_FRAME, physicsClientId=sim.client)
            sim.tick()


@pytest.mark.parametrize("how", ["knees", "push"])
def test_fall_sets_fallen_latched_until_reset(free_sim, stand, how):
    sim = free_sim
    sim.reset()
    sim.run(0.5)
    assert not sim.fallen
    _make_fall(sim, how)
    for _ in range(3 * sim.control_hz):
        if sim.fallen:
            break
        sim.tick()
    assert sim.fallen, f"torso {sim.torso().position}, tilt {sim.torso().tilt():.2f} rad"
    fell_at = sim.time
    assert fell_at < 3.5
    flags = []
    for _ in range(100):
        sim.tick()
        flags.append(sim.fallen)
    assert all(flags)
    assert sim.torso().position[2] < 0.2  # it is lying on the ground
    # stand the torso upright in the air: the fall condition is gone, the flag stays until reset()
    p.resetBasePositionAndOrientation(sim.robot, [0, 0, 0.6], [0, 0, 0, 1], physicsClientId=sim.client)
    p.resetBaseVelocity(sim.robot, [0, 0, 0], [0, 0, 0], physicsClientId=sim.client)
    sim.tick()
    assert sim.torso().position[2] > 0.5 and sim.torso().tilt() < 0.2
    assert sim.fallen
    sim.reset()
    assert not sim.fallen and sim.time == 0.0
    sim.run(3.0)
    assert not sim.fallen
    assert sim.torso().position[2] == pytest.approx(stand.torso_xyz[-1, 2], abs=0.005)


# ================================================================ 10. terrain
TERRAINS = {
    "flat": Terrain("flat"),
    "incline+4": Terrain("incline", incline_deg=4.0),
    "incline-6": Terrain("incline", incline_deg=-6.0),
    "step+1cm": Terrain("step", step_height_m=0.01),
    "step-1cm": Terrain("step", step_height_m=-0.01),
    "rough1cm": Terrain("rough", rough_amplitude_m=0.01),
}
# near the start (beside and behind the robot, which stands at the origin) and ahead of it, on and
# off the 1 cm grid; none within one grid cell before a step edge, where the height field ramps.
RAY_POINTS = [(-0.25, 0.0), (0.0, 0.25), (0.05, -0.3), (0.2, 0.2), (0.2849, -0.13), (0.3, 0.0),
              (0.3333, 0.047), (0.41, -0.2), (0.5678, 0.1234), (0.7, 0.0), (0.85, -0.31), (0.9, 0.6)]


@pytest.fixture(scope="module", params=TERRAINS.values(), ids=TERRAINS.keys())
def terrain_sim(request):
    # a 2 m square of height field instead of 6 m (the ray points stay inside): same layout, built 6x faster
    terrain = request.param
    if terrain.kind != "flat":
        terrain = dataclasses.replace(terrain, size_m=2.0)
    sim = NaoSim(terrain=terrain)
    yield sim
    sim.close()


def test_terrain_height_matches_pybullet_ray_test(terrain_sim):
    sim, terrain = terrain_sim, terrain_sim.terrain
    for x, y in RAY_POINTS:
        hit = p.rayTest([x, y, 1.0], [x, y, -1.0], physicsClientId=sim.client)[0]
        assert hit[0] == sim.ground, f"ray at ({x}, {y}) hit body {hit[0]}"
        assert hit[3][2] == pytest.approx(float(terrain.height(x, y)), abs=0.002), f"at ({x}, {y})"


def test_terrain_is_what_was_asked_for(terrain_sim):
    terrain = terrain_sim.terrain
    ahead = np.linspace(0.35, 0.95, 7)
    start = terrain.height(np.linspace(-0.3, 0.29, 7), 0.0)
    assert np.array_equal(start, np.zeros(7))  # the robot always starts on flat ground
    h = terrain.height(ahead, 0.1)
    if terrain.kind == "incline":
        assert np.diff(h) == pytest.approx(np.full(6, 0.1 * math.tan(math.radians(terrain.incline_deg))))
    elif terrain.kind == "step":
        assert h == pytest.approx(np.full(7, terrain.step_height_m))
    elif terrain.kind == "rough":
        grid_x = np.linspace(0.3, 1.0, 71)
        heights = terrain.height(grid_x[:, None], np.linspace(-0.5, 0.5, 101)[None, :])
        assert 0.5 * terrain.rough_amplitude_m < np.ptp(heights) <= terrain.rough_amplitude_m
    else:
        assert np.array_equal(h, np.zeros(7))


def test_robot_stands_at_the_start_of_each_terrain(terrain_sim, stand):
    sim = terrain_sim
    sim.reset()
    sim.run(3.0)
    assert not sim.fallen
    assert 0.28 < sim.torso().position[2] < 0.36
    assert np.linalg.norm(sim.torso().position[:2]) < 0.01
    assert sim.torso().position[2] == pytest.approx(stand.torso_xyz[-1, 2], abs=0.005)  # as on the plane
    # (no FSR check here: on a height field the box soles chatter on the triangles and the FSR sum jumps
    # by about +-5 N from tick to tick, against 0 on the plane)


@pytest.mark.parametrize("kwargs, match", [
    ({"kind": "ice"}, r"kind.*'ice'"),
    ({"kind": "incline", "incline_deg": 45.0}, r"incline_deg.*45"),
    ({"kind": "incline", "incline_deg": -45.0}, r"incline_deg"),
    ({"kind": "rough", "rough_amplitude_m": -0.01}, r"rough_amplitude_m"),
    ({"kind": "rough", "cell_m": 0.0}, r"cell_m"),
    ({"friction": 0.0}, r"friction"),
])
def test_bad_terrain_parameters_raise_value_error(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Terrain(**kwargs)


# ================================================================ 11. bad NaoSim parameters
@pytest.mark.parametrize("kwargs, error, match", [
    ({"physics_hz": 250, "control_hz": 100}, ValueError, r"physics_hz.*250.*control_hz.*100"),
    ({"physics_hz": 200, "control_hz": 0}, ValueError, r"control_hz"),
    ({"physics_hz": 200, "control_hz": -50}, ValueError, r"control_hz"),
    ({"physics_hz": 200, "control_hz": 12.5}, ValueError, r"control_hz"),
    ({"physics_hz": 0}, ValueError, r"physics_hz"),
    ({"urdf": "/nonexistent/robot.urdf"}, FileNotFoundError, r"/nonexistent/robot\.urdf"),
    ({"initial_posture": "Handstand"}, KeyError, r"Handstand"),
    ({"fraction_max_speed": 0.0}, ValueError, r"fraction_max_speed"),
    ({"position_gain": 1.5}, ValueError, r"position_gain"),
])
def test_bad_sim_parameters_raise_naming_them(kwargs, error, match):
    with pytest.raises(error, match=match):
        NaoSim(**kwargs).close()


def test_physics_hz_multiple_of_control_hz_is_accepted():
    with NaoSim(physics_hz=300, control_hz=50) as sim:
        sim.tick()
        assert sim.time == pytest.approx(0.02)
        sim.run(0.5)
        assert sim.time == pytest.approx(0.52)
        assert not sim.fallen


def test_default_urdf_is_the_committed_file():
    assert default_urdf().read_text(encoding="utf-8").startswith('<?xml version="1.0"?>')
    assert default_urdf().name == "nao.urdf" and default_urdf().parent.name == "urdf"


def test_a_terrain_set_on_a_running_sim_replays_a_sim_made_with_it_bit_for_bit():
    """``set_terrain`` builds the world afresh, so the episodes of a robust objective (flat, then an
    incline, then flat again, on one sim) repeat exactly what fresh sims would do."""
    def pushed(sim):
        sim.push([-15.0, 5.0, 0.0], 0.1)
        for _ in range(150):
            sim.tick()
        return sim.joint_state()[0].tolist(), tuple(sim.torso().position)

    incline = Terrain(kind="incline", incline_deg=6.0, distance_m=0.0)
    with NaoSim() as flat, NaoSim(terrain=incline) as sloped, NaoSim(terrain=incline) as switched:
        on_flat, on_slope = pushed(flat), pushed(sloped)
        assert on_flat != on_slope
        switched.set_terrain(Terrain())
        assert pushed(switched) == on_flat
        switched.set_terrain(incline)
        assert pushed(switched) == on_slope and switched.terrain == incline
        with pytest.raises(ValueError, match="terrain must be a Terrain"):
            switched.set_terrain("flat")
