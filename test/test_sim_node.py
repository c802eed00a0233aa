"""Graph tests of sim_node that start processes of their own: bad start-up parameters, terrain,
start_paused, a namespace, real time, signals. The real executable in its own process, used from
this process exactly as a ROS 2 user would (topics, services, parameters, logs); each sim under a
namespace of its own so that no two sims on the run's domain share a topic. See docs/contract.md,
"sim_node"; the other sim_node tests: test_sim_lockstep.py and test_sim_commands.py."""
from __future__ import annotations

import math
import os
import signal
import time

import pytest
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import GetParameters
from std_msgs.msg import Bool

from simnode import START_TIMEOUT, start_sim, t_of

pytestmark = pytest.mark.graph


# =========================================== tests that start sim_node processes of their own
URDF_TEXT, PARAMS_TEXT = "<urdf file text>", "<params file text>"  # written to a file, passed as urdf / --params-file
BAD_PARAMETERS = {
    # case: (parameters, words the message must contain)
    "urdf missing": ({"urdf": "/nonexistent/nao.urdf"}, ["urdf", "/nonexistent/nao.urdf"]),
    "control_hz 0": ({"control_hz": 0}, ["control_hz"]),
    "control_hz -5": ({"control_hz": -5}, ["control_hz", "-5"]),
    "physics_hz not a multiple": ({"physics_hz": 150, "control_hz": 100}, ["physics_hz", "150"]),
    "terrain lava": ({"terrain": "lava"}, ["terrain", "lava"]),
    "initial_posture unknown": ({"initial_posture": "Breakdance"}, ["initial_posture", "Breakdance"]),
    "real_time_factor negative": ({"real_time_factor": -1.0}, ["real_time_factor"]),
    "lockstep_timeout_s 0": ({"lockstep_timeout_s": 0.0}, ["lockstep_timeout_s"]),
    "control_hz of the wrong type": ({"control_hz": "fast"}, ["control_hz"]),
    "real_time_factor NaN": ({"real_time_factor": math.nan}, ["real_time_factor", "nan"]),
    "real_time_factor inf": ({"real_time_factor": math.inf}, ["real_time_factor", "inf"]),
    "real_time_factor 1e-9": ({"real_time_factor": 1e-9}, ["real_time_factor", "1e-09"]),
    "lockstep_timeout_s NaN": ({"lockstep_timeout_s": math.nan}, ["lockstep_timeout_s", "nan"]),
    "pause_at_s NaN": ({"pause_at_s": math.nan}, ["pause_at_s", "nan"]),
    "solver_iterations -5": ({"solver_iterations": -5}, ["solver_iterations", "-5"]),
    "urdf not a URDF": ({URDF_TEXT: "hello, not a robot"}, ["urdf", "cannot load"]),
    "params file malformed": ({PARAMS_TEXT: "/**:\n  ros__parameters:\n    physics_hz: [\n"}, ["params file"]),
}
if not os.environ.get("DISPLAY"):
    BAD_PARAMETERS["gui without a display"] = ({"gui": True}, ["gui", "display"])


def _start_bad(graph, k: int, params: dict):
    params_file = None
    if URDF_TEXT in params:
        path = graph.workdir / f"bad_{k}.urdf"
        path.write_text(params.pop(URDF_TEXT))
        params["urdf"] = str(path)
    if PARAMS_TEXT in params:
        params_file = graph.workdir / f"bad_{k}_params.yaml"
        params_file.write_text(params.pop(PARAMS_TEXT))
    return graph.start("sim_node", params=params, namespace=f"/bad_{k}", log=f"bad_{k}", params_file=params_file)


@pytest.fixture(scope="module")
def bad_parameter_runs(module_graph):
    """Start sim_node once per bad parameter set, three at a time (nine pybullet + rclpy start-ups at
    once starve two cores), and wait (bounded) for each to exit."""
    runs = {}
    cases = list(BAD_PARAMETERS.items())
    for first in range(0, len(cases), 3):
        batch = {case: (k, _start_bad(module_graph, k, dict(params)))
                 for k, (case, (params, _)) in enumerate(cases[first:first + 3], start=first)}
        deadline = time.monotonic() + START_TIMEOUT
        for case, (k, proc) in batch.items():
            try:
                rc = proc.wait(max(deadline - time.monotonic(), 1.0))
            except Exception:  # still running: the bad parameter was accepted
                rc = None
                module_graph.end(proc)
            runs[case] = (rc, module_graph.log(f"bad_{k}"))
    return runs


@pytest.mark.parametrize("case", list(BAD_PARAMETERS))
def test_bad_parameter_stops_node_with_message(bad_parameter_runs, case):
    rc, log = bad_parameter_runs[case]
    assert rc is not None, f"sim_node kept running with a bad parameter ({case}):\n{log[-2000:]}"
    assert rc != 0, f"exit code 0 with a bad parameter ({case})"
    assert rc == 2, f"run_node documents exit code 2 for a bad parameter, got {rc}:\n{log[-2000:]}"
    fatal = [line for line in log.splitlines() if line.startswith("[FATAL] bad ")]
    assert len(fatal) == 1, f"not one '[FATAL] bad parameter/arguments' line:\n{log[-2000:]}"
    for word in BAD_PARAMETERS[case][1]:
        assert word in fatal[-1], f"message does not name {word!r}: {fatal[-1]}"
    assert "Traceback" not in log, f"a bad parameter gives a message, not a traceback:\n{log[-2000:]}"


@pytest.mark.parametrize("terrain", ["step", "incline", "rough"])
def test_terrain_robot_stands(graph, ros, terrain):
    sim = start_sim(graph, ros, f"/terrain_{terrain}", terrain=terrain)
    fallen, odom = sim.listen(Bool, "fallen"), sim.listen(Odometry, "odom")
    sim.wait_first()
    sim.run_for(2.0)
    assert ros.spin_until(lambda: fallen.last is not None and odom.last is not None, 10.0)
    assert f"terrain {terrain}" in sim.log()
    assert not any(mm.data for mm in fallen.msgs), f"robot fell on terrain {terrain}"
    z = odom.last.pose.pose.position.z
    assert 0.30 < z < 0.34, f"torso height {z:.3f} m on terrain {terrain}"


def test_start_paused_publishes_no_state_until_unpause_physics(graph, ros):
    sim = start_sim(graph, ros, "/paused", start_paused=True, real_time_factor=1.0)
    fallen = sim.listen(Bool, "fallen")
    assert sim.wait_log("paused until unpause_physics", START_TIMEOUT), sim.log()[-2000:]
    assert ros.spin_until(lambda: fallen.last is not None
                          and ros.node.count_publishers("/paused/joint_states") > 0, 10.0), "sim_node not discovered"
    wall0 = time.monotonic()
    ros.spin_for(0.5)  # the sim sees our subscription a moment after we see its publisher
    assert sim.js.count == 0, f"a sim started paused published {sim.js.count} joint_states"
    sim.trigger("unpause_physics")
    sim.wait_first()
    # in real time since its start it would be seconds in; paused, it starts from its first tick
    first = t_of(sim.js.msgs[0])
    assert first < 0.1 < time.monotonic() - wall0, f"first state at t={first:.3f} s"


def test_namespace_puts_every_name_under_it_and_use_sim_time_is_accepted(graph, ros):
    ns = "/worker_3"
    sim = start_sim(graph, ros, ns, use_sim_time=True)
    sim.wait_first()
    node = ros.node
    expected_pubs = {f"{ns}/{t}" for t in ("joint_states", "odom", "imu", "fsr", "cop", "com", "fallen", "clock")}
    expected_srvs = {f"{ns}/{s}" for s in ("reset_simulation", "pause_physics", "unpause_physics")}

    def graph_info():
        try:
            pubs = {n for n, _ in node.get_publisher_names_and_types_by_node("sim_node", ns)}
            subs = {n for n, _ in node.get_subscriber_names_and_types_by_node("sim_node", ns)}
            srvs = {n for n, _ in node.get_service_names_and_types_by_node("sim_node", ns)}
        except Exception:  # node not discovered yet
            return None
        return pubs, subs, srvs

    assert ros.spin_until(lambda: (i := graph_info()) is not None and expected_pubs <= i[0]
                          and expected_srvs <= i[2] and f"{ns}/joint_trajectory" in i[1], 20.0), graph_info()
    pubs, subs, srvs = graph_info()
    standard = {"/rosout", "/parameter_events", "/clock"}  # /clock: use_sim_time's own subscription
    assert {n for n in pubs | subs if not n.startswith(ns + "/")} <= standard, (pubs, subs)
    assert all(s.startswith(f"{ns}/") for s in srvs), srvs
    # used as a user would, under the namespace
    sim.trigger("reset_simulation")
    sim.run_for(0.2)
    resp = ros.call(GetParameters, f"{ns}/sim_node/get_parameters", GetParameters.Request(names=["use_sim_time"]))
    assert resp.values[0].type == ParameterType.PARAMETER_BOOL and resp.values[0].bool_value is True


def test_real_time_factor(graph, ros):
    """rtf 1 runs at about real time, 0 as fast as it can (loose bounds: 2 shared cores). Each is
    measured while the other is paused, so that they do not compete for the cores."""
    rt1 = start_sim(graph, ros, "/rtf_1", real_time_factor=1.0)
    rt0 = start_sim(graph, ros, "/rtf_0", real_time_factor=0)  # an integer 0, as `-p real_time_factor:=0` gives
    rt1.wait_first()
    rt0.wait_first()
    ratios = []
    for run, other in ((rt1, rt0), (rt0, rt1)):
        other.trigger("pause_physics")
        ros.spin_for(0.5)
        w0, t0 = run.js.arrivals[-1], run.now
        ros.spin_for(2.5)
        ratios.append((run.now - t0) / (run.js.arrivals[-1] - w0))
        other.trigger("unpause_physics")
    print(f"sim/wall: rtf 1 -> {ratios[0]:.2f}, rtf 0 -> {ratios[1]:.2f}")
    assert 0.7 <= ratios[0] <= 1.3, f"real_time_factor 1 ran at {ratios[0]:.2f} x real time"
    assert ratios[1] > 1.5, f"real_time_factor 0 ran at only {ratios[1]:.2f} x real time"


def test_sigint_and_sigterm_end_the_node_cleanly(graph, ros):
    sims = {sig: start_sim(graph, ros, f"/sig_{sig.name.lower()}") for sig in (signal.SIGINT, signal.SIGTERM)}
    for s in sims.values():
        s.wait_first()
    for sig, s in sims.items():
        s.proc.send_signal(sig)
    for sig, s in sims.items():
        try:
            rc = s.proc.wait(15.0)
        except Exception:
            pytest.fail(f"sim_node did not end within 15 s of {sig.name}")
        assert rc == 0, f"exit code {rc} after {sig.name}:\n{s.log()[-3000:]}"
        assert "Traceback" not in s.log(), f"traceback after {sig.name}:\n{s.log()[-3000:]}"


def test_a_push_stamped_ahead_lands_on_its_tick_and_throws_the_robot_back_and_a_bad_one_is_refused(graph, ros):
    """``push`` (geometry_msgs/WrenchStamped): a force on the torso for push_s, from the tick of its
    stamp, in the robot's heading frame or the world's; a bad one is refused with the reason and the
    sim runs on."""
    from geometry_msgs.msg import WrenchStamped

    from nao_cpg.nodes.messages import stamp
    sim = start_sim(graph, ros, "/pushed", real_time_factor=1.0)  # 1 s ahead is 1 s of wall time: in time
    odom = sim.listen(Odometry, "odom")
    sim.wait_first()
    pub = ros.publisher(WrenchStamped, "/pushed/push")
    assert ros.spin_until(lambda: pub.get_subscription_count() > 0, 10.0)
    for frame, torque, why in (("map", 0.0, "frame_id 'map'"), ("odom", 1.0, "the torque must be 0")):
        bad = WrenchStamped()
        bad.header.frame_id, bad.wrench.force.x, bad.wrench.torque.z = frame, -40.0, torque
        pub.publish(bad)
        assert ros.spin_until(lambda: f"push rejected: {why}" in sim.log(), 10.0), sim.log()[-2000:]
    at = sim.now + 1.0
    x0 = odom.last.pose.pose.position.x
    push = WrenchStamped()
    push.header.stamp, push.header.frame_id, push.wrench.force.x = stamp(at), "base_footprint", -40.0
    pub.publish(push)
    sim.run_until(at + 1.5)
    assert f"push of 40.0 N for 0.1 s (4.00 N*s) at t={at:.3f} s" in sim.log(), sim.log()[-2000:]
    assert odom.last.pose.pose.position.x < x0 - 0.05  # pushed from the front, the torso goes back
    sim.alive()


def test_terrain_set_while_running_is_built_at_the_next_reset_and_a_bad_one_refused(graph, ros):
    from rcl_interfaces.msg import Parameter, ParameterValue
    from rcl_interfaces.srv import SetParameters

    sim = start_sim(graph, ros, "/reterrain")
    sim.wait_first()

    def set_(**values):
        params = [Parameter(name=k, value=ParameterValue(
            type=ParameterType.PARAMETER_STRING if isinstance(v, str) else ParameterType.PARAMETER_DOUBLE,
            **({"string_value": v} if isinstance(v, str) else {"double_value": float(v)}))) for k, v in values.items()]
        return ros.call(SetParameters, "/reterrain/sim_node/set_parameters",
                        SetParameters.Request(parameters=params)).results
    (lava,) = set_(terrain="lava")
    assert not lava.successful and "terrain must be one of flat, incline, step, rough" in lava.reason
    (steep,) = set_(terrain_incline_deg=30.0)
    assert not steep.successful and "(-30, 30)" in steep.reason
    assert all(r.successful for r in set_(terrain="incline", terrain_incline_deg=6.0))
    sim.run_for(0.5)
    assert "terrain incline" not in sim.log()  # not before the reset
    sim.trigger("reset_simulation")
    assert sim.wait_log("terrain incline from this reset on"), sim.log()[-2000:]
    sim.run_for(0.5)
    sim.trigger("reset_simulation")  # unchanged: the world is not built again
    sim.run_for(0.5)
    assert sim.log().count("from this reset on") == 1
    sim.alive()
