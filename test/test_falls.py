"""A fallen robot stops walking (as NAOqi's fall manager stops the walk): walk_node and cpg_node
end their walk when ``fallen`` turns true, say why in their log, put ``~/walking`` / ``~/running``
false and refuse a new goal / ``~/start`` until a reset stands the robot up. The robot is made to
fall by a 3 cm step up 15 cm ahead (measured: the reference walk falls at it after ~4 s)."""
import pytest
from geometry_msgs.msg import Pose2D
from nav_msgs.msg import Odometry
from std_msgs.msg import Bool
from std_srvs.srv import Trigger
from nao_cpg.stages import LOCKSTEP_SIM
from nao_cpg.stamps import stamp_seconds

pytestmark = pytest.mark.graph
STEP = {"terrain": "step", "terrain_step_height_m": 0.03, "terrain_distance_m": 0.15}
WALL_TIMEOUT = 120.0


def _t(msg) -> float:
    return stamp_seconds(msg.header.stamp)


def _graph_with(graph, ros, controller: str, params: dict, state: str):
    """The sim (paused until ``controller`` is up: its latched ``state`` topic has come) and the
    controller; (odom, fallen, state) listeners."""
    graph.start("sim_node", params={**LOCKSTEP_SIM, **STEP})
    graph.start(controller, params=params)
    up = ros.listen(Bool, f"{controller}/{state}", maxlen=100, latched=True)
    assert ros.spin_until(lambda: up.last is not None, 60.0), graph.log(controller)
    odom = ros.listen(Odometry, "odom", maxlen=10)
    fallen = ros.listen(Bool, "fallen", maxlen=100, latched=True)
    assert ros.call(Trigger, "unpause_physics", timeout=30.0).success
    assert ros.spin_until(lambda: odom.last is not None and fallen.last is not None, 60.0), graph.log("sim_node")
    return odom, fallen, up


def test_walk_node_stops_at_a_fall_and_walks_again_only_after_a_reset(graph, ros):
    odom, fallen, walking = _graph_with(graph, ros, "walk_node", {}, "walking")
    pub = ros.publisher(Pose2D, "move_to")
    assert ros.wait_for_subscriber(pub, 60.0)
    pub.publish(Pose2D(x=1.0))
    assert ros.spin_until(lambda: walking.last.data, 30.0), graph.log("walk_node")
    assert ros.spin_until(lambda: fallen.last.data, WALL_TIMEOUT), "the robot did not fall at the step"
    t_fall = _t(odom.last)
    assert ros.spin_until(lambda: not walking.last.data, 10.0), "still walking after the fall"
    assert ros.spin_until(lambda: "has fallen" in graph.log("walk_node"), 10.0), graph.log("walk_node")
    assert _t(odom.last) - t_fall < 1.0
    ros.spin_for(1.0)
    assert not walking.last.data and [m.data for m in walking.msgs].count(True) == 1
    pub.publish(Pose2D(x=0.3))  # refused: the robot lies on the floor
    assert ros.spin_until(lambda: "reset_simulation first" in graph.log("walk_node"), 10.0)
    ros.spin_for(1.0)
    assert not walking.last.data
    assert ros.call(Trigger, "reset_simulation").success
    assert ros.spin_until(lambda: not fallen.last.data, 10.0)
    pub.publish(Pose2D(x=0.1))
    assert ros.spin_until(lambda: walking.last.data, 30.0), "no walk after the reset"


def test_cpg_node_stops_at_a_fall_and_starts_again_only_after_a_reset(graph, ros, tmp_path):
    _, fallen, running = _graph_with(graph, ros, "cpg_node", {"model_file": str(tmp_path / "cpg.yaml")}, "running")
    assert ros.call(Trigger, "cpg_node/learn", timeout=120.0).success
    assert ros.call(Trigger, "cpg_node/start", timeout=30.0).success
    assert ros.spin_until(lambda: running.last.data, 30.0)
    assert ros.spin_until(lambda: fallen.last.data, WALL_TIMEOUT), "the CPG walk did not fall at the step"
    assert ros.spin_until(lambda: not running.last.data, 10.0), "the CPG still runs after the fall"
    assert ros.spin_until(lambda: "has fallen" in graph.log("cpg_node"), 10.0), graph.log("cpg_node")
    answer = ros.call(Trigger, "cpg_node/start", timeout=30.0)
    assert "had fallen" in answer.message, answer.message
    assert ros.spin_until(lambda: "start failed: the robot has fallen" in graph.log("cpg_node"), 10.0)
    ros.spin_for(1.0)
    assert not running.last.data, "the CPG started on a fallen robot"
    assert ros.call(Trigger, "reset_simulation").success
    assert ros.spin_until(lambda: not fallen.last.data, 10.0)
    assert ros.call(Trigger, "cpg_node/start", timeout=30.0).success
    assert ros.spin_until(lambda: running.last.data, 30.0), "no walk after the reset"
