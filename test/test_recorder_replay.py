"""Graph tests of recorder_node and replay_node with a real sim_node (see docs/contract.md).

One sim_node (real_time_factor 1, so that commands land at the tick they were sent for) and one
recorder_node are shared by the module, all under the namespace /rr; the tests that need start-up
parameters of their own start their own processes. Bags are read back with nao_cpg.bag. Every wait
is bounded by a wall-clock timeout.
"""
from __future__ import annotations

import re
import signal
import time

import numpy as np
import pytest
from geometry_msgs.msg import PointStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Bool, Float32MultiArray
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from nao_cpg import bag, cdr, model
from nao_cpg.nodes.messages import set_angles_msg
from nao_cpg.stamps import stamp_seconds

pytestmark = pytest.mark.graph

NS = "/rr"
NAMES = model.joint_names()
STAND = model.posture("StandInit")
TICK = 0.01
START_TIMEOUT = 60.0
TOPICS = {"joint_states": JointState, "joint_trajectory": JointTrajectory, "odom": Odometry, "imu": Imu,
          "cop": PointStamped, "com": PointStamped, "fsr": Float32MultiArray}
STAMPED = ("joint_states", "odom", "imu", "cop", "com")

# posture changes (sim s after the start of the recording -> setAngles), the robot stays standing
ARMS = {"LShoulderPitch": 0.6, "RShoulderPitch": 1.0, "LElbowRoll": -1.2, "RElbowRoll": 1.0,
        "LShoulderRoll": 0.5, "HeadYaw": 0.4}
BEND = {"LHipPitch": -0.5, "RHipPitch": -0.5, "LKneePitch": 0.9, "RKneePitch": 0.9,
        "LAnklePitch": -0.5, "RAnklePitch": -0.5}
BACK = {"LShoulderPitch": 1.4, "RShoulderPitch": 1.4, "LElbowRoll": -0.5, "RElbowRoll": 0.5, "HeadYaw": -0.3,
        "LHipRoll": 0.05, "RHipRoll": -0.05}
STAND_LEGS = {n: STAND[n] for n in ("LHipPitch", "RHipPitch", "LKneePitch", "RKneePitch", "LAnklePitch",
                                    "RAnklePitch")} | {"LHipRoll": 0.0, "RHipRoll": 0.0}
POSTURES = [(0.2, ARMS), (0.9, BEND), (1.9, BACK), (2.7, STAND_LEGS)]
RECORD_S = 3.6


def t_of(msg) -> float:
    s = msg.header.stamp
    return stamp_seconds(s)


def name(rel: str) -> str:
    return f"{NS}/{rel}"


class Sim:
    def __init__(self, ros, proc, graph):
        self.ros, self.proc, self.graph = ros, proc, graph
        self.js = ros.listen(JointState, name("joint_states"))

    def alive(self):
        if self.proc.poll() is not None:
            pytest.fail(f"sim_node exited ({self.proc.returncode}):\n{self.graph.log('sim_node')[-3000:]}")

    @property
    def now(self) -> float:
        return t_of(self.js.last)

    def wait_first(self):
        assert self.ros.spin_until(lambda: self.alive() or self.js.last is not None, START_TIMEOUT), \
            f"no joint_states within {START_TIMEOUT} s:\n{self.graph.log('sim_node')[-3000:]}"

    def catch_up(self, timeout: float = 5.0) -> None:
        """Take what is queued for us (e.g. while the test was busy), so that ``now`` is the sim's
        time, not that of a backlog: until 20 spins in a row bring no joint_states."""
        quiet, count, deadline = 0, self.js.count, time.monotonic() + timeout
        while quiet < 20 and time.monotonic() < deadline:
            self.ros.spin_once(0.0)
            quiet, count = (quiet + 1, count) if self.js.count == count else (0, self.js.count)

    def run_for(self, sim_s: float, timeout: float = 60.0):
        self.wait_first()
        self.catch_up()
        end = self.now + sim_s - 1e-6
        assert self.ros.spin_until(lambda: self.now >= end, timeout), f"sim time stuck at {self.now}"

    def reset(self, call, settle_s: float = 0.5):
        trigger(call, "reset_simulation", retries=2)
        self.run_for(settle_s)


@pytest.fixture
def call(ros):
    """``call(srv_type, service, request, timeout, retries)``: the service may take START_TIMEOUT to
    appear (a node process starting on a loaded machine), then ``timeout`` to answer."""
    def call(srv_type, service: str, request=None, timeout: float = 15.0, retries: int = 0):
        return ros.call(srv_type, service, request, START_TIMEOUT + timeout, retries)
    return call


def trigger(call, service: str, expect: bool | None = True, timeout: float = 15.0, retries: int = 0):
    resp = call(Trigger, name(service), timeout=timeout, retries=retries)
    if expect is not None:
        assert resp.success == expect, f"{service}: success {resp.success}, {resp.message}"
    return resp


def set_param(call, node: str, pname: str, value) -> None:
    if isinstance(value, bool):
        v = ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=value)
    elif isinstance(value, float):
        v = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
    else:
        v = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=str(value))
    resp = call(SetParameters, name(f"{node}/set_parameters"), SetParameters.Request(
        parameters=[Parameter(name=pname, value=v)]), retries=2)
    assert resp.results[0].successful, resp.results[0].reason


def wait_log(graph, log: str, text: str, ros, timeout: float = START_TIMEOUT) -> None:
    assert ros.spin_until(lambda: text in graph.log(log), timeout), \
        f"{log} never logged {text!r}:\n{graph.log(log)[-3000:]}"


@pytest.fixture(scope="module")
def procs(module_graph):
    sim = module_graph.start("sim_node", params={"real_time_factor": 1.0}, namespace=NS, log="sim_node")
    rec = module_graph.start("recorder_node", params={"output_dir": str(module_graph.workdir / "bags")},
                             namespace=NS, log="recorder_node")
    return sim, rec


@pytest.fixture
def sim(procs, module_graph, ros, call):
    s = Sim(ros, procs[0], module_graph)
    s.wait_first()
    s.reset(call)
    yield s
    s.alive()


def record(ros, call, sim, postures, duration_s) -> str:
    """~/start the shared recorder, send ``postures`` at their sim times, ~/stop; the bag's path."""
    pub = ros.publisher(JointTrajectory, name("joint_trajectory"))
    assert ros.wait_for_subscriber(pub)
    resp = trigger(call, "recorder_node/start")
    assert "recording to" in resp.message
    sim.catch_up()
    t0 = sim.now
    for at, posture in postures:
        sim.run_for(t0 + at - sim.now)
        pub.publish(set_angles_msg(0.0, list(posture), list(posture.values())))  # unstamped, as from a script
    sim.run_for(t0 + duration_s - sim.now)
    resp = trigger(call, "recorder_node/stop")
    path = resp.message.split()[1].rstrip(":")
    assert path in resp.message and bag.info(path), resp.message
    return path


# ------------------------------------------------------------------------------------ recording
def test_recording_holds_what_a_subscriber_received(sim, ros, call, module_graph):
    listeners = {k: ros.listen(t, name(k)) for k, t in TOPICS.items()}
    published = [k for k in TOPICS if k != "joint_trajectory"]
    assert ros.spin_until(lambda: all(listeners[k].last is not None for k in published), 20.0), \
        {k: v.count for k, v in listeners.items()}
    pub = ros.publisher(JointTrajectory, name("joint_trajectory"))
    assert ros.wait_for_subscriber(pub)
    ros.spin_for(0.2)  # our joint_trajectory publisher discovered by the recorder too
    # the latched robot_description, which tf needs, comes on its own time (late on a loaded machine)
    assert ros.spin_until(lambda: "robot_description: " in module_graph.log("recorder_node"), 60.0), \
        module_graph.log("recorder_node")
    resp = trigger(call, "recorder_node/start")
    start = {k: v.count for k, v in listeners.items()}
    sent = []
    for k, posture in enumerate([{"LShoulderPitch": 0.3}, {"RShoulderPitch": 0.5, "HeadYaw": 0.3},
                                 {"LShoulderPitch": 1.4, "LElbowRoll": -0.6}, {"RShoulderPitch": 1.4}]):
        sim.run_for(0.3)
        pub.publish(set_angles_msg(0.0, list(posture), list(posture.values())))
        sent.append(posture)
    sim.run_for(0.5)
    end = {k: v.count for k, v in listeners.items()}
    resp = trigger(call, "recorder_node/stop")
    path = resp.message.split()[1].rstrip(":")
    print(f"stop: {resp.message}")
    assert str(module_graph.workdir / "bags") in path

    info = bag.info(path)
    assert info.storage == "mcap"
    counts = {k.rsplit("/", 1)[1]: v.count for k, v in info.topics.items()}
    assert set(counts) == set(TOPICS) | set(bag.TF_TOPICS), counts
    # the robot once, its TF with each joint_states and each odom
    assert counts["robot_description"] == counts["tf_static"] == 1
    assert counts["tf"] == counts["joint_states"] + counts["odom"]
    for k in TOPICS:  # at least what we received between start's answer and the stop call
        print(f"{k}: bag {counts[k]}, this process {end[k] - start[k]} while it recorded")
        assert counts[k] >= end[k] - start[k] - 2, (k, counts[k], end[k] - start[k])
    assert counts["joint_trajectory"] == len(sent) and abs(counts["fsr"] - counts["joint_states"]) <= 2

    # stamped topics: the bag holds exactly the messages we received over its interval, unchanged
    js = bag.joint_states(path)
    # on a loaded machine what the recorder got may still be on its way to this process
    assert ros.spin_until(lambda: all(t_of(listeners[k].last) >= js.t[-1] - 1e-6 for k in ("joint_states", "odom")),
                          60.0)
    assert np.allclose(np.diff(js.t), TICK, atol=1e-6), "the recording skipped or repeated a tick"
    ours = {round(t_of(m), 6): m for m in listeners["joint_states"].msgs}
    in_range = sorted(t for t in ours if js.t[0] - 1e-6 <= t <= js.t[-1] + 1e-6)
    assert np.allclose(in_range, js.t, atol=1e-6), "bag and subscriber saw different joint_states"
    for k in range(len(js.t)):
        m = ours[round(js.t[k], 6)]
        assert tuple(m.name) == js.names
        assert np.array_equal(np.array(m.position), js.position[k]) and np.array_equal(np.array(m.effort), js.effort[k])
    od = bag.odometry(path)
    ours_od = {round(t_of(m), 6): m for m in listeners["odom"].msgs}
    for k in range(0, len(od.t), 17):
        p = ours_od[round(od.t[k], 6)].pose.pose.position
        assert np.array_equal(od.xyz[k], [p.x, p.y, p.z])
    for topic in ("imu", "cop", "com"):
        t_topic = bag.read_topic(path, topic).t
        assert np.array_equal(np.round(t_topic, 6), np.round(js.t, 6)) or abs(len(t_topic) - len(js.t)) <= 2
    # the commands, as sent, and the motion they caused
    cmds = bag.commands(path)
    for c, posture in zip(cmds, sent):
        assert c.names == tuple(posture) and np.allclose(c.points[0][1], list(posture.values()))
        assert js.t[0] <= c.t <= js.t[-1]
    assert np.ptp(js.joint("LShoulderPitch")) > 0.8, "the recorded arm did not move"

    # a second start writes a new folder
    again = trigger(call, "recorder_node/start").message.split()[-1]
    assert again != path
    sim.run_for(0.2)
    second = trigger(call, "recorder_node/stop")
    assert again in second.message and bag.joint_states(again).t.size > 5
    assert not trigger(call, "recorder_node/stop", expect=False).success  # not recording


def test_a_bag_holds_what_reached_the_recorder_between_start_and_stop_however_late_it_is_taken(ros, tmp_path):
    """A recorder whose executor has fallen behind (here: never spun) leaves out, at ~/start, what had
    reached it before, and writes, at ~/stop, every message that had reached it since."""
    import rclpy
    from rclpy.parameter import Parameter as RosParameter
    from rclpy.signals import SignalHandlerOptions

    from nao_cpg.nodes.recorder_node import RecorderNode

    topic = f"{NS}/behind/joint_states"
    context = rclpy.Context()
    rclpy.init(args=[], context=context, signal_handler_options=SignalHandlerOptions.NO)
    try:
        recorder = RecorderNode(context=context, parameter_overrides=[
            RosParameter("output_dir", value=str(tmp_path)),
            RosParameter("topics", value=[f"{topic}=sensor_msgs/msg/JointState"])])
        pub = ros.publisher(JointState, topic, depth=1000)
        assert ros.wait_for_subscriber(pub)
        for _ in range(50):
            pub.publish(JointState(name=["HeadYaw"], position=[-1.0]))
        # acknowledged = in the recorder's reader queue (delivered by the DDS threads, not by its executor)
        assert ros.delivered(pub, 30.0)
        ok, message = recorder.start()
        assert ok, message
        for k in range(300):
            pub.publish(JointState(name=["HeadYaw"], position=[k * 1e-3]))
        assert ros.delivered(pub, 30.0)
        ok, message = recorder.stop()
        assert ok and "300 messages" in message, message
        got = bag.joint_states(message.split()[1].rstrip(":"))
        np.testing.assert_array_equal(got.position[:, 0], np.arange(300) * 1e-3)
        recorder.destroy_node()
    finally:
        context.try_shutdown()


@pytest.fixture(scope="module")
def bad_parameter_runs(module_graph, tmp_path_factory):
    foreign = tmp_path_factory.mktemp("foreign")
    (foreign / "notes.txt").write_text("not a bag")
    cases = {
        "recorder storage": ("recorder_node", {"storage": "rosbag1"}, ["storage", "rosbag1"]),
        "recorder topic": ("recorder_node", {"topics": ["joint_states", "camera"]}, ["topics", "camera"]),
        "recorder compression": ("recorder_node", {"compression": "lz4"}, ["compression", "lz4"]),
        "replay missing bag": ("replay_node", {"bag": "/nonexistent/bag"},
                               ["bag", "/nonexistent/bag", "does not exist"]),
        "replay foreign bag": ("replay_node", {"bag": str(foreign)}, ["bag", str(foreign), "not a rosbag2 bag"]),
        "replay source": ("replay_node", {"source": "odom"}, ["source", "odom"]),
    }
    procs = {case: module_graph.start(exe, params=params, namespace=f"/bad_{k}", log=f"bad_{k}")
             for k, (case, (exe, params, _)) in enumerate(cases.items())}
    deadline = time.monotonic() + START_TIMEOUT
    runs = {}
    for k, (case, proc) in enumerate(procs.items()):
        try:
            rc = proc.wait(max(deadline - time.monotonic(), 1.0))
        except Exception:
            rc = None
            module_graph.end(proc)
        runs[case] = (rc, module_graph.log(f"bad_{k}"), cases[case][2])
    return runs


@pytest.mark.parametrize("case", ["recorder storage", "recorder topic", "recorder compression", "replay missing bag",
                                  "replay foreign bag", "replay source"])
def test_bad_parameter_stops_node_with_exit_code_2(bad_parameter_runs, case):
    rc, log, words = bad_parameter_runs[case]
    assert rc == 2, f"{case}: exit code {rc}, wanted 2:\n{log[-2000:]}"
    fatal = [ln for ln in log.splitlines() if "bad parameter" in ln]
    assert fatal, log[-2000:]
    for w in words:
        assert w in fatal[-1], f"{case}: {fatal[-1]!r} does not say {w!r}"
    assert "Traceback" not in log


@pytest.mark.parametrize("sig, storage", [(signal.SIGINT, "mcap"), (signal.SIGTERM, "sqlite3")],
                         ids=["SIGINT-mcap", "SIGTERM-sqlite3"])
def test_signal_leaves_a_readable_bag(procs, graph, ros, sig, storage):
    """A recorder, autostarted, ended by the signal sent to its process: its bag is closed, readable."""
    n = f"rec_{sig.name.lower()}"
    proc = graph.start("recorder_node", name=n, namespace=NS, log=n, params={
        "output_dir": str(graph.workdir / n), "storage": storage, "autostart": True})
    wait_log(graph, n, "recording to", ros)
    # recording from the sim: wait until the recorder's ~/status counts messages of every topic the sim
    # publishes (DDS discovery takes seconds on a busy machine: a publisher showing in the graph was not
    # enough, and one loaded run matched joint_states 3 s before cop), then record for 2 s more
    def fewest_recorded() -> int:
        status = ros.call(Trigger, name(f"{n}/status"), timeout=START_TIMEOUT).message
        counts = dict(re.findall(r"/(\w+): \d+ publisher\(s\), (\d+) messages", status))
        return min(int(counts[t]) for t in (*STAMPED, "fsr"))
    assert ros.spin_until(lambda: fewest_recorded() > 0, START_TIMEOUT), graph.log(n)[-3000:]
    ros.spin_for(2.0)
    proc.send_signal(sig)
    try:
        rc = proc.wait(15.0)
    except Exception:
        pytest.fail(f"recorder_node did not end within 15 s of {sig.name}")
    log = graph.log(n)
    assert rc == 0 and "Traceback" not in log, f"{sig.name}: exit code {rc}\n{log[-3000:]}"
    (path,) = list((graph.workdir / n).iterdir())
    assert f"bag {path}" in log, log[-2000:]
    info = bag.info(path)
    js = bag.joint_states(path)
    print(f"{sig.name}: {storage} bag {path.name}, {info.message_count} messages, "
          f"{len(js.t)} joint_states over {js.t[-1] - js.t[0]:.2f} s sim")
    assert info.storage == storage
    assert len(js.t) > 30 and np.allclose(np.diff(js.t), TICK, atol=1e-6)
    assert {k.rsplit("/", 1)[1] for k in info.topics} >= set(STAMPED) | {"fsr"}


def test_unwritable_output_dir_start_answers_false(procs, graph, ros, call, tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("a file where the output folder should be")
    out = blocker / "bags"
    graph.start("recorder_node", name="rec_blocked", namespace=NS, log="rec_blocked", params={"output_dir": str(out)})
    resp = call(Trigger, name("rec_blocked/start"), timeout=START_TIMEOUT)
    print(f"start with output_dir {out}: {resp.success}, {resp.message}")
    assert not resp.success
    assert str(out) in resp.message and "Not a directory" in resp.message
    resp = call(Trigger, name("rec_blocked/stop"))
    assert not resp.success and "not recording" in resp.message
    # the node stays up and records once the folder can be made
    set_param(call, "rec_blocked", "output_dir", str(tmp_path / "ok"))
    assert call(Trigger, name("rec_blocked/start")).success

    def recorded_states() -> int:
        status = call(Trigger, name("rec_blocked/status")).message
        return int(re.search(r"joint_states: \d+ publisher\(s\), (\d+) messages", status).group(1))
    assert ros.spin_until(lambda: recorded_states() > 5, START_TIMEOUT)
    resp = call(Trigger, name("rec_blocked/stop"))
    assert resp.success and bag.joint_states(resp.message.split()[1].rstrip(":")).t.size > 5


# ------------------------------------------------------------------------------------ replay
def _replay_once(ros, call, sim, cmds_seen, playing, timeout=60.0, from_reset=False):
    """Reset the sim, ~/start the replay, wait until ~/playing goes false; the replay's commands.
    ``from_reset``: reset and start with the physics paused, so the replay begins on the first tick
    after the reset (repeatable), else after the reset and a settle."""
    if from_reset:
        trigger(call, "pause_physics")
        trigger(call, "reset_simulation", retries=2)
    else:
        sim.reset(call)
    cmds_seen.clear()
    n_playing = playing.count
    resp = trigger(call, "replay_node/start")
    if from_reset:
        trigger(call, "unpause_physics")
    assert "playing" in resp.message
    assert ros.spin_until(lambda: any(m.data for m in list(playing.msgs)[n_playing:]), 10.0), "never played"
    assert ros.spin_until(lambda: playing.last is not None and not playing.last.data, timeout), "replay never ended"
    # an idle (empty) answer after the last command: one writer's messages arrive in order, so every
    # command sent before it is here too, however late this process takes them on a loaded machine
    def idle_last():
        last = cmds_seen.last
        return last is not None and not (last.points or last.joint_names)
    sim.run_for(0.1)
    assert ros.spin_until(idle_last, timeout), "no idle answer after the replay"
    return [m for m in cmds_seen.msgs if m.points or m.joint_names]  # not the idle answers (empty)


def _compare(rec: bag.JointStates, sim, t0: float, joints) -> tuple[float, float, dict]:
    """RMS and max |q_replay(T0 + s) - q_recorded(t_rec0 + s)| over the recording, and per-joint RMS."""
    got = {round(t_of(m) - t0, 6): m for m in sim.js.msgs if t_of(m) >= t0 - 1e-6}
    idx = [NAMES.index(j) for j in joints]
    rows_rec, rows_rep = [], []
    for k, t in enumerate(rec.t):
        m = got.get(round(t - rec.t[0], 6))
        if m is not None:
            rows_rec.append(rec.position[k, idx])
            rows_rep.append(np.array(m.position)[idx])
    assert len(rows_rec) >= 0.95 * len(rec.t), f"only {len(rows_rec)} of {len(rec.t)} replayed ticks seen"
    err = np.array(rows_rep) - np.array(rows_rec)
    per_joint = {j: float(np.sqrt(np.mean(err[:, i] ** 2))) for i, j in enumerate(joints)}
    return float(np.sqrt(np.mean(err ** 2))), float(np.abs(err).max()), per_joint


def _replay_each_source(ros, call, sim, replay, path, rec, moved, fallen, lockstep=False) -> dict:
    """Replay ``path`` with each source into the reset sim (from the first tick after a paused reset
    when ``lockstep``); per source what ``_check_replay`` measured. No fall allowed."""
    cmds_seen, playing = replay(path, "joint_trajectory")
    results = {}
    for source in ("joint_trajectory", "joint_states"):
        set_param(call, "replay_node", "source", source)
        fallen.clear()
        wall = time.monotonic()
        got = _replay_once(ros, call, sim, cmds_seen, playing, from_reset=lockstep)
        results[source] = _check_replay(path, source, got, rec, sim, moved, lockstep=lockstep,
                                        wall=time.monotonic() - wall)
        assert not any(m.data for m in fallen.msgs), f"the robot fell during the replay of {source}"
    return results


def _check_replay(path, source, cmds, rec, sim, moved, lockstep=False, wall=0.0) -> tuple[float, float]:
    """The replay's commands (what, when) and how close the replayed run came: (RMS over all joints,
    RMS over the moving joints)."""
    schedule = bag.Replay(path, source)
    assert cmds, "the replay sent nothing"
    if source == "joint_trajectory":
        # the recorded commands, unchanged, each at its recorded offset from the recording's start
        assert len(cmds) == len(schedule.commands)
        t0 = t_of(cmds[0]) - schedule.send_offset(0)
        for k, (c, r) in enumerate(zip(cmds, schedule.commands)):
            assert tuple(c.joint_names) == r.names and np.allclose(c.points[0].positions, r.points[0][1])
            assert abs(t_of(c) - t0 - schedule.send_offset(k)) < 1e-6, "a command was sent at another offset"
    else:
        # one command per tick it hears, stamped with that tick, all joints, time_from_start one tick. In
        # lockstep it hears every tick; free running, its clock queue (depth 10) may drop a tick on a
        # loaded machine: then that tick goes unanswered, none is answered twice
        t0 = t_of(cmds[0])
        stamps = np.array([t_of(c) for c in cmds])
        steps = np.round(np.diff(stamps) / TICK)
        assert np.allclose(np.diff(stamps), steps * TICK, atol=1e-6) and (steps >= 1).all()
        if lockstep:
            assert (steps == 1).all() and len(cmds) == len(rec.t)
        else:
            assert len(cmds) >= 0.98 * len(rec.t), (len(cmds), len(rec.t))
        assert tuple(cmds[0].joint_names) == NAMES
        tfs = cmds[0].points[0].time_from_start
        assert len(cmds[0].points) == 1 and tfs.sec == 0 and tfs.nanosec == 10_000_000
    if lockstep:  # the sim stepped once per answer: every replayed tick there, none skipped
        stamps = np.array([t_of(c) for c in cmds])
        replayed = sorted(t_of(m) for m in sim.js.msgs if stamps[0] - 1e-6 <= t_of(m) <= stamps[-1] + 1e-6)
        assert np.allclose(np.diff(replayed), TICK, atol=1e-6), "lockstep sim skipped a tick"
    rms, worst, per_joint = _compare(rec, sim, t0, NAMES)
    rms_moved, _, _ = _compare(rec, sim, t0, moved)
    worst_joints = [(j, round(e, 4)) for j, e in sorted(per_joint.items(), key=lambda kv: -kv[1])[:3]]
    print(f"replay of {source}{' into a lockstep sim' if lockstep else ''} ({wall:.1f} s wall incl. reset): "
          f"RMS {rms:.4f} rad over all joints, {rms_moved:.4f} rad over the {len(moved)} moving joints, "
          f"max {worst:.4f} rad; worst joints {worst_joints}")
    return rms, rms_moved


def _moving_joints(rec: bag.JointStates) -> list[str]:
    moved = [j for j in NAMES if np.ptp(rec.joint(j)) > 0.1]
    assert {"LShoulderPitch", "RElbowRoll", "LKneePitch", "RKneePitch", "LAnklePitch"} <= set(moved), moved
    return moved


@pytest.fixture
def replay(procs, module_graph, ros):
    """Start replay_node (``start(bag, source)``), with listeners on its commands and ~/playing."""
    state = {}

    def start(path, source):
        state["proc"] = module_graph.start("replay_node", namespace=NS, log="replay_node",
                                           params={"bag": path, "source": source})
        commands = ros.listen(JointTrajectory, name("joint_trajectory"))
        return commands, ros.listen(Bool, name("replay_node/playing"), latched=True)
    yield start
    if "proc" in state:
        assert state["proc"].poll() is None, module_graph.log("replay_node")[-3000:]
        module_graph.end(state["proc"])


@pytest.mark.realtime  # recorded and replayed in real time: beside no other graph (./run test)
def test_replay_reproduces_a_free_running_recording(sim, ros, call, replay):
    """setAngles from a script (unstamped) into a real-time sim; replayed from both sources."""
    fallen = ros.listen(Bool, name("fallen"), latched=True)
    path = record(ros, call, sim, POSTURES, RECORD_S)
    rec = bag.joint_states(path)
    moved = _moving_joints(rec)
    assert not any(m.data for m in fallen.msgs), "the recorded robot fell"
    results = _replay_each_source(ros, call, sim, replay, path, rec, moved, fallen)
    # an unstamped command's tick is known to the recorder only from when it came: one may be a tick off
    assert results["joint_trajectory"][1] < 0.02, results
    assert results["joint_states"][1] < 0.03, results


class PostureController:
    """A lockstep controller: answers every joint_states with setAngles toward the postures due by
    then (from ``begin()``), stamped with the state's stamp; before that it holds HeadYaw."""

    def __init__(self, ros):
        self.pub = ros.publisher(JointTrajectory, name("joint_trajectory"))
        self.targets = {"HeadYaw": STAND["HeadYaw"]}
        self.schedule, self.t0, self.active, self.last = [], None, False, None
        ros.subscribe(JointState, name("joint_states"), self.on_state)

    def begin(self, postures) -> None:
        self.schedule, self.t0 = list(postures), None

    def on_state(self, msg: JointState) -> None:
        if not self.active:
            return
        t = t_of(msg)
        if self.t0 is None and self.schedule:
            self.t0 = t
        while self.schedule and self.schedule[0][0] <= t - self.t0 + 1e-9:
            self.targets.update(self.schedule.pop(0)[1])
        cmd = set_angles_msg(0.0, list(self.targets), list(self.targets.values()))
        cmd.header.stamp = msg.header.stamp
        self.pub.publish(cmd)
        self.last = t


def test_replay_of_a_lockstep_recording_is_exact(sim, ros, call, replay):
    """Recorded and replayed in lockstep (the sim waits for each tick's command): independent of
    the machine's load, the replay of the commands gives the recorded run back."""
    ctl = PostureController(ros)
    assert ros.wait_for_subscriber(ctl.pub)
    fallen = ros.listen(Bool, name("fallen"), latched=True)
    # every tick is answered (the controller while recording, replay_node while playing or idle), so
    # the timeout only bounds a lost answer; a short one would step on without a late command
    lockstep = (("lockstep_timeout_s", 10.0), ("real_time_factor", 0.0), ("lockstep", True))
    try:
        for pname, value in lockstep:
            set_param(call, "sim_node", pname, value)
        ctl.active = True
        trigger(call, "pause_physics")  # from the first tick after the reset, as the replays below
        trigger(call, "reset_simulation", retries=2)
        trigger(call, "recorder_node/start")
        ctl.begin(POSTURES)
        trigger(call, "unpause_physics")
        wall = time.monotonic()
        assert ros.spin_until(lambda: ctl.t0 is not None and ctl.last - ctl.t0 >= RECORD_S, 60.0)
        print(f"lockstep recording: {RECORD_S} s of sim time in {time.monotonic() - wall:.2f} s wall")
        path = trigger(call, "recorder_node/stop").message.split()[1].rstrip(":")
        ctl.active = False
        rec = bag.joint_states(path)
        moved = _moving_joints(rec)
        assert not any(m.data for m in fallen.msgs), "the recorded robot fell"
        cmds = bag.commands(path)
        assert all(c.stamp == c.t for c in cmds) and len(cmds) >= len(rec.t) - 2, "one stamped command per tick"

        results = _replay_each_source(ros, call, sim, replay, path, rec, moved, fallen, lockstep=True)
    finally:
        ctl.active = False
        for pname, value in (("lockstep", False), ("real_time_factor", 1.0), ("lockstep_timeout_s", 1.0)):
            set_param(call, "sim_node", pname, value)
    assert results["joint_trajectory"][0] < 0.002, results
    assert results["joint_states"][1] < 0.03, results


def test_replay_start_without_a_readable_bag_answers_false(procs, ros, call, module_graph, tmp_path):
    module_graph.start("replay_node", name="replay_empty", namespace=NS, log="replay_empty")
    # safe to repeat: a just-started server can drop its first answer (see GraphClient.call)
    resp = call(Trigger, name("replay_empty/start"), timeout=START_TIMEOUT, retries=2)
    assert not resp.success and "no bag" in resp.message, resp.message
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "random.bin").write_bytes(np.random.default_rng(3).bytes(500))
    no_js = bag.write_bag(tmp_path / "odom_only", [("/rr/odom", "nav_msgs/msg/Odometry", 1 + k,
                                                    cdr.odometry(k * TICK, (0, 0, 0.3), (0, 0, 0, 1)))
                                                   for k in range(10)])
    for path, words in ((tmp_path / "missing", ["does not exist"]), (foreign, ["not a rosbag2 bag", "random.bin"]),
                        (no_js, ["no topic joint_states", "/rr/odom"])):
        set_param(call, "replay_empty", "bag", str(path))
        resp = call(Trigger, name("replay_empty/start"))
        print(f"start with bag {path.name}: {resp.success}, {resp.message}")
        assert not resp.success
        for w in words:
            assert w in resp.message, (w, resp.message)
    assert "Traceback" not in module_graph.log("replay_empty")
