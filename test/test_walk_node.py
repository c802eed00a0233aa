"""walk_node over DDS, as a user drives it: sim_node (lockstep) + walk_node processes; a Pose2D on
`move_to` walks the robot there, `~/walking` goes true then false, odometry shows the distance."""
import math

import pytest
from geometry_msgs.msg import Pose2D
from nav_msgs.msg import Odometry
from std_msgs.msg import Bool
from std_srvs.srv import Trigger

from checks import paused_odom
from nao_cpg.stages import LOCKSTEP_SIM

pytestmark = pytest.mark.graph
WALK_TIMEOUT = 240.0  # wall s: a 0.5 m walk is ~8 s of sim time, ~2-4 s wall at 2-5x real time


@pytest.fixture(scope="module")
def walk_nodes(module_graph):
    """sim_node (lockstep, started paused) and walk_node, shared by the tests that walk from the origin."""
    module_graph.start("sim_node", params=LOCKSTEP_SIM)
    module_graph.start("walk_node")
    return module_graph


@pytest.fixture
def walk_graph(walk_nodes, ros):
    """The shared graph with the robot reset to StandInit at the origin and the physics running; paused
    again at the end (an idle walk_node answers every tick: the lockstep sim would run on flat out)."""
    walking = ros.listen(Bool, "walk_node/walking", latched=True)
    assert ros.spin_until(lambda: walking.last is not None, 60.0), walk_nodes.log("walk_node")
    assert not walking.last.data
    for service in ("pause_physics", "reset_simulation"):
        assert ros.call(Trigger, service, timeout=30.0).success
    odom = ros.listen(Odometry, "odom")
    assert ros.call(Trigger, "unpause_physics", timeout=30.0).success
    assert ros.spin_until(lambda: odom.last is not None, 60.0), walk_nodes.log("sim_node") + walk_nodes.log("walk_node")
    yield odom, walking
    assert ros.call(Trigger, "pause_physics", timeout=30.0).success


def _xy_yaw(msg):
    q = msg.pose.pose.orientation
    return (msg.pose.pose.position.x, msg.pose.pose.position.y,
            math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z)))


def test_move_to_walks_there_and_walking_goes_false(walk_graph, ros, walk_nodes):
    odom, walking = walk_graph
    x0, y0, _ = _xy_yaw(odom.last)
    pub = ros.publisher(Pose2D, "move_to")
    assert ros.wait_for_subscriber(pub)
    pub.publish(Pose2D(x=0.5, y=0.0, theta=0.0))
    assert ros.spin_until(lambda: walking.last.data, 30.0), walk_nodes.log("walk_node")
    assert ros.spin_until(lambda: not walking.last.data, WALK_TIMEOUT), walk_nodes.log("walk_node")
    x, y, yaw = _xy_yaw(paused_odom(ros, odom))
    assert abs((x - x0) - 0.5) < 0.10 and abs(y - y0) < 0.10 and abs(math.degrees(yaw)) < 10, (x, y, yaw)
    assert odom.msgs[-1].pose.pose.position.z > 0.25  # standing, not fallen


def test_stop_service_ends_the_walk_early(walk_graph, ros):
    odom, walking = walk_graph
    x0 = odom.last.pose.pose.position.x
    pub = ros.publisher(Pose2D, "move_to")
    assert ros.wait_for_subscriber(pub)
    pub.publish(Pose2D(x=2.0, y=0.0, theta=0.0))
    assert ros.spin_until(lambda: walking.last.data, 30.0)
    assert ros.spin_until(lambda: odom.last.pose.pose.position.x - x0 > 0.1, WALK_TIMEOUT)
    response = ros.call(Trigger, "walk_node/stop")
    assert response.success, response.message
    assert ros.spin_until(lambda: not walking.last.data, WALK_TIMEOUT)
    walked = odom.last.pose.pose.position.x - x0
    assert 0.1 < walked < 0.6 and odom.last.pose.pose.position.z > 0.25, walked


def test_a_goal_pose_in_odom_walks_there_and_one_in_another_frame_is_refused(walk_graph, ros, walk_nodes):
    """move_base_simple/goal as naoqi_driver takes it (RViz's goal tool publishes it): a PoseStamped in
    odom is walked to as moveTo; a frame the node cannot place is refused with the reason, and the
    robot stays."""
    from geometry_msgs.msg import Point, Pose, PoseStamped, Quaternion
    from std_msgs.msg import Header

    odom, walking = walk_graph
    pub = ros.publisher(PoseStamped, "move_base_simple/goal")
    assert ros.wait_for_subscriber(pub)
    x0, y0, _ = _xy_yaw(odom.last)
    pub.publish(PoseStamped(header=Header(frame_id="map"), pose=Pose(position=Point(x=x0 + 0.3))))
    log = lambda: walk_nodes.log("walk_node")  # noqa: E731
    assert ros.spin_until(lambda: "frame_id 'map' is not odom" in log(), 30.0), log()
    assert not walking.last.data
    pub.publish(PoseStamped(header=Header(frame_id="odom"),
                            pose=Pose(position=Point(x=x0 + 0.3, y=y0), orientation=Quaternion(w=1.0))))
    assert ros.spin_until(lambda: walking.last.data, 30.0), walk_nodes.log("walk_node")
    assert ros.spin_until(lambda: not walking.last.data, WALK_TIMEOUT), walk_nodes.log("walk_node")
    x, y, yaw = _xy_yaw(paused_odom(ros, odom))
    assert abs(x - (x0 + 0.3)) < 0.10 and abs(y - y0) < 0.10 and abs(math.degrees(yaw)) < 10, (x, y, yaw)


def test_gait_parameters_set_at_run_time_take_effect_at_the_next_goal(ros, graph, module_graph):
    """`ros2 param set /walk_node step_period_s 0.6`: refused whole if WalkParameters refuses it, else
    the next goal walks with it (a slower step period walks the same distance in more time)."""
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import DescribeParameters, SetParameters
    from trajectory_msgs.msg import JointTrajectory

    from nao_cpg import cdr

    def set_period(value: float):
        v = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
        request = SetParameters.Request(parameters=[Parameter(name="step_period_s", value=v)])
        return ros.call(SetParameters, "walk_node/set_parameters", request, timeout=30.0).results[0]

    # each walk as walk_node's commands show it, in sim time (exact, however late this node reads them):
    # a run of ticks whose commands move joints, ended by an idle (empty) command
    runs: list[list[float]] = []  # [first, last] sim time of each run
    idle = [0.0]  # the newest idle command's sim time

    def on_command(data: bytes) -> None:
        t, joints = cdr.read_trajectory_head(data)
        if not joints:
            idle[0] = t
        elif runs and t - runs[-1][1] < 0.015:
            runs[-1][1] = t
        else:
            runs.append([t, t])
    ros.subscribe(JointTrajectory, "joint_trajectory", on_command, depth=5000, raw=True)

    def walk_s() -> float:
        n = len(runs)
        pub.publish(Pose2D(x=0.3, y=0.0, theta=0.0))
        assert ros.spin_until(lambda: len(runs) > n and idle[0] > runs[-1][1], WALK_TIMEOUT), graph.log("walk_node")
        assert len(runs) == n + 1
        return runs[-1][1] - runs[-1][0]

    # open loop: with odometry feedback a walk re-plans from odom, which comes on a topic of its own,
    # at a tick that varies from run to run (durations varied by 1.3 s)
    module_graph.stop()  # the shared walk graph (walk_nodes) goes: the names are the same
    graph.start("sim_node", params={"lockstep": True, "real_time_factor": 0.0, "lockstep_timeout_s": 5.0})
    graph.start("walk_node", params={"odometry_feedback": False})
    pub = ros.publisher(Pose2D, "move_to")
    assert ros.wait_for_subscriber(pub, 60.0)
    refused = set_period(-1.0)
    assert not refused.successful and "walk parameters" in refused.reason, refused.reason
    described = ros.call(DescribeParameters, "walk_node/describe_parameters",
                         DescribeParameters.Request(names=["step_period_s"]), timeout=30.0).descriptors[0]
    assert not described.read_only
    walk_s()  # the first walk starts from the sim's start posture (moveInit); the second from the last
    quick = walk_s()
    assert set_period(0.6).successful
    assert ros.spin_until(lambda: "gait step_period_s 0.6: from the next goal" in graph.log("walk_node"), 10.0)
    slow = walk_s()
    print(f"0.3 m: {quick:.2f} s with 0.42 s steps, {slow:.2f} s with 0.6 s steps")
    assert slow > quick * 1.2  # (the start and stop of a walk do not slow down)
