"""What the sim_node graph tests share: the sim_node as its user sees it (``Sim``: its topics and
services under a namespace), trajectory messages, and the parameters a test sets and puts back
(``Params``, the ``params`` fixture of conftest)."""
from __future__ import annotations

import math
import time

import numpy as np
import pytest
from builtin_interfaces.msg import Duration
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from nao_cpg import model
from nao_cpg.nodes.messages import paused_after, reset_at
from nao_cpg.stamps import stamp_seconds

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
