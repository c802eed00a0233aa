"""cpg_node over DDS, as a user runs it: sim_node (lockstep) + cpg_node processes; ~/learn from the
shipped reference walk writes the model file, ~/start walks the robot from StandInit with the CPG
alone, bad requests (a missing or too-short bag, a joint the bag lacks, a diverging network, a NaN
in the model file) fail with a reason, the node lives on and the robot holds its posture."""
import math

import pytest
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from std_srvs.srv import Trigger

from nao_cpg import cpg
from nao_cpg.cpg.walker import walker_joints
from nao_cpg.model import WALK_JOINTS
from nao_cpg.stages import LOCKSTEP_SIM
from nao_cpg.stamps import stamp_seconds

pytestmark = pytest.mark.graph
WALK_TIMEOUT = 300.0  # wall s for 20 s of sim time


@pytest.fixture(scope="module")
def cpg_graph(module_graph, tmp_path_factory):
    model = tmp_path_factory.mktemp("cpg") / "cpg.yaml"
    module_graph.start("sim_node", params=LOCKSTEP_SIM)  # paused but while a test walks: an idle cpg_node
    module_graph.start("cpg_node", params={"use_sim_time": True, "model_file": str(model)})  # answers every tick
    return module_graph, model


def _set(ros, name, value):
    v = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
    response = ros.call(SetParameters, "cpg_node/set_parameters",
                        SetParameters.Request(parameters=[Parameter(name=name, value=v)]), timeout=60.0)
    assert response.results[0].successful, response.results[0].reason


def test_bad_requests_fail_with_a_reason_and_the_node_lives_on(cpg_graph, ros, tmp_path):
    graph, _ = cpg_graph
    response = ros.call(Trigger, "cpg_node/start", timeout=60.0)
    assert not response.success and "call ~/learn first" in response.message
    _set(ros, "teach_bag", str(tmp_path / "no_such_bag"))
    response = ros.call(Trigger, "cpg_node/learn", timeout=60.0)
    assert not response.success and "no_such_bag" in response.message and "does not exist" in response.message
    _set(ros, "teach_bag", str(_first_seconds_of_the_shipped_walk(tmp_path / "short", 6.0)))
    response = ros.call(Trigger, "cpg_node/learn", timeout=60.0)
    assert not response.success and "too little walking for 4 whole steady gait cycles" in response.message
    _set(ros, "teach_bag", "")
    v = ParameterValue(type=ParameterType.PARAMETER_STRING_ARRAY, string_array_value=["LHipPitch", "LTail"])
    ros.call(SetParameters, "cpg_node/set_parameters",
             SetParameters.Request(parameters=[Parameter(name="joints", value=v)]), timeout=60.0)
    response = ros.call(Trigger, "cpg_node/learn", timeout=60.0)
    assert not response.success and "LTail" in response.message
    v = ParameterValue(type=ParameterType.PARAMETER_STRING_ARRAY, string_array_value=list(WALK_JOINTS))
    ros.call(SetParameters, "cpg_node/set_parameters",
             SetParameters.Request(parameters=[Parameter(name="joints", value=v)]), timeout=60.0)
    assert all(p.poll() is None for p in graph.procs), graph.log("cpg_node")


def _first_seconds_of_the_shipped_walk(path, seconds):
    """A too-short bag: the shipped walk's joint_states and joint_trajectory of its first ``seconds``."""
    from nao_cpg import bag
    from nao_cpg.files import package_file
    records = []
    for topic in ("/joint_states", "/joint_trajectory"):
        name, msgtype, messages = bag.read_raw(package_file("data/reference_walk"), topic)
        records += [(name, msgtype, t, data) for t, data in messages if t - messages[0][0] < seconds * 1e9]
    return bag.write_bag(path, sorted(records, key=lambda r: r[2]))


def _set_doubles(ros, **values):
    params = [Parameter(name=n, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=float(v)))
              for n, v in values.items()]
    response = ros.call(SetParameters, "cpg_node/set_parameters", SetParameters.Request(parameters=params),
                        timeout=60.0)
    assert all(r.successful for r in response.results), [r.reason for r in response.results]


def test_a_diverging_network_or_a_nan_model_fails_with_the_reason_and_the_robot_holds(cpg_graph, ros, tmp_path):
    graph, _ = cpg_graph
    states = ros.listen(JointState, "joint_states", maxlen=400)
    assert ros.call(Trigger, "unpause_physics", timeout=30.0).success
    assert ros.spin_until(lambda: states.count > 0, 30.0)
    before = dict(zip(states.last.name, states.last.position))
    _set_doubles(ros, epsilon=1000.0, eta=1000.0)
    try:
        response = ros.call(Trigger, "cpg_node/learn", timeout=120.0)
    finally:
        _set_doubles(ros, epsilon=cpg.CpgParameters().epsilon, eta=cpg.CpgParameters().eta)
    print(response.message)
    assert not response.success and "diverged" in response.message and "epsilon=1000" in response.message
    # a model file with a NaN in the state: start refuses it, naming the file and the value
    signal_net, _ = cpg.learn(*_short_walk(), joints=WALK_JOINTS, stop=cpg.StopRule(max_time_s=2.0))
    bad = tmp_path / "nan.yaml"
    cpg.save(signal_net, bad)
    text = bad.read_text().splitlines()
    i = next(k for k, line in enumerate(text) if line.strip().startswith("offset:"))
    text[i] = text[i].split(":")[0] + ": .nan"
    bad.write_text("\n".join(text) + "\n")
    v = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=str(bad))
    ros.call(SetParameters, "cpg_node/set_parameters",
             SetParameters.Request(parameters=[Parameter(name="model_file", value=v)]), timeout=60.0)
    try:
        response = ros.call(Trigger, "cpg_node/start", timeout=60.0)
    finally:
        v = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=str(cpg_graph[1]))
        ros.call(SetParameters, "cpg_node/set_parameters",
                 SetParameters.Request(parameters=[Parameter(name="model_file", value=v)]), timeout=60.0)
    print(response.message)
    assert not response.success and "nan.yaml" in response.message and "NaN" in response.message
    # the sim went on stepping (cpg_node answered every tick) and the robot held its posture
    n = states.count
    assert ros.spin_until(lambda: states.count >= n + 50, 60.0)
    after = dict(zip(states.last.name, states.last.position))
    moved = max(abs(after[j] - before[j]) for j in WALK_JOINTS)
    assert moved < 0.02, moved
    assert all(p.poll() is None for p in graph.procs), graph.log("cpg_node")
    assert ros.call(Trigger, "pause_physics", timeout=30.0).success


def _short_walk():
    """Two periods of a smooth 18-joint signal (a NaN-file fixture needs some learned network)."""
    import numpy as np
    t = np.arange(168) * 0.01
    q = 0.1 * np.sin(2 * math.pi * 1.19 * t)[:, None] + np.linspace(-0.5, 0.5, len(WALK_JOINTS))[None, :]
    return t, q


def test_learn_then_start_walks_a_metre_in_20_s_with_the_cpg_alone(cpg_graph, ros):
    graph, model = cpg_graph
    odom = ros.listen(Odometry, "odom")
    fallen = ros.listen(Bool, "fallen", maxlen=10, latched=True)
    output = ros.listen(JointState, "cpg_node/output", maxlen=10)
    running = ros.listen(Bool, "cpg_node/running", maxlen=10, latched=True)
    response = ros.call(Trigger, "cpg_node/learn", timeout=120.0)
    print(response.message)
    assert response.success, response.message + graph.log("cpg_node")
    learned = cpg.load(model)
    assert learned.joints == tuple(WALK_JOINTS) and learned.n_oscillators == 9
    for service in ("pause_physics", "reset_simulation"):
        assert ros.call(Trigger, service, timeout=30.0).success
    n = odom.count
    assert ros.call(Trigger, "unpause_physics", timeout=30.0).success
    assert ros.spin_until(lambda: odom.count > n + 5, 30.0)
    response = ros.call(Trigger, "cpg_node/start", timeout=30.0)
    assert response.success, response.message
    assert ros.spin_until(lambda: running.last is not None and running.last.data, 30.0)
    start, t0 = odom.last.pose.pose.position, stamp_seconds(odom.last.header.stamp)
    assert ros.spin_until(lambda: (stamp_seconds(odom.last.header.stamp)) - t0 >= 20.0
                          or fallen.last.data, WALK_TIMEOUT)
    end = odom.last.pose.pose.position
    walked = math.hypot(end.x - start.x, end.y - start.y)
    print(f"CPG walk over ROS: {walked:.3f} m in 20 s (x {end.x - start.x:+.3f}, y {end.y - start.y:+.3f}), "
          f"fallen {fallen.last.data}")
    assert not fallen.last.data and end.z > 0.29
    assert walked >= 1.0  # the thesis' best: 0.71 m
    assert output.last is not None and tuple(output.last.name) == walker_joints(WALK_JOINTS)
    assert ros.call(Trigger, "cpg_node/stop", timeout=30.0).success
    assert ros.spin_until(lambda: not running.last.data, 10.0)
    assert ros.call(Trigger, "pause_physics", timeout=30.0).success
    # learning is deterministic: the same inputs again give the network it has at once (experiment 3's
    # episodes learn once); another parameter learns anew
    again = ros.call(Trigger, "cpg_node/learn", timeout=30.0)
    assert again.success and "already, with these parameters" in again.message, again.message
    eta = cpg.CpgParameters().eta
    _set_doubles(ros, eta=eta / 2)
    relearned = ros.call(Trigger, "cpg_node/learn", timeout=120.0)
    _set_doubles(ros, eta=eta)
    assert relearned.success and "oscillators" in relearned.message, relearned.message
    assert ros.call(Trigger, "cpg_node/learn", timeout=120.0).success  # the module's network as it was
    # the sim computes and sends imu and fsr only to a walk whose feedback reads them (each is a message a tick)
    def reader(topic: str) -> bool:
        return any(e.node_name == "cpg_node" for e in ros.node.get_subscriptions_info_by_topic(topic))
    assert not reader("/imu") and not reader("/fsr")  # the open-loop CPG walked without them
    assert ros.call(Trigger, "unpause_physics", timeout=30.0).success  # a walk begins at the next joint_states
    for feedback, senses in (({"body_tau": 4.0, "heading_kp": 1.0}, ("/imu",)),
                             ({"phase_reset": 0.5}, ("/imu", "/fsr"))):
        _set_doubles(ros, **feedback)
        response = ros.call(Trigger, "cpg_node/start", timeout=30.0)
        assert response.success, response.message
        assert ros.spin_until(lambda: all(reader(t) for t in senses), 10.0), senses
        assert reader("/fsr") == ("/fsr" in senses)
        assert ros.call(Trigger, "cpg_node/stop", timeout=30.0).success
    assert ros.call(Trigger, "pause_physics", timeout=30.0).success
    _set_doubles(ros, body_tau=0.0, heading_kp=0.0, phase_reset=0.0)


def test_autostart_without_a_model_learns_it_and_walks(graph, ros, tmp_path, module_graph):
    """What cpg_walk.launch.py starts: autostart with a model_file that does not exist yet learns it
    from the shipped walk, saves it and walks at once."""
    module_graph.stop()  # the shared graph (cpg_graph) goes: the names are the same
    model = tmp_path / "cpg.yaml"
    graph.start("sim_node", params={"lockstep": True, "real_time_factor": 0.0, "lockstep_timeout_s": 10.0})
    graph.start("cpg_node", params={"use_sim_time": True, "model_file": str(model), "autostart": True})
    odom = ros.listen(Odometry, "odom")
    running = ros.listen(Bool, "cpg_node/running", maxlen=10, latched=True)
    fallen = ros.listen(Bool, "fallen", maxlen=10, latched=True)
    assert ros.spin_until(lambda: running.last is not None and running.last.data and fallen.last is not None,
                          120.0), graph.log("cpg_node")
    assert model.is_file() and cpg.load(model).joints == WALK_JOINTS
    # (the odom in hand when running turns true can be seconds old on a loaded machine: the walk is
    # judged by where it gets, from the start at the origin)
    assert ros.spin_until(lambda: odom.last is not None and (odom.last.pose.pose.position.x > 0.2
                                                             or (fallen.last and fallen.last.data)), WALK_TIMEOUT)
    assert not fallen.last.data and odom.last.pose.pose.position.z > 0.25
