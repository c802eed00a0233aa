"""The CPG walker steered over ROS as NAOqi's move is: `nao-cpg calibrate` measures the walker's map
from cmd_vel to its inputs and stores it in the model file; cpg_node (beside a lockstep sim_node)
then follows a cmd_vel sequence published like `ros2 topic pub /cmd_vel`: it walks with inputs set
as parameters (~/start), walks faster or slower as asked, holds its heading (IMU feedback) or turns at
the rate asked, and stands at 0, 0; `nao-cpg walk --course` walks a right angle with the same model and
the report draws its path."""
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from geometry_msgs.msg import Twist, Vector3
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from std_msgs.msg import Bool
from std_srvs.srv import Trigger

from nao_cpg import cpg
from nao_cpg.cpg.calibration import Calibration
from nao_cpg.stages import LOCKSTEP_SIM
from nao_cpg.stages.course import STEERED_PARAMS, parse_course
from nao_cpg.stages.report import write_report
from nao_cpg.stages.walk import walk_cpg
from nao_cpg.nodes.messages import paused_after
from nao_cpg.stamps import stamp_seconds

from checks import calibrated_model, check_walk_bag, odom_pose, turn_rate

pytestmark = pytest.mark.graph
WALL_TIMEOUT = 300.0  # wall s for the sequence's ~40 s of sim time in lockstep


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory):
    return calibrated_model(tmp_path_factory.mktemp("calibrated"))


def test_calibration_is_stored_with_the_model_and_grows_with_the_swing(calibrated):
    path, calibration = calibrated
    assert Calibration.from_dict(cpg.load(path).calibration) == calibration
    low, high = calibration.vx_range
    assert low < 0.07 < 0.1 < high, calibration  # the teacher walks 0.094 m/s
    assert calibration.turn_gain[-1] > 0.1  # rad/s per unit of turn, at the fastest key


def test_cpg_node_follows_a_cmd_vel_sequence(calibrated, graph, ros):
    path, calibration = calibrated
    graph.start("sim_node", params={**LOCKSTEP_SIM, "lockstep_timeout_s": 10.0})  # paused: the legs start it
    graph.start("cpg_node", params={"use_sim_time": True, "model_file": str(path), **STEERED_PARAMS})
    odom = ros.listen(Odometry, "odom", depth=5000)
    fallen = ros.listen(Bool, "fallen", maxlen=10, latched=True)
    running = ros.listen(Bool, "cpg_node/running", maxlen=10, latched=True)
    pub = ros.publisher(Twist, "cmd_vel")
    assert ros.spin_until(lambda: ros.node.count_publishers("odom") > 0 and running.last is not None
                          and pub.get_subscription_count() > 0, 60.0), graph.log("cpg_node")

    def set_parameter(node: str, name: str, value: ParameterValue) -> None:
        result = ros.call(SetParameters, f"{node}/set_parameters",
                          SetParameters.Request(parameters=[Parameter(name=name, value=value)]), timeout=60.0)
        assert result.results[0].successful, result.results[0].reason

    def leg(command, sim_s: float) -> float:
        """``command()`` sent with the physics paused, then ``sim_s`` of sim time to the tick the sim
        pauses itself after (a loaded machine's odom comes seconds late: the leg is timed by the sim):
        the sim time it began at."""
        t0, _ = paused_after(ros.call(Trigger, "pause_physics", timeout=30.0).message)
        command()
        assert ros.delivered(pub, 30.0)  # (a ~/start call has been answered already)
        set_parameter("sim_node", "pause_at_s", ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                                                double_value=t0 + sim_s))
        assert ros.call(Trigger, "unpause_physics", timeout=30.0).success
        assert ros.spin_until(lambda: odom.last is not None
                              and stamp_seconds(odom.last.header.stamp) >= t0 + sim_s - 1e-6
                              or fallen.last.data, WALL_TIMEOUT), graph.log("cpg_node")
        return t0

    # a walker input set as a parameter: ~/start walks with it
    set_parameter("cpg_node", "sagittal", ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=0.5))
    t0 = leg(lambda: ros.call(Trigger, "cpg_node/start", timeout=30.0).success, 10.0)
    half = np.array([odom_pose(m) for m in odom.msgs if t0 + 5.0 <= stamp_seconds(m.header.stamp) <= t0 + 10.0])
    v_param = math.hypot(*(half[-1, 1:3] - half[0, 1:3])) / (half[-1, 0] - half[0, 0])
    v_calibrated = float(np.interp(0.5, [k.sagittal for k in calibration.keys], calibration.vx))
    print(f"parameter sagittal 0.5: {v_param:.3f} m/s (calibrated {v_calibrated:.3f})")
    assert not fallen.last.data and abs(v_param - v_calibrated) < 0.015
    slow, fast, wz = 0.05, 0.09, 0.3
    assert calibration.wz_max(fast) >= wz, calibration
    sequence = [(slow, 0.0, 14.0), (fast, wz, 8.0), (fast, 0.0, 10.0), (fast, -wz, 8.0), (0.0, 0.0, 6.0)]
    period = 1.0 / cpg.load(path).fundamental_hz
    legs = []
    for vx, w, sim_s in sequence:
        t0 = leg(lambda: pub.publish(Twist(linear=Vector3(x=vx), angular=Vector3(z=w))), sim_s)
        assert not fallen.last.data, f"fell during cmd_vel ({vx}, {w})"
        poses = np.array([odom_pose(m) for m in odom.msgs if t0 <= stamp_seconds(m.header.stamp) <= t0 + sim_s])
        poses[:, 3] = np.unwrap(poses[:, 3])
        rate = turn_rate(poses, t0, period)
        half = poses[poses[:, 0] >= t0 + sim_s / 2]
        speed = math.hypot(*(half[-1, 1:3] - half[0, 1:3])) / (half[-1, 0] - half[0, 0])
        late = turn_rate(half, t0 + sim_s / 2 - 2 * period, period)
        legs.append((speed, rate, late))
        print(f"cmd_vel ({vx}, {w:+.3f}): {speed:.3f} m/s over the second half of {sim_s} s, turning "
              f"{rate:+.3f} rad/s from 2 cycles on, {late:+.3f} rad/s over the second half")
        assert running.last.data
    (v_slow, _, _), (_, left, _), (v_fast, _, straight), (_, right, _), (v_stop, _, _) = legs
    assert abs(v_slow - slow) < 0.25 * slow and abs(v_fast - fast) < 0.25 * fast
    # straight after a turn: the hold counts from the heading the body has when the command comes (as
    # NAOqi's move does: what a turn fell short of is not made up), settles the turn's ramp-out, then holds
    assert abs(straight) < 0.01, f"the straight leg turned {straight:+.3f} rad/s over its second half"
    assert abs(left - wz) < 0.2 * wz and abs(right + wz) < 0.2 * wz
    assert v_stop < 0.01, "0, 0 stops the walk"


def test_a_course_turns_a_right_angle_and_the_report_draws_its_path(calibrated, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    shutil.copy(calibrated[0], out / "cpg.yaml")
    lines = []
    walked = walk_cpg(out, course=parse_course(["0.08,0,4", "0.08,0.3,5.24", "0,0,3"]), log=lines.append)
    print("\n".join(line for line in lines if "leg" in line))
    assert not walked.fell and walked.walk_s == pytest.approx(12.24, abs=0.011)
    straight, turn, stop = walked.course
    assert abs(straight["turned_deg"]) < 5 and abs(turn["turned_deg"] - 90.0) < 18.0  # ±20 % of 0.3 rad/s
    assert stop["speed_m_s"] < 0.05
    check_walk_bag(walked, cpg.load(out / "cpg.yaml").joints)
    assert yaml.safe_load((out / "walk_course.yaml").read_text())["course"] == walked.course
    assert Path(walked.figure).stat().st_size > 10_000
    report = write_report(out, gif=False, log=print).path.read_text()
    assert "## The steered CPG walker (cmd_vel)" in report and "](figures/walk_course_path.png)" in report
