"""The reference gait over DDS, as a user records and replays it: sim_node (lockstep) + walk_node +
recorder_node processes walk a moveTo into a bag that holds exactly what was published (and the
same bag again when asked again); the bag
shipped in data/ is a whole steady walk; replayed open loop into a fresh sim by replay_node it walks
(nearly) as far as the recording did."""
import math
from pathlib import Path

import numpy as np
import pytest
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from nao_cpg import bag
from nao_cpg.figures.gait import reference_gait_figures
from nao_cpg.stages import LOCKSTEP_SIM
from nao_cpg.stages.record import start_nodes, walk_and_record
from nao_cpg.nodes.messages import reset_at
from nao_cpg.stamps import stamp_seconds

from checks import odom_at, paused_odom

pytestmark = pytest.mark.graph
SHIPPED = Path(__file__).resolve().parents[1] / "data" / "reference_walk"
WALK_TIMEOUT = 300.0  # wall s for a 1 m walk (~15 s of sim time at 2-10x real time)


def _stamp(msg) -> float:
    return stamp_seconds(msg.header.stamp)


class _RawListener:
    """Serialized messages of one topic, decoded (by rosbags) when asked for."""

    def __init__(self, msg_type):
        self.msg_type, self.data = msg_type, []
        self.name = f"{msg_type.__module__.split('.')[0]}/msg/{msg_type.__name__}"

    @property
    def msgs(self) -> list:
        return [bag.typestore().deserialize_cdr(bytes(d), self.name) for d in self.data]

    @property
    def last(self):
        return bag.typestore().deserialize_cdr(bytes(self.data[-1]), self.name)


def _forward(start, end) -> float:
    return math.cos(start[2]) * (end[0] - start[0]) + math.sin(start[2]) * (end[1] - start[1])


def test_moveto_recording_holds_exactly_what_was_published(graph, ros, tmp_path):
    start_nodes(graph, tmp_path / "bags", compression="none")
    # what this node hears, as the bytes it was sent: converting each to a message object as it
    # comes lets a loaded machine's node fall more than the sim's 10 s of history behind
    js, odom, cmds = _RawListener(JointState), _RawListener(Odometry), _RawListener(JointTrajectory)
    subscriptions = [ros.subscribe(listener.msg_type, topic, listener.data.append, depth=5000, raw=True)
                     for listener, topic in ((js, "joint_states"), (odom, "odom"), (cmds, "joint_trajectory"))]
    assert ros.spin_until(lambda: all(sub.get_publisher_count() for sub in subscriptions), 60.0)
    assert ros.call(Trigger, "unpause_physics", timeout=60.0).success  # the stage's sim starts paused
    assert ros.spin_until(lambda: js.data and odom.data and cmds.data, 60.0)  # this node hears them all
    walked = walk_and_record(graph, ros.session, 0.6, settle_s=0.5, log=lambda *_: None)
    assert not walked.fallen
    forward = _forward(walked.start, walked.end)
    assert abs(forward - 0.6) < 0.10, forward
    assert walked.end[2] - walked.start[2] < math.radians(10)

    states = bag.joint_states(walked.bag)
    t0, t1 = states.t[0], states.t[-1]
    # what was still on its way to this node when the recorder stopped
    assert ros.spin_until(lambda: _stamp(js.last) >= t1 and _stamp(odom.last) >= t1, 60.0)
    # the walk and the standing after it (settle_s from when walking went false, a few ticks before
    # the last command that moved a joint)
    assert t1 - t0 >= walked.t_end - walked.t_goal + 0.4
    assert np.allclose(np.diff(states.t), 0.01, atol=1e-6), "one joint_states per 10 ms tick, none lost"

    seen = {round(_stamp(m), 6): m for m in js.msgs if t0 - 1e-6 <= _stamp(m) <= t1 + 1e-6}
    in_bag = set(np.round(states.t, 6))
    assert sorted(seen) == sorted(in_bag), (sorted(set(seen) - in_bag), sorted(in_bag - set(seen)), len(states.t))
    sent = np.array([seen[round(t, 6)].position for t in states.t])
    assert np.array_equal(states.position, sent), "the bag holds the published angles, bit for bit"
    assert states.names == tuple(js.last.name)

    o = bag.odometry(walked.bag)
    seen_odom = {round(_stamp(m), 6): m for m in odom.msgs if t0 - 1e-6 <= _stamp(m) <= t1 + 1e-6}
    assert sorted(seen_odom) == list(np.round(o.t, 6))
    assert np.array_equal(o.xyz, [[seen_odom[round(t, 6)].pose.pose.position.x,
                                   seen_odom[round(t, 6)].pose.pose.position.y,
                                   seen_odom[round(t, 6)].pose.pose.position.z] for t in o.t])

    recorded = bag.commands(walked.bag)
    moving = [c for c in recorded if c.points]
    got = {round(_stamp(m), 6): m for m in cmds.msgs if m.points and t0 - 1e-6 <= _stamp(m) <= t1 + 1e-6}
    assert len(moving) == len(got) >= (walked.t_end - walked.t_goal) * 100 - 5
    for c in moving:
        assert np.array_equal(c.points[0][1], got[round(c.stamp, 6)].points[0].positions)

    counts = {t.name: t.count for t in bag.info(walked.bag).topics.values()}
    assert set(counts) == {"/" + t for t in bag.DEFAULT_TOPICS + bag.TF_TOPICS}
    for topic in ("/odom", "/imu", "/cop", "/com", "/fsr"):  # published once per tick, like joint_states
        # (the recording may stop between two topics of one tick: one message either way)
        assert abs(counts[topic] - len(states.t)) <= 1, (topic, counts[topic], len(states.t))

    # the same command again records the same walk, bit for bit (only the standing after it, timed
    # by this node's wall clock, may be longer or shorter); what this node no longer reads, it drops
    for sub in subscriptions:
        ros.destroy(sub)
    walked2 = walk_and_record(graph, ros.session, 0.6, settle_s=0.5, log=lambda *_: None)
    again = bag.joint_states(walked2.bag)
    n = min(len(again.t), len(states.t))
    differ = np.flatnonzero(np.any(again.position[:n] != states.position[:n], axis=1))
    assert differ.size == 0, (f"{differ.size} of {n} ticks differ, the first at {differ[0]} "
                              f"({states.t[differ[0]] - states.t[0]:.2f} s); {walked}, {walked2}")
    assert states.t[n - 1] - states.t[0] >= walked.t_end - walked.t_goal


def test_shipped_reference_bag_is_a_steady_walk(tmp_path):
    info = bag.info(SHIPPED)
    assert {t for t in info.topics} >= {"/" + t for t in bag.DEFAULT_TOPICS}
    summary = reference_gait_figures(SHIPPED, tmp_path)
    print(summary.format())
    assert summary.n_cycles >= 8
    assert abs(summary.period_s - 2 * 0.42) < 0.02  # two steps of NAOqi's 0.42 s step period
    states = bag.joint_states(SHIPPED)
    assert set(bag.WALK_JOINTS) <= set(states.names)
    o = bag.odometry(SHIPPED)
    assert o.xyz[-1, 0] - o.xyz[0, 0] > 0.9 and o.xyz[:, 2].min() > 0.29  # walked, never fell


@pytest.mark.parametrize("source", bag.SOURCES)
def test_replay_of_the_shipped_walk_walks_as_far_in_a_fresh_sim(graph, ros, source):
    o = bag.odometry(SHIPPED)
    recorded = float(np.hypot(*(o.xyz[-1, :2] - o.xyz[0, :2])))
    graph.start("sim_node", params=LOCKSTEP_SIM)  # paused: the replay starts it
    graph.start("replay_node", params={"use_sim_time": True, "bag": str(SHIPPED), "source": source})
    odom = ros.listen(Odometry, "odom")
    playing = ros.listen(Bool, "replay_node/playing", maxlen=10, latched=True)
    fallen = ros.listen(Bool, "fallen", maxlen=10, latched=True)
    assert ros.spin_until(lambda: ros.node.count_publishers("odom") > 0 and playing.last is not None, 60.0), (
        graph.log("sim_node") + graph.log("replay_node"))
    answers = {}
    for service in ("pause_physics", "reset_simulation", "replay_node/start"):  # from the reset on: repeatable
        answers[service] = ros.call(Trigger, service, timeout=30.0)
        assert answers[service].success, service
    assert ros.spin_until(lambda: playing.last.data, 30.0)
    assert ros.call(Trigger, "unpause_physics", timeout=30.0).success
    start = odom_at(ros, odom, reset_at(answers["reset_simulation"].message)).pose.pose.position
    assert ros.spin_until(lambda: not playing.last.data or fallen.last.data, WALK_TIMEOUT), graph.log("replay_node")
    end = paused_odom(ros, odom).pose.pose.position
    walked = math.hypot(end.x - start.x, end.y - start.y)  # the thesis' walkDistance
    print(f"replay ({source}): {walked:.3f} m of the recorded {recorded:.3f} m ({walked / recorded:.1%}), "
          f"fallen {fallen.last.data}")
    assert not fallen.last.data and end.z > 0.29
    assert walked >= 0.8 * recorded
