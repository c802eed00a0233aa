"""Graph tests of sim_node: the real executable in its own process, used from this process exactly
as a ROS 2 user would (topics, services, parameters, logs). See docs/contract.md, "sim_node".

Most tests share one sim_node (module scope, real_time_factor 4, reset before each test); the
tests that need start-up parameters of their own (bad parameters, terrain, namespace, real time,
lockstep) start their own processes, each under a namespace of its own so that no two sims on the
run's domain share a topic. Every wait is bounded by a wall-clock timeout.
"""
from __future__ import annotations

import math
import os
import signal
import time

import numpy as np
import pytest
import rclpy.time
from builtin_interfaces.msg import Duration
from geometry_msgs.msg import PointStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Bool, Float32, Float32MultiArray
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from nao_cpg import model
from nao_cpg.nodes.messages import paused_after, reset_at
from nao_cpg.stamps import stamp_seconds

pytestmark = pytest.mark.graph

NAMES = model.joint_names()
STAND = model.posture("StandInit")
JOINT = {j.name: j for j in model.joints()}
FSR_NAMES = ["LFsrFL", "LFsrFR", "LFsrRL", "LFsrRR", "RFsrFL", "RFsrFR", "RFsrRL", "RFsrRR"]
STATE_TOPICS = ("fallen",)  # latched, sent on change
TICK = 0.01  # control_hz 100 (config/sim_node.yaml)
START_TIMEOUT = 60.0  # wall s for a sim_node to come up (2 shared cores: be generous, it takes ~1 s)


# ------------------------------------------------------------------------------------ helpers
def t_of(msg) -> float:
    stamp = msg.header.stamp if hasattr(msg, "header") else msg.clock
    return stamp_seconds(stamp)


def trajectory(names, points, stamp=None) -> JointTrajectory:
    """points: [(time_from_start_s, [positions...]), ...]."""
    msg = JointTrajectory()
    msg.joint_names = list(names)
    if stamp is not None:
        msg.header.stamp = stamp
    for t, pos, *velocities in points:
        ns = int(round(t * 1e9))
        msg.points.append(JointTrajectoryPoint(positions=[float(x) for x in pos],
                                               velocities=[float(v) for v in (velocities or [[]])[0]],
                                               time_from_start=Duration(sec=ns // 10**9, nanosec=ns % 10**9)))
    return msg


def set_angles(names, positions, stamp=None) -> JointTrajectory:
    return trajectory(names, [(0.0, positions)], stamp)


class Sim:
    """One sim_node as its user sees it: topics and services under ``ns``."""

    def __init__(self, ros, ns: str = "", proc=None, graph=None, log: str = "sim_node"):
        self.ros, self.ns, self.proc, self.graph, self.log_name = ros, ns.rstrip("/"), proc, graph, log
        self.js = ros.listen(JointState, self.name("joint_states"))

    def name(self, rel: str) -> str:
        return f"{self.ns}/{rel}" if self.ns else rel

    def listen(self, msg_type, rel: str):
        """State topics (``fallen``) come latched, on change; the others once per tick."""
        return self.ros.listen(msg_type, self.name(rel), latched=rel in STATE_TOPICS)

    def publisher(self):
        return self.ros.publisher(JointTrajectory, self.name("joint_trajectory"))

    def trigger(self, service: str, timeout: float = 10.0):
        resp = self.ros.call(Trigger, self.name(service), timeout=timeout)
        assert resp.success, f"{service}: {resp.message}"
        return resp

    def log(self) -> str:
        return self.graph.log(self.log_name)

    def alive(self) -> None:
        if self.proc is not None and self.proc.poll() is not None:
            pytest.fail(f"sim_node exited with code {self.proc.returncode}:\n{self.log()[-3000:]}")

    def wait_first(self, timeout: float = START_TIMEOUT) -> None:
        def ready():
            self.alive()
            return self.js.last is not None
        assert self.ros.spin_until(ready, timeout), f"no joint_states on {self.name('joint_states')} " \
                                                    f"within {timeout} s:\n{self.log()[-3000:]}"

    @property
    def now(self) -> float:
        """Sim time of the newest joint_states received."""
        return t_of(self.js.last)

    def run_for(self, sim_s: float, timeout: float = 60.0) -> float:
        """Spin until ``sim_s`` more seconds of sim time have been seen on joint_states."""
        self.wait_first()
        return self.run_until(self.now + sim_s, timeout)

    def run_until(self, t: float, timeout: float = 60.0) -> float:
        """Spin until joint_states stamped ``t`` or later has come; the sim time reached."""
        self.wait_first()
        assert self.ros.spin_until(lambda: self.now >= t - 1e-6, timeout), \
            f"sim time did not reach {t:.3f} within {timeout} s wall (at {self.now:.3f})"
        return self.now

    def command(self, pub, msg, joint: str, timeout: float = 10.0) -> float:
        """Publish ``msg`` and spin until ``joint`` starts to move; the sim time it did. A free-running
        sim can be many ticks past the publish by the time the message lands on a loaded machine."""
        before = self.positions()[joint]
        pub.publish(msg)
        assert self.ros.spin_until(lambda: abs(self.positions()[joint] - before) > 0.002, timeout), \
            f"{joint} did not start to move within {timeout} s of the command"
        return self.now

    def positions(self, msg=None) -> dict:
        msg = msg or self.js.last
        return dict(zip(msg.name, msg.position))

    def series(self, joint: str, since: float = -math.inf):
        """(times, positions) of ``joint`` from the joint_states received, with stamp >= since."""
        msgs = [mm for mm in self.js.msgs if t_of(mm) >= since]
        k = list(msgs[0].name).index(joint)
        return np.array([t_of(mm) for mm in msgs]), np.array([mm.position[k] for mm in msgs])

    def reset(self, settle_s: float = 0.3) -> float:
        """reset_simulation, then ``settle_s`` of states after it (older ones may still be on their
        way); forget the joint_states seen so far. The ROS time of the reset."""
        t = reset_at(self.trigger("reset_simulation").message)
        self.run_until(t + settle_s)
        self.js.clear()
        self.ros.spin_until(lambda: self.js.last is not None, 10.0)
        return t

    def settle(self, sim_s: float = 0.3) -> None:
        """Let the robot come to rest; then forget the joint_states seen so far."""
        self.run_for(sim_s)
        self.js.clear()
        self.ros.spin_until(lambda: self.js.last is not None, 10.0)

    def pause(self, timeout: float = 10.0) -> float:
        """pause_physics, then spin until the state it names has come (the pause answers once its
        subscribers hold every state before it): that state's sim time."""
        t, _ = paused_after(self.trigger("pause_physics").message)
        assert self.ros.spin_until(lambda: self.js.last is not None and self.now >= t - 1e-9, timeout), \
            f"the state of t={t} s named by pause_physics did not come within {timeout} s"
        return t

    def drain(self, quiet: float = 0.3, timeout: float = 10.0) -> None:
        """Spin until no joint_states has come for ``quiet`` s (e.g. after pause_physics)."""
        state = {"count": self.js.count, "since": time.monotonic()}

        def quiet_now():
            if self.js.count != state["count"]:
                state.update(count=self.js.count, since=time.monotonic())
            return time.monotonic() - state["since"] >= quiet
        assert self.ros.spin_until(quiet_now, timeout), f"joint_states still coming after {timeout} s"

    def wait_log(self, text: str, timeout: float = 10.0) -> bool:
        return self.ros.spin_until(lambda: text in self.log(), timeout)


def start_sim(graph, ros, ns: str, **params) -> Sim:
    params.setdefault("real_time_factor", 0.0)
    proc = graph.start("sim_node", params=params, namespace=ns, log=ns.strip("/"))
    return Sim(ros, ns, proc, graph, log=ns.strip("/"))


def crossing_time(t, x, level) -> float:
    """First time the series x(t) crosses ``level`` (linear interpolation)."""
    s = np.sign(x - level)
    k = np.nonzero(s[1:] != s[:-1])[0]
    assert k.size, f"never crossed {level}: from {x[0]:.3f} to {x[-1]:.3f}"
    i = k[0]
    return float(t[i] + (level - x[i]) * (t[i + 1] - t[i]) / (x[i + 1] - x[i]))


def _parameter_value(value) -> ParameterValue:
    for kind, field, types in ((ParameterType.PARAMETER_BOOL, "bool_value", (bool,)),
                               (ParameterType.PARAMETER_INTEGER, "integer_value", (int,)),
                               (ParameterType.PARAMETER_DOUBLE, "double_value", (float,))):
        if type(value) in types:
            return ParameterValue(type=kind, **{field: value})
    raise TypeError(f"no parameter type for {value!r}")


class Params:
    """Parameters a test sets on sim_nodes (``set``: the SetParametersResult), put back as they were
    when the test ends (the ``params`` fixture)."""

    FIELDS = {ParameterType.PARAMETER_BOOL: "bool_value", ParameterType.PARAMETER_INTEGER: "integer_value",
              ParameterType.PARAMETER_DOUBLE: "double_value"}

    def __init__(self, ros):
        self.ros, self.saved = ros, {}

    def set(self, name: str, value, node: str = "/sim_node"):
        if (node, name) not in self.saved:
            (old,) = self.ros.call(GetParameters, f"{node}/get_parameters", GetParameters.Request(names=[name])).values
            self.saved[(node, name)] = getattr(old, self.FIELDS[old.type])
        req = SetParameters.Request(parameters=[Parameter(name=name, value=_parameter_value(value))])
        return self.ros.call(SetParameters, f"{node}/set_parameters", req).results[0]

    def restore(self) -> None:
        for (node, name), value in self.saved.items():
            result = self.set(name, value, node)
            assert result.successful, f"{node} {name} not put back to {value!r}: {result.reason}"


@pytest.fixture
def params(ros):
    p = Params(ros)
    yield p
    p.restore()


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


class SineController:
    """Answers every joint_states with a setAngles command for LShoulderPitch computed from the state's
    stamp (the tick since the first state it answers), copying the stamp into the command's header."""

    def __init__(self, sim: Sim):
        self.sim, self.delay_s = sim, 0.0
        self.pub = sim.publisher()
        self.active, self.after, self.t0, self.n = False, math.inf, None, 0
        self.stamps, self.positions, self.answers = [], [], 0
        sim.ros.subscribe(JointState, sim.name("joint_states"), self.on_state)

    @staticmethod
    def command(t: float) -> float:
        return 1.4 - 0.8 * math.sin(2 * math.pi * 0.7 * t) + 0.2 * math.sin(2 * math.pi * 2.3 * t)

    def on_state(self, msg: JointState) -> None:
        t = t_of(msg)
        if not self.active or t <= self.after:
            return
        if self.t0 is None:
            self.t0 = t
        if len(self.stamps) < self.n:
            self.stamps.append(t)
            self.positions.append(list(msg.position))
        if self.delay_s:
            time.sleep(self.delay_s)
        tick = round((t - self.t0) / TICK)  # the tick index, exact: t - t0 itself rounds differently per run
        self.pub.publish(set_angles(["LShoulderPitch"], [self.command(tick * TICK)], stamp=msg.header.stamp))
        self.answers += 1

    @property
    def done(self) -> bool:
        return len(self.stamps) >= self.n


@pytest.fixture(scope="module")
def lockstep_sim_proc(module_graph):
    return module_graph.start("sim_node", params={"real_time_factor": 0.0, "lockstep": True, "lockstep_timeout_s": 2.0,
                                                  "start_paused": True},
                              namespace="/lockstep", log="lockstep")


@pytest.fixture
def lockstep_sim(lockstep_sim_proc, module_graph, ros):
    """A lockstep sim_node (lockstep_timeout_s 2.0) shared by the lockstep tests, running."""
    sim = Sim(ros, "/lockstep", lockstep_sim_proc, module_graph, log="lockstep")
    sim.trigger("unpause_physics", timeout=START_TIMEOUT)  # the last test's run ended paused
    sim.wait_first()
    yield sim
    sim.alive()
    sim.trigger("pause_physics")  # between tests: without a controller it would run flat out, a core's worth


@pytest.fixture
def controller(lockstep_sim, ros):
    """A SineController on the lockstep sim, its publisher matched both ways."""
    ctl = SineController(lockstep_sim)
    assert ros.wait_for_subscriber(ctl.pub), "sim_node's joint_trajectory subscription not matched"
    assert ros.spin_until(lambda: ros.node.count_publishers("/lockstep/joint_trajectory") > 0, 10.0)
    ros.spin_for(0.3)  # the sim sees our publisher a moment after we see its subscription
    return ctl


def _lockstep_run(sim: Sim, ctl, n_ticks: int, timeout: float = 60.0):
    """Paused: reset; then unpause and let ``ctl`` answer ``n_ticks`` states; pause again."""
    ros = sim.ros
    ctl.active = False
    sim.pause()
    sim.trigger("reset_simulation")
    ctl.after = sim.now if sim.js.last is not None else -math.inf
    ctl.t0, ctl.stamps, ctl.positions, ctl.answers, ctl.n = None, [], [], 0, n_ticks
    ctl.active = True
    wall0 = time.monotonic()
    sim.trigger("unpause_physics")
    assert ros.spin_until(lambda: ctl.done, timeout), f"lockstep run stalled after {len(ctl.stamps)} ticks"
    wall = time.monotonic() - wall0
    sim.pause()  # the controller keeps answering until the pause is in
    ctl.active = False
    # each state after the first is published only once the previous one is answered
    published = sum(1 for mm in sim.js.msgs if t_of(mm) > ctl.after)
    assert ctl.answers <= published <= ctl.answers + 1, \
        f"{published} states published for {ctl.answers} answers: the sim did not wait for each answer"
    return np.array(ctl.stamps), np.array(ctl.positions), wall


def test_lockstep_one_tick_per_answer_and_the_same_commands_give_the_same_run(lockstep_sim, controller, ros):
    n = 300
    runs = [_lockstep_run(lockstep_sim, controller, n) for _ in range(2)]
    for stamps, _, _ in runs:
        steps = np.diff(stamps)
        assert np.allclose(steps, TICK, atol=1e-6), f"sim stepped {sorted(set(np.round(steps, 4)))} s between answers"
    (s1, q1, w1), (s2, q2, w2) = runs
    k = NAMES.index("LShoulderPitch")
    assert np.ptp(q1[:, k]) > 0.5, "the controller's commands did not move LShoulderPitch"
    diff = np.abs(q1 - q2).max()
    print(f"lockstep: {n} ticks in {w1:.2f} / {w2:.2f} s wall ({n / w1:.0f} / {n / w2:.0f} ticks/s); "
          f"max |q_run1 - q_run2| = {diff:.3g} rad")
    per_tick = np.abs(q1 - q2).max(axis=1)
    first = int(np.argmax(per_tick > 0))
    assert diff == 0.0, (f"two lockstep runs from reset_simulation with the same commands differ by {diff:.3g} rad "
                         f"(from tick {first}, joint {NAMES[int(np.argmax(np.abs(q1 - q2)[first]))]})")


def test_lockstep_waits_for_a_slow_controller(lockstep_sim, controller):
    controller.delay_s = 0.03  # 30 ms per answer: the sim waits for each one, it does not run ahead
    stamps, _, _ = _lockstep_run(lockstep_sim, controller, 20)
    assert np.allclose(np.diff(stamps), TICK, atol=1e-6)


def test_lockstep_steps_on_after_the_timeout_when_nobody_answers(lockstep_sim, controller, ros, params):
    sim = lockstep_sim
    _lockstep_run(sim, controller, 5)  # then the controller stops answering
    sim.trigger("unpause_physics")
    ros.spin_for(0.3)
    before = sim.js.count
    ros.spin_for(1.0)  # < lockstep_timeout_s 2.0: at most the one pending tick
    assert sim.js.count - before <= 1, f"sim stepped {sim.js.count - before} ticks with nobody answering"
    assert params.set("lockstep_timeout_s", 0.2, "/lockstep/sim_node").successful
    count = sim.js.count  # the wait in progress still uses the old 2.0 s
    assert ros.spin_until(lambda: sim.js.count > count, 5.0), "the sim never stepped on without answers"
    before, t_before = sim.js.count, sim.now
    ros.spin_for(2.0)
    ticks = sim.js.count - before
    assert 4 <= ticks <= 14, f"{ticks} ticks in 2 s wall with lockstep_timeout_s 0.2 (expected ~10)"
    assert math.isclose(sim.now - t_before, ticks * TICK, abs_tol=1e-6)
    assert sim.wait_log("lockstep: no command"), "no warning that the lockstep wait timed out"


def test_lockstep_drops_an_answer_to_a_state_from_before_the_reset(lockstep_sim, controller, ros, params):
    sim = lockstep_sim
    stamps, _, _ = _lockstep_run(sim, controller, 10)
    assert params.set("lockstep_timeout_s", 0.2, "/lockstep/sim_node").successful  # steps on without answers
    sim.trigger("unpause_physics")
    sim.trigger("reset_simulation")
    ros.spin_for(0.3)
    controller.pub.publish(set_angles(["LShoulderPitch"], [0.0], stamp=rclpy.time.Time(seconds=stamps[5]).to_msg()))
    assert sim.wait_log("dropped"), "no log line about the dropped pre-reset command"
    n = sim.js.count
    assert ros.spin_until(lambda: sim.js.count >= n + 5, 10.0)
    assert abs(sim.positions()["LShoulderPitch"] - STAND["LShoulderPitch"]) < 0.02, "a pre-reset command moved the arm"
    controller.pub.publish(set_angles(["LShoulderPitch"], [0.0], stamp=sim.js.last.header.stamp))
    assert ros.spin_until(lambda: sim.positions()["LShoulderPitch"] < STAND["LShoulderPitch"] - 0.04, 10.0), \
        "a current command was not applied"


def test_lockstep_without_a_controller_free_runs(lockstep_sim, ros):
    sim = lockstep_sim
    assert ros.spin_until(lambda: ros.node.count_publishers("/lockstep/joint_trajectory") == 0, 10.0)
    ros.spin_for(0.5)  # the sim sees the last controller leave a moment after we do
    t_before, w_before = sim.now, time.monotonic()
    ros.spin_for(1.0)
    # flat out it runs several times real time (0.98 x on a loaded machine); stalled, a tick per 2 s timeout
    assert (sim.now - t_before) / (time.monotonic() - w_before) > 0.2, "lockstep sim without a controller stalls"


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
