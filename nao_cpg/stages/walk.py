"""Stage ``walk``: the learned CPG walks the simulated robot by itself, bagged (thesis ch. 5.1/5.2).

Starts sim_node (lockstep), cpg_node and recorder_node as processes on a domain of their own; with
the physics paused it resets the sim and starts the recorder, has cpg_node begin at the reset
posture, unpauses and watches ``odom`` and ``fallen`` for ``seconds`` of sim time (or to the first
fallen tick); the sim pauses itself at the last tick (sim_node's ``pause_at_s``: the bag ends there
however far behind this process reads), or is paused at a fall; then it stops cpg_node and the
recorder. Two ways to get the CPG:

* ``model_file`` (default ``<output>/cpg.yaml``, written by ``nao-cpg learn``): cpg_node loads it;
* ``params_file`` (a ROS params file such as the GA's ``best.yaml``): cpg_node starts with it and
  learns the teaching bag (``default_teach_bag(output)``) with those parameters over its
  ``~/learn`` service, into ``<output>/cpg_tuned.yaml``.

The bag goes to ``<output>/cpg_walk`` (``cpg_walk_tuned``), the numbers to ``<output>/walk.yaml``
(``walk_tuned.yaml``): the thesis' walkDistance |xy_end - xy_start| of the torso, forward and
lateral in the start heading's frame, heading change, fall, sim seconds walked. Interrupted
(Ctrl-C), the graph ends its nodes with SIGINT first and the recorder closes the bag it had, under
``<output>/graph_walk[_tuned]/bags``.
"""
from __future__ import annotations

import math
import shutil
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import yaml

from nao_cpg.files import read_yaml
from nao_cpg.geometry import displacement
from nao_cpg.graph import NodeGraph
from nao_cpg.stages import LOCKSTEP_SIM, StageError
from nao_cpg.stages.course import STEERED_PARAMS, boundaries, leg_results, path_figure
from nao_cpg.stages.graph_driver import CALL_TIMEOUT, START_TIMEOUT, GraphDriver

if TYPE_CHECKING:
    from nao_cpg.client import GraphClient

LEARN_TIMEOUT = 300.0  # wall s for cpg_node/learn (the GA's learn_timeout_s)
STALL_S = 30.0  # wall s without odometry while walking before the sim counts as dead


@dataclass
class CpgWalk:
    bag: Path
    model: str  # the CPG file cpg_node walked with
    params_file: str | None  # the ROS params file it learned with (None: model loaded as is)
    learned: str | None  # cpg_node/learn's answer when it learned here
    joints: list  # the joints the CPG drove
    seconds: float  # sim seconds asked for
    walk_s: float  # sim seconds walked (less if it fell)
    distance_m: float  # |xy_end - xy_start| of the torso (the thesis' walkDistance)
    forward_m: float  # in the frame of the start heading
    lateral_m: float
    heading_deg: float
    speed_m_s: float  # distance / walk_s
    fell: bool
    t_start: float  # sim time (odom stamp) of the first tick after the unpause (the reset pose)
    t_end: float  # sim time of the last tick counted (seconds later, or the first fallen one)
    start: list  # torso [x, y, yaw] at t_start (odom frame, m and rad)
    end: list  # at t_end
    messages: dict  # topic -> count in the bag
    course: list | None = None  # a steered walk: per leg its command and what it walked (stages.course)
    figure: str | None = None  # its x–y path

    def to_yaml(self) -> str:
        d = asdict(self)
        d["bag"] = str(self.bag)
        return yaml.safe_dump(d, sort_keys=False)


def read_params_file(path: Path) -> dict:
    """The parameters a ROS params file gives cpg_node (``/**`` and ``cpg_node`` sections merged);
    StageError if it is not one."""
    try:
        doc = read_yaml(Path(path).read_text())
    except FileNotFoundError:
        raise StageError(f"no params file {path}") from None
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise StageError(f"cannot read the params file {path}: {exc}") from None
    sections = [v.get("ros__parameters") for v in doc.values() if isinstance(v, dict)] if isinstance(doc, dict) else []
    if not sections or not all(isinstance(s, dict) for s in sections):
        raise StageError(f"{path} is not a ROS params file (<node>: ros__parameters: {{...}}), e.g. the GA's best.yaml")
    params = {}
    for node, section in doc.items():
        if str(node).strip("/") in ("**", "cpg_node"):
            params.update(section["ros__parameters"])
    return params


def start_walk_nodes(graph: NodeGraph, bag_dir: Path, cpg_params: dict, params_file: Path | None = None,
                     storage: str = "mcap", compression: str = "zstd") -> None:
    """sim_node (``LOCKSTEP_SIM``), cpg_node (``cpg_params``; ``params_file`` first, so
    ``cpg_params`` win) and recorder_node (on sim time, bags under ``bag_dir``)."""
    graph.start("sim_node", params=LOCKSTEP_SIM)
    # use_sim_time off, as on the GA's workers: cpg_node stamps each command like the state it answers
    graph.start("cpg_node", params={"use_sim_time": False, **cpg_params}, params_file=params_file)
    graph.start("recorder_node", params={"use_sim_time": True, "output_dir": str(bag_dir), "storage": storage,
                                         "compression": compression})


@dataclass
class RecordedCpgWalk:
    bag: Path
    start: tuple  # (x, y, yaw)
    end: tuple
    t_start: float
    t_end: float
    fell: bool
    learned: str | None


def walk_and_record_cpg(graph: NodeGraph, ros: GraphClient, seconds: float, learn: bool = False, tag: str = "walk",
                        log=print, course: list | None = None) -> RecordedCpgWalk:
    """On a running graph (``start_walk_nodes``) with a ``nao_cpg.client.GraphClient`` ``ros``: with
    the physics paused, stop cpg_node, reset the sim, (``learn``: cpg_node/learn,) start the
    recorder and cpg_node; unpause; watch odom and fallen for ``seconds`` of sim time or to the
    first fallen tick (``nodes.episode.EpisodeDriver``); pause, stop cpg_node and the recorder.
    ``course`` (``stages.course.Leg``s, as long as ``seconds`` in all): cpg_node starts on the first
    leg's cmd_vel instead of ~/start, and each further leg is sent while the sim has paused itself at
    the end of the one before."""
    from std_msgs.msg import Bool

    from nao_cpg.client import ClientError
    from nao_cpg.nodes.episode import EpisodeDriver, tick_pose

    drive = GraphDriver(graph, ros, tag, log)
    episode = EpisodeDriver(ros, STALL_S, fail=drive.failed, alive=drive.alive)
    running = ros.listen(Bool, "cpg_node/running", maxlen=10, latched=True)
    try:
        drive.wait(lambda: running.last is not None, START_TIMEOUT, "no cpg_node")
        drive.wait_recorder_matched()
        episode.wait_ready(START_TIMEOUT, joint_states_readers=2)  # cpg_node and recorder_node
        drive.trigger("pause_physics")  # answered once the recorder has what came before it
        drive.trigger("cpg_node/stop")
        drive.trigger("reset_simulation")
        learned = drive.trigger("cpg_node/learn", LEARN_TIMEOUT) if learn else None
        message = drive.trigger("recorder_node/start")
        legs = _Legs(drive, ros, course, tag, log) if course else None

        def start() -> None:
            if legs:
                legs.send(0)  # an idle cpg_node starts on it, at the next joint_states: the reset posture
            else:
                drive.trigger("cpg_node/start")  # begins at the next joint_states: the reset posture
            drive.set_parameter("sim_node", "pause_on_fall", True)  # the bag and the walk end at a fall
            drive.trigger("unpause_physics")
            drive.wait(lambda: episode.odometry, CALL_TIMEOUT, "no odometry after unpause_physics")
            t0 = episode.odometry[0][0]
            # the sim pauses itself at t0 + seconds (or the first leg's end), so the bag ends there
            # however far behind we read
            drive.set_parameter("sim_node", "pause_at_s", t0 + (legs.begin(t0) if legs else seconds))
            log(f"[{tag}] the CPG walks for {seconds:g} s of sim time from t={t0:.2f} s")

        def progress(first, last) -> None:
            (x0, y0, _), (x, y, _) = tick_pose(first), tick_pose(last)
            log(f"[{tag}] t={last[0] - first[0]:6.2f} s  x={x - x0:+.3f} m  y={y - y0:+.3f} m")

        # the last tick: where the physics stopped (pause_at_s, the fall, or this call if later)
        walked = episode.run(seconds, start, lambda: drive.trigger("pause_physics"),
                             timeout=120.0 + 20.0 * seconds, progress=progress, poll=legs.poll if legs else None)
        drive.set_parameter("sim_node", "pause_at_s", 0.0)
        drive.set_parameter("sim_node", "pause_on_fall", False)
        drive.trigger("cpg_node/stop")
        ros.spin_for(0.3)  # cpg_node's answer to the last state reaches the recorder too
        drive.trigger("recorder_node/stop")
    except ClientError as exc:
        raise drive.failed(str(exc)) from None
    return RecordedCpgWalk(Path(message.removeprefix("recording to ")), walked.start, walked.end, walked.t_start,
                           walked.t_end, walked.fell, learned)


class _Legs:
    """A course's legs sent to cpg_node as cmd_vel: the first at the start, each further one once the
    sim has paused itself at the end of the leg before (``pause_at_s``), which then runs on."""

    def __init__(self, drive: GraphDriver, ros: GraphClient, course: list, tag: str, log):
        from geometry_msgs.msg import Twist
        self.drive, self.ros, self.course, self.tag, self.log = drive, ros, course, tag, log
        self.ends = boundaries(course)
        self.t0, self.next = 0.0, 1
        self.pub = ros.publisher(Twist, "cmd_vel")
        drive.wait(lambda: self.pub.get_subscription_count() > 0, START_TIMEOUT, "cpg_node not subscribed to cmd_vel")

    def send(self, k: int) -> None:
        from geometry_msgs.msg import Twist, Vector3
        leg = self.course[k]
        self.pub.publish(Twist(linear=Vector3(x=leg.vx), angular=Vector3(z=leg.wz)))
        if not self.ros.delivered(self.pub, CALL_TIMEOUT):
            raise self.drive.failed(f"cpg_node did not take leg {k + 1}'s cmd_vel within {CALL_TIMEOUT} s")
        self.log(f"[{self.tag}] leg {k + 1}/{len(self.course)}: cmd_vel vx {leg.vx:g} m/s, wz {leg.wz:+g} rad/s "
                 f"for {leg.seconds:g} s")

    def begin(self, t0: float) -> float:
        """The walk began at sim time ``t0``: the sim seconds after it at which the first leg ends."""
        self.t0 = t0
        return self.ends[0]

    def poll(self, odometry: list) -> None:
        k = self.next
        if k < len(self.ends) and odometry and odometry[-1][0] >= self.t0 + self.ends[k - 1] - 1e-6:
            self.send(k)  # the sim has paused itself at the end of leg k
            self.drive.set_parameter("sim_node", "pause_at_s", self.t0 + self.ends[k])
            self.drive.trigger("unpause_physics")
            self.next = k + 1


def _cpg_to_walk(out: Path, model_file: str | Path | None, params_file: str | Path | None,
                 joints: list | tuple | None, log) -> tuple[Path, dict, Path | None]:
    """(the CPG file cpg_node walks with, cpg_node's parameters, the params file it learns with or
    None): a params file learns the teaching bag into ``<out>/cpg_tuned.yaml``; else the model
    file (default ``<out>/cpg.yaml``) is loaded as is. StageError if neither can be had."""
    from nao_cpg import cpg
    from nao_cpg.stages.learn import MODEL_FILE, default_teach_bag

    if params_file is not None:
        params_file = Path(params_file).resolve()
        given = read_params_file(params_file)
        model = out / "cpg_tuned.yaml"
        cpg_params = {"teach_bag": str(default_teach_bag(out)), "model_file": str(model)}
        if joints:
            cpg_params["joints"] = list(joints)
        log(f"[walk] cpg_node learns with {params_file} ({', '.join(f'{k} {v}' for k, v in given.items())})")
        return model, cpg_params, params_file
    model = Path(model_file) if model_file else out / MODEL_FILE
    if not model.exists():
        raise StageError(f"no learned CPG {model}: run `nao-cpg learn --output {out}` first "
                         "(or give a model file, or a params file to learn with)")
    try:
        net = cpg.load(model)
    except (ValueError, OSError) as exc:
        raise StageError(f"cannot load the CPG: {exc}") from None
    if joints and tuple(joints) != tuple(net.joints):
        raise StageError(f"{model} drives {list(net.joints)}, not {list(joints)}: learn those joints "
                         "(or walk with a params file, which learns them here)")
    return model, {"model_file": str(model.resolve())}, None


def walk_cpg(output: str | Path, seconds: float = 20.0, model_file: str | Path | None = None,
             params_file: str | Path | None = None, joints: list | tuple | None = None,
             domain_id: int | None = None, log=print, course: list | None = None) -> CpgWalk:
    """The CPG walks ``seconds`` of sim time, bagged and measured (see the module doc). ``course``
    (``stages.course.Leg``s): the steered walker follows them as cmd_vel instead, for as long as they
    last, with the model's calibration (``nao-cpg calibrate``), the body rhythm and the heading hold;
    the bag goes to ``cpg_walk_course``, the numbers to ``walk_course.yaml``, the x–y path to
    ``figures/walk_course_path.png``."""
    from nao_cpg import bag, cpg
    from nao_cpg.client import GraphClient

    out = Path(output)
    if course:
        if params_file is not None:
            raise StageError("a course walks a calibrated model file, not a params file to learn with")
        seconds = boundaries(course)[-1]
    if not seconds > 0:
        raise StageError(f"seconds must be > 0, got {seconds}")
    model, cpg_params, params_file = _cpg_to_walk(out, model_file, params_file, joints, log)
    tuned = params_file is not None
    suffix = "_tuned" if tuned else "_course" if course else ""
    if course:
        if cpg.load(model).calibration is None:
            raise StageError(f"{model} has no calibration to steer by: run `nao-cpg calibrate --output {out}` first")
        cpg_params.update(STEERED_PARAMS)
    out.mkdir(parents=True, exist_ok=True)
    target = out / f"cpg_walk{suffix}"
    if target.exists():
        shutil.rmtree(target)
    workdir = out / f"graph_walk{suffix}"
    with NodeGraph(domain_id=domain_id, workdir=workdir) as graph:
        log(f"[walk] sim_node, cpg_node, recorder_node on ROS_DOMAIN_ID={graph.domain_id} (localhost only)")
        start_walk_nodes(graph, workdir / "bags", cpg_params, params_file)
        with GraphClient("nao_cpg_walk", env=graph.env) as ros:
            walked = walk_and_record_cpg(graph, ros, float(seconds), learn=tuned, log=log, course=course)
    shutil.move(str(walked.bag), target)
    try:
        net = cpg.load(model)
    except (ValueError, OSError) as exc:
        raise StageError(f"cpg_node walked, but its CPG file does not load: {exc}") from None
    moved = displacement(walked.start, walked.end)
    walk_s = walked.t_end - walked.t_start
    distance = moved.distance_m
    result = CpgWalk(
        bag=target, model=str(model.resolve()), params_file=str(params_file) if tuned else None,
        learned=walked.learned, joints=list(net.joints), seconds=float(seconds), walk_s=walk_s,
        distance_m=distance, forward_m=moved.forward_m, lateral_m=moved.lateral_m,
        heading_deg=math.degrees(moved.heading_change_rad), speed_m_s=distance / max(walk_s, 1e-9),
        fell=walked.fell, t_start=walked.t_start, t_end=walked.t_end, start=list(walked.start),
        end=list(walked.end), messages={t.name: t.count for t in bag.info(target).topics.values()})
    if course:
        result.course, result.figure = _course_results(out, target, course, log)
    (out / f"walk{suffix}.yaml").write_text(result.to_yaml())
    kind = "tuned" if tuned else "steered" if course else "learned"
    log(f"[walk] the {kind} CPG walked {distance:.3f} m in {walk_s:.2f} s of sim time "
        f"({result.forward_m:+.3f} m forward, {result.lateral_m:+.3f} m sideways, heading "
        f"{result.heading_deg:+.1f} deg){', FELL' if walked.fell else ', no fall'}; bag {target}")
    return result


def _course_results(out: Path, bag_path: Path, course: list, log) -> tuple[list, str]:
    """What each leg of the course walked (from the bag's odometry), logged, and the path figure."""
    from nao_cpg import bag
    from nao_cpg.geometry import yaw_of_quaternion

    o = bag.odometry(bag_path)
    pose = np.c_[o.xyz[:, :2], [yaw_of_quaternion(*q) for q in o.quaternion]]
    results = leg_results(o.t, pose, course)
    for k, r in enumerate(results, 1):
        log(f"[walk] leg {k}: asked vx {r['vx']:g} m/s, wz {r['wz']:+g} rad/s for {r['seconds']:g} s: "
            f"{r['speed_m_s']:.3f} m/s, turned {r['turned_deg']:+.1f} deg ({r['turn_rate']:+.3f} rad/s)")
    figure = path_figure(o.t, pose, course, out / "figures" / "walk_course_path.png",
                         "The steered CPG walker: torso path (odometry)")
    log(f"[walk] figure {figure}")
    return results, str(figure)
