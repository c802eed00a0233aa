"""sim_node's topics, commands and services on one shared sim_node (module scope, real_time_factor
4, reset before each test and paused after it), used from this process as a ROS 2 user would: joint
states and sensors, setAngles and timed trajectories, limits, bad messages, reset, pause, fallen,
robot_description and TF (docs/contract.md, "sim_node")."""
from __future__ import annotations

import math
import time

import numpy as np
import pytest
from geometry_msgs.msg import PointStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu
from std_msgs.msg import Bool, Float32, Float32MultiArray

from nao_cpg import model
from nao_cpg.nodes.messages import reset_at
from simnode import (FSR_NAMES, JOINT, NAMES, STAND, START_TIMEOUT, TICK, Sim, crossing_time, set_angles,
                     t_of, trajectory)

pytestmark = pytest.mark.graph


# =========================================================== tests on one shared sim_node
@pytest.fixture(scope="module")
def shared_sim_proc(module_graph):
    # 4x real time, not flat out: a flat-out sim burns a core and floods this process on a loaded machine
    return module_graph.start("sim_node", params={"real_time_factor": 4.0}, log="sim_node")


@pytest.fixture
def sim(shared_sim_proc, module_graph, ros):
    """The shared sim_node (no namespace), reset to StandInit at the origin and settled."""
    s = Sim(ros, "", shared_sim_proc, module_graph)
    s.trigger("unpause_physics", timeout=START_TIMEOUT)  # paused between tests (flat out, it burns a core)
    s.wait_first()
    s.reset()
    yield s
    s.alive()
    s.trigger("pause_physics")


def test_joint_states_all_joints_stamped_with_sim_time(sim, ros):
    clock = sim.listen(Clock, "clock")
    assert ros.spin_until(lambda: clock.last is not None, 10.0), "no clock"  # published once subscribed
    first_clock = t_of(clock.msgs[0])
    sim.js.clear()
    # joint_states still queued from before the clock was heard can come first on a loaded machine:
    # run until half a second of them follows the first clock
    sim.run_until(first_clock + 0.5)
    msgs = list(sim.js.msgs)
    last = msgs[-1]
    assert tuple(last.name) == NAMES, "joint_states must list the 26 NAOqi joints in NAOqi's Body order"
    assert len(NAMES) == 26
    for field in ("position", "velocity", "effort"):
        values = getattr(last, field)
        assert len(values) == 26 and all(math.isfinite(v) for v in values), field
    # standing still in StandInit: positions at the posture, small velocities, gravity torques
    q = sim.positions()
    assert all(abs(q[n] - STAND[n]) < 0.05 for n in NAMES), {n: round(q[n] - STAND[n], 3) for n in NAMES}
    assert max(abs(v) for v in last.velocity) < 0.2
    assert max(abs(e) for e in last.effort) > 0.05, "no joint carries any torque while standing?"
    # one joint_states per control tick, stamped with sim time == the clock topic
    stamps = np.array([t_of(mm) for mm in msgs])
    assert np.allclose(np.diff(stamps), TICK, atol=1e-6), "joint_states skipped or repeated a tick"
    assert ros.spin_until(lambda: clock.last is not None and t_of(clock.last) >= stamps[-1], 10.0)
    clocks = [round(t_of(c), 6) for c in clock.msgs]
    ticks = set(np.round(stamps, 6))
    heard = [t for t in clocks if stamps[0] - 1e-6 <= t <= stamps[-1] + 1e-6]
    assert len(heard) >= 10, f"{len(heard)} clock messages within the joint_states' half second"
    assert all(t in ticks for t in heard), "clock does not carry the joint_states stamps"
    ct = np.array([t_of(c) for c in clock.msgs])
    assert np.all(np.diff(ct) > 0), "clock must advance"


def test_standing_sensors(sim, ros):
    topics = {"odom": Odometry, "imu": Imu, "fsr": Float32MultiArray, "cop": PointStamped,
              "com": PointStamped, "fallen": Bool, "support_margin": Float32}
    ls = {k: sim.listen(t, k) for k, t in topics.items()}
    sim.run_for(0.5)
    assert ros.spin_until(lambda: all(v.last is not None for v in ls.values()), 10.0), \
        [k for k, v in ls.items() if v.last is None]
    js_stamps = {round(t_of(mm), 6) for mm in sim.js.msgs}

    odom = ls["odom"].last
    assert odom.header.frame_id == "odom" and odom.child_frame_id == "base_link"
    p = odom.pose.pose.position
    assert 0.30 < p.z < 0.34, f"torso height {p.z:.3f} m standing"
    assert abs(p.x) < 0.03 and abs(p.y) < 0.03, "the robot starts at the origin"
    o = odom.pose.pose.orientation
    assert abs(o.w) > 0.99, "the torso stands upright"
    tw = odom.twist.twist.linear
    assert math.sqrt(tw.x ** 2 + tw.y ** 2 + tw.z ** 2) < 0.05

    imu = ls["imu"].last
    # the accelerometer of a standing robot: +g up, on average over the last 0.2 s (a tick's reading jitters)
    a = np.mean([[m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z]
                 for m in list(ls["imu"].msgs)[-20:]], axis=0)
    assert abs(a[2] - 9.81) < 0.5 and abs(a[0]) < 1.0 and abs(a[1]) < 1.0, a
    g = imu.angular_velocity
    assert max(abs(g.x), abs(g.y), abs(g.z)) < 0.2
    assert abs(imu.orientation.w) > 0.99

    fsr = ls["fsr"].last
    assert len(fsr.data) == 8
    assert len(fsr.layout.dim) == 1 and fsr.layout.dim[0].size == 8
    assert fsr.layout.dim[0].label.split(",") == FSR_NAMES, fsr.layout.dim[0].label
    weight = model.total_mass() * 9.81
    assert abs(sum(fsr.data) - weight) < 0.1 * weight, f"FSR sum {sum(fsr.data):.1f} N, weight {weight:.1f} N"
    assert sum(fsr.data[:4]) > 0.3 * weight and sum(fsr.data[4:]) > 0.3 * weight, "stands on both feet"
    assert all(v >= 0 for v in fsr.data)

    cop, com = ls["cop"].last, ls["com"].last
    for pt in (cop, com):
        assert pt.header.frame_id == "odom"
    assert abs(cop.point.x) < 0.08 and abs(cop.point.y) < 0.06 and abs(cop.point.z) < 0.01, cop.point
    assert abs(com.point.x) < 0.05 and abs(com.point.y) < 0.03 and 0.2 < com.point.z < 0.35, com.point
    assert abs(com.point.x - cop.point.x) < 0.03 and abs(com.point.y - cop.point.y) < 0.03, \
        "standing still, the CoM is above the CoP"

    assert 0.04 < ls["support_margin"].last.data < 0.12, "the CoP several cm inside the support polygon"
    assert not any(mm.data for mm in ls["fallen"].msgs), "fallen while standing"
    print(f"standing: torso z {p.z:.4f} m, imu a_z {a[2]:.3f} m/s2, fsr sum {sum(fsr.data):.2f} N "
          f"(weight {weight:.2f} N), cop ({cop.point.x:.4f}, {cop.point.y:.4f}), "
          f"com ({com.point.x:.4f}, {com.point.y:.4f}, {com.point.z:.4f})")
    for k in ("odom", "imu", "cop", "com"):
        assert round(t_of(ls[k].last), 6) in js_stamps or t_of(ls[k].last) > max(js_stamps), \
            f"{k} is not stamped with the sim time of joint_states"




def test_set_angles_moves_at_fraction_of_max_speed_others_keep_targets(sim, ros):
    pub = sim.publisher()
    assert ros.wait_for_subscriber(pub)
    t_cmd = sim.now
    sim.command(pub, set_angles(["LShoulderPitch"], [0.0]), "LShoulderPitch")
    sim.run_for(0.15)
    # does not stop the left arm
    sim.command(pub, set_angles(["RShoulderPitch", "HeadYaw"], [0.9, 0.3]), "RShoulderPitch")
    sim.run_for(1.0)
    t, x = sim.series("LShoulderPitch", since=t_cmd)
    speed = 1.0 / (crossing_time(t, x, 0.2) - crossing_time(t, x, 1.2))
    expected = 0.3 * JOINT["LShoulderPitch"].max_velocity  # fraction_max_speed 0.3 x 8.26797 rad/s
    moving = crossing_time(t, x, 0.05) - crossing_time(t, x, 1.35)
    print(f"setAngles LShoulderPitch 1.4 -> 0.0: mean speed {speed:.3f} rad/s (expected {expected:.3f}), "
          f"{moving:.3f} s from 1.35 to 0.05 rad (expected {1.3 / expected:.3f} s)")
    assert abs(speed - expected) < 0.15 * expected
    assert abs(moving - 1.3 / expected) < 0.15 * 1.3 / expected
    q = sim.positions()
    targets = dict(STAND, LShoulderPitch=0.0, RShoulderPitch=0.9, HeadYaw=0.3)
    off = {n: round(q[n] - targets[n], 3) for n in NAMES if abs(q[n] - targets[n]) > 0.03}
    assert not off, f"joints away from their targets: {off}"
    # the left arm kept moving after the second command
    assert abs(q["LShoulderPitch"]) < 0.02


def test_fraction_max_speed_parameter_at_run_time(sim, ros, params):
    pub = sim.publisher()
    assert ros.wait_for_subscriber(pub)
    assert params.set("fraction_max_speed", 0.6).successful
    t_cmd = sim.now
    sim.command(pub, set_angles(["LShoulderPitch"], [0.0]), "LShoulderPitch")
    sim.run_for(0.6)
    t, x = sim.series("LShoulderPitch", since=t_cmd)
    speed = 1.0 / (crossing_time(t, x, 0.2) - crossing_time(t, x, 1.2))
    expected = 0.6 * JOINT["LShoulderPitch"].max_velocity
    assert abs(speed - expected) < 0.15 * expected, f"{speed:.3f} rad/s at fraction 0.6, expected {expected:.3f}"


def test_timed_trajectory_reaches_each_point_at_its_time(sim, ros):
    pub = sim.publisher()
    assert ros.wait_for_subscriber(pub)
    names = ["LShoulderPitch", "LElbowYaw"]
    points = [(0.4, [1.0, -1.0]), (0.8, [0.6, -0.6]), (1.4, [1.2, -1.2])]  # 1 rad/s
    # Sent while paused, the trajectory starts at a known sim time: the sim pauses after stepping
    # past its last published state, so "now" for the trajectory is that stamp + one tick.
    sim.pause()
    t_cmd = sim.now
    pub.publish(trajectory(names, points))
    ros.spin_for(0.3)
    sim.trigger("unpause_physics")
    sim.run_for(1.8)
    t0 = t_cmd + TICK
    errors = []
    for j, name in enumerate(names):
        t, x = sim.series(name, since=t_cmd)
        for tp, pos in points:
            got = float(np.interp(t0 + tp, t, x))
            errors.append(got - pos[j])
            assert abs(got - pos[j]) < 0.04, f"{name} at t={tp} s: {got:.3f} rad, wanted {pos[j]}"
        assert abs(x[-1] - points[-1][1][j]) < 0.02, f"{name} did not end at the last point"
    print(f"timed trajectory: errors at the points' times {np.round(errors, 4).tolist()} rad")
    q = sim.positions()
    assert abs(q["RShoulderPitch"] - STAND["RShoulderPitch"]) < 0.03, "an unnamed joint moved"


def test_targets_beyond_limits_are_clipped(sim, ros):
    pub = sim.publisher()
    assert ros.wait_for_subscriber(pub)
    sim.command(pub, set_angles(["LShoulderPitch", "HeadYaw", "LElbowRoll"], [3.0, -5.0, 1.0]), "HeadYaw")
    sim.run_for(1.2)  # HeadYaw needs 0.84 s at 0.3 x max speed
    q = sim.positions()
    for name, end in (("LShoulderPitch", JOINT["LShoulderPitch"].upper), ("HeadYaw", JOINT["HeadYaw"].lower),
                      ("LElbowRoll", JOINT["LElbowRoll"].upper)):
        assert abs(q[name] - end) < 0.03, f"{name} at {q[name]:.4f}, its limit is {end}"
    # a timed trajectory is clipped too
    sim.command(pub, trajectory(["RElbowRoll"], [(0.3, [3.0])]), "RElbowRoll")
    sim.run_for(0.8)
    assert abs(sim.positions()["RElbowRoll"] - JOINT["RElbowRoll"].upper) < 0.03


def test_rhipyawpitch_follows_lhipyawpitch(sim, ros):
    pub = sim.publisher()
    assert ros.wait_for_subscriber(pub)
    sim.command(pub, set_angles(["LHipYawPitch"], [-0.2]), "LHipYawPitch")
    sim.run_for(0.8)
    q = sim.positions()
    assert abs(q["LHipYawPitch"] + 0.2) < 0.03 and abs(q["RHipYawPitch"] + 0.2) < 0.03, \
        (q["LHipYawPitch"], q["RHipYawPitch"])
    pub.publish(set_angles(["RHipYawPitch"], [0.3]))  # the slave alone: it keeps following its master
    sim.command(pub, set_angles(["HeadYaw"], [0.3]), "HeadYaw")  # landed after the slave's command
    sim.run_for(0.5)
    q = sim.positions()
    assert abs(q["RHipYawPitch"] + 0.2) < 0.03 and abs(q["LHipYawPitch"] + 0.2) < 0.03, \
        (q["LHipYawPitch"], q["RHipYawPitch"])


BAD_INPUT = {
    # case: (names, points, words of the warning)
    "unknown joint": (["LShoulderPitch", "LFoo"], [(0.0, [0.0, 0.1])], ["LFoo"]),
    "NaN": (["LShoulderPitch", "RShoulderPitch"], [(0.0, [0.0, math.nan])], ["NaN"]),
    "inf": (["LShoulderPitch", "RShoulderPitch"], [(0.0, [0.0, math.inf])], ["inf"]),
    "NaN in a later point": (["LShoulderPitch"], [(0.3, [0.5]), (0.6, [math.nan])], ["NaN"]),
    "too few positions": (["LShoulderPitch", "RShoulderPitch"], [(0.0, [0.0])], ["1 positions", "2 joint_names"]),
    "too many positions": (["LShoulderPitch"], [(0.5, [0.0]), (1.0, [0.0, 0.3])], ["2 positions", "1 joint_names"]),
    "velocities not one per joint": (["LShoulderPitch", "RShoulderPitch"], [(0.5, [0.0, 0.1], [0.2])],
                                     ["1 velocities", "2 joint_names"]),
}


@pytest.mark.parametrize("case", list(BAD_INPUT))
def test_bad_trajectory_is_rejected_whole_with_a_warning(sim, ros, case):
    names, points, words = BAD_INPUT[case]
    pub = sim.publisher()
    assert ros.wait_for_subscriber(pub)
    warnings_before = sim.log().count("joint_trajectory rejected")
    before = sim.positions()
    pub.publish(trajectory(names, points))
    assert ros.spin_until(lambda: sim.log().count("joint_trajectory rejected") > warnings_before, 10.0), \
        f"no warning for a trajectory with {case}"
    warning = [ln for ln in sim.log().splitlines() if "joint_trajectory rejected" in ln][-1]
    assert "WARN" in warning
    for word in words:
        assert word in warning, f"the warning does not say {word!r}: {warning}"
    count = sim.js.count
    sim.run_for(0.5)  # keeps publishing ...
    assert sim.js.count > count + 20
    q = sim.positions()  # ... and nothing moved
    moved = {n: round(q[n] - before[n], 3) for n in NAMES if abs(q[n] - before[n]) > 0.01}
    assert not moved, f"joints moved after a rejected trajectory ({case}): {moved}"


def test_reset_simulation_mid_motion_back_to_standinit_at_origin(sim, ros):
    pub = sim.publisher()
    odom, fallen, clock = sim.listen(Odometry, "odom"), sim.listen(Bool, "fallen"), sim.listen(Clock, "clock")
    assert ros.wait_for_subscriber(pub)
    # throw the robot over: bend forward fast, arms up
    pub.publish(trajectory(["LHipPitch", "RHipPitch", "LShoulderPitch", "RShoulderPitch", "LKneePitch", "RKneePitch"],
                           [(0.25, [-1.4, -1.4, -1.0, -1.0, 0.0, 0.0])]))
    assert ros.spin_until(lambda: fallen.last is not None and fallen.last.data, 20.0), "the robot did not fall"
    sim.run_for(0.2)  # fallen (torso too low or tilted past 46 deg): far from StandInit, however it went down
    # in motion at the reset
    sim.command(pub, set_angles(["LShoulderPitch", "RShoulderPitch"], [1.8, 1.8]), "LShoulderPitch")
    sim.run_for(0.05)
    t_reset = reset_at(sim.trigger("reset_simulation").message)
    sim.run_until(t_reset + 0.6)  # states from before the reset may still be on their way
    q = sim.positions()
    off = {n: round(q[n] - STAND[n], 4) for n in NAMES if abs(q[n] - STAND[n]) > 0.02}
    assert not off, f"not back in StandInit after reset: {off}"
    pos = odom.last.pose.pose.position
    assert abs(pos.x) < 0.01 and abs(pos.y) < 0.01 and 0.30 < pos.z < 0.34, (pos.x, pos.y, pos.z)
    assert not fallen.last.data, "still fallen after reset"
    ct = np.array([t_of(c) for c in clock.msgs])
    assert np.all(np.diff(ct) > 0), "the clock jumped back at the reset"
    assert sim.now > t_reset


def test_pause_at_pauses_right_after_the_state_of_that_time(sim, ros, params):
    sim.pause()  # set while paused: the sim cannot run past it first
    at = round(sim.now + 0.5, 6)
    assert params.set("pause_at_s", at).successful
    sim.trigger("unpause_physics")
    assert ros.spin_until(lambda: sim.now >= at - 1e-9, 20.0), f"sim time did not reach {at}"
    sim.drain()
    assert sim.now == pytest.approx(at, abs=1e-6), "the last state published is the one of pause_at_s"
    count = sim.js.count
    ros.spin_for(0.5)
    assert sim.js.count == count, "joint_states went on after pause_at_s"
    sim.trigger("unpause_physics")
    sim.run_for(0.3)  # on from there, not paused again
    result = params.set("pause_at_s", -1.0)
    assert not result.successful and "pause_at_s" in result.reason


def test_pause_and_unpause_physics(sim, ros):
    clock = sim.listen(Clock, "clock")
    sim.run_for(0.2)
    sim.pause()  # and what was on its way has come
    ros.spin_for(0.1)
    n_js, n_clock, t_paused = sim.js.count, clock.count, sim.now
    ros.spin_for(0.7)
    assert sim.js.count == n_js and clock.count == n_clock, "joint_states/clock went on while paused"
    assert sim.now == t_paused
    sim.trigger("unpause_physics")
    assert ros.spin_until(lambda: sim.now > t_paused + 0.2, 10.0), "sim time did not resume"
    assert t_of(clock.last) > t_paused


def test_a_first_point_at_time_zero_is_the_start(sim, ros):
    """The ROS convention: a first point at time_from_start 0 is "from here"; accepted, followed."""
    pub = sim.publisher()
    assert ros.wait_for_subscriber(pub)
    warnings_before = sim.log().count("joint_trajectory rejected")
    here = sim.positions()["LShoulderPitch"]
    sim.command(pub, trajectory(["LShoulderPitch"], [(0.0, [here]), (0.5, [here - 0.6])]), "LShoulderPitch")
    sim.run_for(0.8)
    assert sim.positions()["LShoulderPitch"] == pytest.approx(here - 0.6, abs=0.02)
    assert sim.log().count("joint_trajectory rejected") == warnings_before


def test_rejected_messages_are_logged_short_and_throttled(sim, ros):
    """100 messages naming 10,000 unknown joints in about a second: a line or two, each short."""
    pub = sim.publisher()
    assert ros.wait_for_subscriber(pub)
    before = sim.log().count("joint_trajectory rejected")
    names = [f"NoSuchJoint{k}" for k in range(10_000)]
    bad = set_angles(names, [0.0] * len(names))
    for _ in range(100):
        pub.publish(bad)
        ros.spin_for(0.01)
    assert ros.spin_until(lambda: sim.log().count("joint_trajectory rejected") > before, 10.0)
    sim.run_for(0.5)  # the sim lives on
    lines = [ln for ln in sim.log().splitlines() if "joint_trajectory rejected" in ln][before:]
    assert 1 <= len(lines) <= 2, f"{len(lines)} warnings for 100 bad messages (throttled to one per 5 s)"
    assert all(len(ln) < 400 for ln in lines), max(lines, key=len)
    assert "NoSuchJoint0" in lines[0] and "9997 more" in lines[0], lines[0]


def test_absurd_rates_are_refused_and_a_new_rate_counts_from_the_next_tick(sim, ros, params):
    for bad in (math.nan, math.inf, 1e-9, -1.0, 1000.0):
        result = params.set("real_time_factor", bad)
        assert not result.successful and "real_time_factor" in result.reason, (bad, result.reason)
    for name in ("lockstep_timeout_s", "pause_at_s", "fraction_max_speed"):
        result = params.set(name, math.nan)
        assert not result.successful and name in result.reason, (name, result.reason)
    assert params.set("real_time_factor", 0.01).successful  # a tick per second of wall time
    sim.drain(quiet=0.05)
    wall0, t0 = time.monotonic(), sim.now
    sim.trigger("pause_physics", timeout=3.0)  # answered at once, whatever the rate
    sim.trigger("unpause_physics", timeout=3.0)
    assert time.monotonic() - wall0 < 3.0
    assert params.set("real_time_factor", 1.0).successful
    n = sim.js.count
    assert ros.spin_until(lambda: sim.js.count >= n + 2, 5.0)  # the slow tick in progress has ended
    wall1, t1 = time.monotonic(), sim.now
    ros.spin_for(2.0)
    rate = (sim.now - t1) / (time.monotonic() - wall1)
    assert 0.6 < rate < 1.4, f"sim s per wall s after setting real_time_factor 1.0 back: {rate:.2f}"
    assert t1 > t0


def test_fallen_is_latched_sent_on_change_and_pause_on_fall_stops_at_the_fall(sim, ros, params):
    fallen = sim.listen(Bool, "fallen")
    assert ros.spin_until(lambda: fallen.last is not None, 10.0), "a late subscriber did not get fallen at once"
    sim.run_for(0.5)
    assert [mm.data for mm in fallen.msgs] == [False], "fallen is sent on change, not every tick"
    pub = sim.publisher()
    assert ros.wait_for_subscriber(pub)
    assert params.set("pause_on_fall", True).successful
    pub.publish(trajectory(["LHipPitch", "RHipPitch", "LShoulderPitch", "RShoulderPitch", "LKneePitch",
                            "RKneePitch"], [(0.25, [-1.4, -1.4, -1.0, -1.0, 0.0, 0.0])]))
    assert ros.spin_until(lambda: fallen.last.data, 20.0), "the robot did not fall"
    sim.drain()
    answer = sim.trigger("pause_physics").message
    assert f"after the state of t={sim.now:.9f} s (fallen: true)" in answer, (answer, sim.now)
    count = sim.js.count
    ros.spin_for(0.5)
    assert sim.js.count == count, "the sim went on after the fall"
    late = ros.listen(Bool, "fallen", latched=True)
    assert ros.spin_until(lambda: late.last is not None and late.last.data, 5.0)
    sim.trigger("reset_simulation")  # paused: fallen goes false at once, not at the next tick
    assert ros.spin_until(lambda: not fallen.last.data, 5.0)
    assert [mm.data for mm in fallen.msgs] == [False, True, False]


def test_robot_description_reaches_a_late_subscriber_and_tf_is_on_where_tf2_msgs_is(sim, ros, module_graph):
    """robot_description is latched: a subscriber that comes long after the start gets the URDF the
    sim runs. /tf and /tf_static come where tf2_msgs can be imported; here (it is not a wheel) the
    log says once why TF is off."""
    from std_msgs.msg import String

    from nao_cpg.files import package_file
    from nao_cpg.model.tf import TfTree

    description = ros.listen(String, "robot_description", latched=True)
    assert ros.spin_until(lambda: description.last is not None, 20.0), "no robot_description"
    assert description.last.data == package_file("urdf/nao.urdf").read_text()
    assert TfTree(description.last.data).static()
    try:
        from tf2_msgs.msg import TFMessage
    except ImportError:
        assert module_graph.log("sim_node").count("TF is off: tf2_msgs cannot be imported") == 1
        return
    tf = ros.listen(TFMessage, "tf")
    static = ros.listen(TFMessage, "tf_static", latched=True)
    assert ros.spin_until(lambda: tf.last is not None and static.last is not None, 20.0)
    assert {t.child_frame_id for t in tf.last.transforms} >= {"base_footprint", "base_link", "l_ankle"}
