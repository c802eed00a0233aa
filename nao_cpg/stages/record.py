"""Stage ``record``: the reference gait the CPG learns from (thesis ch. 4.1).

Starts sim_node (lockstep), walk_node and recorder_node as processes on a domain of their own,
resets the sim, starts the recorder, stands ``settle_s``, sends one ``move_to`` straight ahead,
waits for ``walk_node/walking`` to go true and then false, stands ``settle_s`` again, pauses and stops the
recorder. The bag goes to ``<output>/reference_walk``; the thesis' Fig. 4.1.1-4.1.4 analogues to
``<output>/figures``; the measured numbers to ``<output>/record.yaml``.
"""
from __future__ import annotations

import math
import shutil
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import yaml

from nao_cpg import cdr
from nao_cpg.geometry import displacement
from nao_cpg.graph import NodeGraph
from nao_cpg.stages import LOCKSTEP_SIM, StageError, output_folder
from nao_cpg.stages.graph_driver import CALL_TIMEOUT, START_TIMEOUT, GraphDriver, pose, stamp

BAG_NAME = "reference_walk"


@dataclass
class Recording:
    bag: Path
    goal_x_m: float
    distance_m: float  # torso x travelled from the move_to to the end (odometry)
    lateral_m: float
    heading_deg: float
    walk_s: float  # sim time from move_to until walking went false
    speed_m_s: float  # distance / walk_s (moveInit, start and stop included)
    steady_speed_m_s: float  # over the steady gait cycles
    fallen: bool
    messages: dict  # topic -> count in the bag
    period_s: float
    steady_cycles: int
    figures: list

    def to_yaml(self) -> str:
        d = asdict(self)
        d["bag"], d["figures"] = str(self.bag), [str(f) for f in self.figures]
        return yaml.safe_dump(d, sort_keys=False)


@dataclass
class Walked:
    """The walk ``walk_and_record`` recorded, from its bag (sim time in s, poses (x, y, yaw) in the odom
    frame): a loaded machine's client can fall seconds behind a lockstep sim, the recorder cannot."""
    bag: Path  # as the recorder closed it
    start: tuple  # the first state after the reset
    end: tuple  # the state the physics paused after
    t_goal: float
    t_end: float  # walk_node's last command that moved a joint (it answers with empty ones once idle)
    fallen: bool


def _walked(path: Path, fallen: bool) -> tuple[Walked, float | None]:
    """(the walk, the sim time of walk_node's first command that moved a joint)."""
    from nao_cpg import bag
    from nao_cpg.geometry import yaw_of_quaternion

    o = bag.odometry(path)
    poses = [(float(o.xyz[k, 0]), float(o.xyz[k, 1]), yaw_of_quaternion(*o.quaternion[k])) for k in (0, -1)]
    moving = [c.stamp for c in bag.commands(path) if c.points]
    walked = Walked(path, poses[0], poses[1], float(o.t[0]), moving[-1] if moving else float(o.t[0]), fallen)
    return walked, moving[0] if moving else None


def start_nodes(graph: NodeGraph, bag_dir: Path, arm_swing: bool = True, storage: str = "mcap",
                compression: str = "zstd") -> None:
    """sim_node (``LOCKSTEP_SIM``), walk_node and recorder_node (both on sim time)."""
    graph.start("sim_node", params=LOCKSTEP_SIM)
    # open loop: odom and joint_states come on two topics, feedback would make the walk unrepeatable
    graph.start("walk_node", params={"use_sim_time": True, "arm_swing": arm_swing, "odometry_feedback": False})
    graph.start("recorder_node", params={"use_sim_time": True, "output_dir": str(bag_dir), "storage": storage,
                                         "compression": compression})


class _Recording:
    """The topics and services ``walk_and_record`` drives a running graph through (a GraphClient ``ros``)."""

    def __init__(self, graph: NodeGraph, ros, log) -> None:
        from geometry_msgs.msg import Pose2D
        from nav_msgs.msg import Odometry
        from std_msgs.msg import Bool
        from trajectory_msgs.msg import JointTrajectory

        self.ros, self.log = ros, log
        self.driver = GraphDriver(graph, ros, "record", log)
        self.wait, self.trigger = self.driver.wait, self.driver.trigger
        self.odom = ros.listen(Odometry, "odom")
        self.walking = ros.listen(Bool, "walk_node/walking", maxlen=10, latched=True)
        # the sim time the walk ended, exactly: the stamp of walk_node's first empty command after it
        # (a loaded client reads odom seconds behind the sim, so the odom in hand when walking turns
        # false is no measure of when it did)
        self.t_goal: float | None = None
        self.t_idle: float | None = None
        self.moved = False
        ros.subscribe(JointTrajectory, "joint_trajectory", self._on_command, raw=True)
        self.fallen = ros.listen(Bool, "fallen", maxlen=10, latched=True)
        self.move_to = ros.publisher(Pose2D, "move_to")
        self.Pose2D = Pose2D

    def _on_command(self, data: bytes) -> None:
        t, joints = cdr.read_trajectory_head(data)
        if self.t_goal is None or self.t_idle is not None or t < self.t_goal - 1e-6:
            return
        if joints:
            self.moved = True
        elif self.moved:
            self.t_idle = t

    def has_fallen(self) -> bool:
        return self.fallen.last is not None and self.fallen.last.data

    def start(self, distance_m: float) -> tuple[tuple, float, str]:
        """With the physics paused: reset, start the recorder, hand walk_node the goal; unpause.
        (the reset pose, its sim time, the recorder's answer)."""
        odom, wait, trigger = self.odom, self.wait, self.trigger
        wait(lambda: self.ros.node.count_publishers("odom") > 0 and self.walking.last is not None, START_TIMEOUT,
             "no sim_node publishing odometry or no answer from walk_node")
        self.driver.wait_recorder_matched()  # the recorder must hear every publisher before the recording starts
        wait(lambda: self.move_to.get_subscription_count() > 0, START_TIMEOUT, "walk_node not subscribed to move_to")
        # Paused, the sim is reset, the recorder started and the goal handed to walk_node; the walk
        # then starts on the first tick after the reset, so the same command records the same bag.
        trigger("pause_physics", START_TIMEOUT)  # answered once the recorder has what came before it
        trigger("reset_simulation", START_TIMEOUT)
        message = trigger("recorder_node/start", START_TIMEOUT)
        self.move_to.publish(self.Pose2D(x=float(distance_m), y=0.0, theta=0.0))
        if not self.ros.delivered(self.move_to, CALL_TIMEOUT):
            raise self.driver.failed(f"walk_node did not take the move_to goal within {CALL_TIMEOUT} s")
        n_odom = odom.count
        trigger("unpause_physics", START_TIMEOUT)
        wait(lambda: odom.count > n_odom, 30.0, "no odometry after unpause_physics")
        self.t_goal = stamp(odom.msgs[n_odom])
        return pose(odom.msgs[n_odom]), self.t_goal, message

    def follow(self, start: tuple, t_goal: float, walk_timeout_s: float) -> None:
        """Log the walk every 2 s of sim time until it ends (or the robot falls)."""
        odom, walking, wait = self.odom, self.walking, self.wait
        last_print = t_goal
        wait(lambda: walking.last.data, 30.0, "walk_node did not start walking")
        while walking.last.data and not self.has_fallen():
            wait(lambda: stamp(odom.last) - last_print >= 2.0 or not walking.last.data or self.has_fallen(),
                 walk_timeout_s, "the walk did not end")
            last_print = stamp(odom.last)
            x, y, _ = pose(odom.last)
            self.log(f"[record] t={last_print:6.2f} s  x={x - start[0]:+.3f} m  y={y - start[1]:+.3f} m")

    def finish(self, settle_s: float) -> None:
        """Stand ``settle_s`` from the walk's end (unless fallen), pause, stop the recorder, unpause."""
        if not self.has_fallen():
            self.wait(lambda: self.t_idle is not None or self.has_fallen(), 60.0, "no command from walk_node "
                      "after the walk")
            end = self.t_idle if self.t_idle is not None else stamp(self.odom.last)
            self.wait(lambda: stamp(self.odom.last) >= end + settle_s, 60.0 + 10 * settle_s,
                      f"no {settle_s} s of sim time after the walk")
        # paused first, so the bag ends on a whole tick: every topic's last message is the same tick's
        self.trigger("pause_physics", CALL_TIMEOUT)
        self.ros.spin_for(0.3)  # walk_node's answer to the last state reaches the recorder too
        self.trigger("recorder_node/stop", 30.0)
        self.trigger("unpause_physics", CALL_TIMEOUT)  # as it was before the call


def walk_and_record(graph: NodeGraph, ros, distance_m: float, settle_s: float = 1.0,
                    walk_timeout_s: float = 600.0, log=print) -> Walked:
    """On a running graph (``start_nodes``) with a ``nao_cpg.client.GraphClient`` ``ros``: with the
    physics paused, reset the sim, start the recorder and send moveTo(distance_m, 0, 0); unpause;
    wait for the walk to end, stand ``settle_s``, pause, stop the recorder, unpause. StageError if a node dies, a
    service fails or something does not happen in time."""
    from nao_cpg.client import ClientError

    with ros.scoped():  # its subscriptions end with it
        rec = _Recording(graph, ros, log)
        try:
            start, t_goal, message = rec.start(distance_m)
            log(f"[record] moveTo({distance_m}, 0, 0) from t={t_goal:.2f} s")
            rec.follow(start, t_goal, walk_timeout_s)
            rec.finish(settle_s)
        except ClientError as exc:
            raise rec.driver.failed(str(exc)) from None
        fallen = rec.has_fallen()
    walked, walking_from = _walked(Path(message.removeprefix("recording to ")), fallen)
    if walking_from is None or walking_from > walked.t_goal + 0.025:
        log(f"[record] warning: walk_node started walking at t={walking_from} s, not on the first tick "
            f"(t={walked.t_goal:.2f} s): the move_to arrived late, this bag is not reproducible bit for bit")
    return walked


def record_reference(output: str | Path, distance_m: float = 1.0, settle_s: float = 1.0,
                     arm_swing: bool = True, storage: str = "mcap", compression: str = "zstd",
                     domain_id: int | None = None, log=print) -> Recording:
    """Walk ``distance_m`` straight ahead with the reference engine and bag it (see the module doc)."""
    from nao_cpg import bag
    from nao_cpg.client import GraphClient
    from nao_cpg.figures.gait import reference_gait_figures

    out = output_folder(output)
    target = out / BAG_NAME
    if target.exists():
        shutil.rmtree(target)
    with NodeGraph(domain_id=domain_id, workdir=out / "graph") as graph:
        log(f"[record] sim_node, walk_node, recorder_node on ROS_DOMAIN_ID={graph.domain_id} (localhost only)")
        start_nodes(graph, out / "graph" / "bags", arm_swing, storage, compression)
        with GraphClient("nao_cpg_record", env=graph.env) as ros:
            walked = walk_and_record(graph, ros, distance_m, settle_s, log=log)
    shutil.move(str(walked.bag), target)
    if walked.fallen:
        raise StageError(f"the robot fell during the reference walk (bag kept in {target})")
    moved = displacement(walked.start, walked.end)
    summary = reference_gait_figures(target, out / "figures")
    o = bag.odometry(target)
    xy = lambda t: np.array([np.interp(t, o.t, o.xyz[:, k]) for k in (0, 1)])  # noqa: E731
    steady = float(np.linalg.norm(xy(summary.t_end) - xy(summary.t_start)) / (summary.t_end - summary.t_start))
    walk_s = walked.t_end - walked.t_goal
    result = Recording(
        bag=target, goal_x_m=float(distance_m), distance_m=moved.forward_m, lateral_m=moved.lateral_m,
        heading_deg=math.degrees(moved.heading_change_rad), walk_s=walk_s,
        speed_m_s=moved.forward_m / max(walk_s, 1e-9), steady_speed_m_s=steady, fallen=walked.fallen,
        messages={t.name: t.count for t in bag.info(target).topics.values()}, period_s=summary.period_s,
        steady_cycles=summary.n_cycles, figures=list(summary.figures))
    (out / "record.yaml").write_text(result.to_yaml())
    return result
