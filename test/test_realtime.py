"""The graph in real time, as a user starts it by hand: sim_node with its params file's defaults
(free running, real_time_factor 1.0) and a controller on use_sim_time. The same walks as the
lockstep tests: a controller that falls behind answers the newest state and follows sim time
(nao_cpg.nodes.ahead), so the robot walks on a busy machine too. The CPG walker follows cmd_vel
in real time as in lockstep."""
import math
from pathlib import Path

import numpy as np
import pytest
from geometry_msgs.msg import Pose2D, Twist, Vector3
from nav_msgs.msg import Odometry
from std_msgs.msg import Bool
from std_srvs.srv import Trigger
from nao_cpg import cpg
from nao_cpg.stamps import stamp_seconds

from checks import calibrated_model, odom_pose, turn_rate

pytestmark = [pytest.mark.graph, pytest.mark.realtime]  # ./run test: beside no other graph
SIM_PARAMS = Path(__file__).resolve().parents[1] / "config" / "sim_node.yaml"
WALL_TIMEOUT = 120.0  # wall s for walks of 15-20 s of sim time in real time


def _t(msg) -> float:
    return stamp_seconds(msg.header.stamp)



@pytest.fixture
def real_time_sim(graph, ros):
    graph.start("sim_node", params_file=SIM_PARAMS)
    odom = ros.listen(Odometry, "odom", maxlen=2000)
    fallen = ros.listen(Bool, "fallen", maxlen=10, latched=True)
    assert ros.spin_until(lambda: odom.last is not None and fallen.last is not None, 60.0), graph.log("sim_node")
    return odom, fallen


def test_move_to_a_metre_in_real_time(graph, ros, real_time_sim):
    odom, fallen = real_time_sim
    graph.start("walk_node", params={"use_sim_time": True})
    walking = ros.listen(Bool, "walk_node/walking", maxlen=10, latched=True)
    pub = ros.publisher(Pose2D, "move_to")
    assert ros.spin_until(lambda: walking.last is not None and pub.get_subscription_count() > 0, 60.0)
    x0 = odom.last.pose.pose.position.x
    pub.publish(Pose2D(x=1.0))
    assert ros.spin_until(lambda: walking.last.data, 30.0), graph.log("walk_node")
    assert ros.spin_until(lambda: not walking.last.data or fallen.last.data, WALL_TIMEOUT), graph.log("walk_node")
    dx = odom.last.pose.pose.position.x - x0
    print(f"real-time moveTo(1, 0, 0): {dx:.3f} m, fallen {fallen.last.data}")
    assert not fallen.last.data and abs(dx - 1.0) < 0.1


def test_cpg_walks_in_real_time(graph, ros, real_time_sim, tmp_path):
    odom, fallen = real_time_sim
    graph.start("cpg_node", params={"use_sim_time": True, "model_file": str(tmp_path / "cpg.yaml")})
    running = ros.listen(Bool, "cpg_node/running", maxlen=10, latched=True)
    assert ros.spin_until(lambda: running.last is not None, 60.0), graph.log("cpg_node")
    learned = ros.call(Trigger, "cpg_node/learn", timeout=120.0)
    assert learned.success, learned.message
    assert ros.call(Trigger, "cpg_node/start", timeout=30.0).success
    assert ros.spin_until(lambda: running.last.data, 30.0)
    start, t0 = odom.last.pose.pose.position, _t(odom.last)
    assert ros.spin_until(lambda: _t(odom.last) - t0 >= 20.0 or fallen.last.data, WALL_TIMEOUT)
    end = odom.last.pose.pose.position
    walked = math.hypot(end.x - start.x, end.y - start.y)
    print(f"real-time CPG walk: {walked:.3f} m in {_t(odom.last) - t0:.1f} s, fallen {fallen.last.data}")
    assert not fallen.last.data and walked >= 1.0


def test_cpg_walker_follows_cmd_vel_in_real_time(graph, ros, real_time_sim, tmp_path):
    odom, fallen = real_time_sim
    path, _ = calibrated_model(tmp_path)
    graph.start("cpg_node", params={"use_sim_time": True, "model_file": str(path), "body_tau": 4.0,
                                    "heading_kp": 1.0})
    running = ros.listen(Bool, "cpg_node/running", maxlen=10, latched=True)
    pub = ros.publisher(Twist, "cmd_vel")
    assert ros.spin_until(lambda: running.last is not None and pub.get_subscription_count() > 0, 60.0)
    period = 1.0 / cpg.load(path).fundamental_hz
    legs = []
    for vx, wz, sim_s in ((0.08, 0.0, 12.0), (0.08, 0.3, 8.0), (0.0, 0.0, 4.0)):
        t0 = _t(odom.last)
        pub.publish(Twist(linear=Vector3(x=vx), angular=Vector3(z=wz)))
        assert ros.spin_until(lambda: _t(odom.last) - t0 >= sim_s or fallen.last.data, WALL_TIMEOUT)
        assert not fallen.last.data, f"fell at cmd_vel ({vx}, {wz})"
        poses = np.array([odom_pose(m) for m in odom.msgs if _t(m) >= t0])
        poses[:, 3] = np.unwrap(poses[:, 3])
        half = poses[poses[:, 0] >= t0 + sim_s / 2]
        legs.append((math.hypot(*(half[-1, 1:3] - half[0, 1:3])) / (half[-1, 0] - half[0, 0]),
                     turn_rate(poses, t0, period)))
    (v_walk, _), (_, turning), (v_stop, _) = legs
    print(f"real-time cmd_vel: 0.08 -> {v_walk:.3f} m/s, 0.3 rad/s -> {turning:+.3f} rad/s, then 0 -> {v_stop:.3f} m/s")
    assert abs(v_walk - 0.08) < 0.25 * 0.08 and abs(turning - 0.3) < 0.2 * 0.3 and v_stop < 0.01
