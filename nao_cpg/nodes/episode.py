"""Walking episodes over ROS: one episode driver (``EpisodeDriver``) for ga_node's workers
(``RosWorker``, the shell around nao_cpg.ga) and the ``walk`` stage.

An episode runs on a namespace ``W`` holding a ``sim_node`` (lockstep) and a ``cpg_node``, with the
physics paused so that nothing moves between the calls (repeatable, so the GA's caching is honest):

    W/pause_physics, W/reset_simulation            the robot back in StandInit at the origin
    W/cpg_node/set_parameters                      the genes (+ joints, learning budget)
    W/cpg_node/learn                               from its teach_bag with those parameters
    W/cpg_node/start, W/unpause_physics            the CPG begins at the first state after the reset
    W/sim_node/set_parameters pause_at_s           at the first odom t0: t0 + episode_s
    ... until episode_s of sim time (W/odom stamps) or W/fallen (the sim pauses itself at that tick
    or at the fall: W/sim_node's pause_at_s, pause_on_fall)
    W/pause_physics (its answer: the last tick), W/cpg_node/stop; the result from W/odom at the
    episode's last tick (and the min of W/support_margin up to it)

Nothing but these service calls and topics passes between the GA and a worker, so workers may run
on other hosts of the same DDS domain. A worker that does not answer a call or stops publishing
odom raises ``WorkerError``; ``WorkerPool`` then retries the episode on another worker and drops
the dead one.
"""
from __future__ import annotations

import math
import queue
import threading
import time
from dataclasses import dataclass
from typing import Callable

import rclpy
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.srv import SetParameters
from std_msgs.msg import Bool, Float32
from std_srvs.srv import Trigger

from nao_cpg import cdr
from nao_cpg.client import ClientError, GraphClient
from nao_cpg.ga import EpisodeResult
from nao_cpg.ga.conditions import PUSH_S, Condition, run_conditions
from nao_cpg.geometry import displacement, yaw_of_quaternion
from nao_cpg.nodes.common import LATCHED
from nao_cpg.nodes.messages import parameter, paused_after, reset_at, stamp

#: one odom message as ``cdr.read_odometry`` reads it: (stamp s, (x, y, z, qx, qy, qz, qw))
Tick = tuple[float, tuple]


class WorkerError(RuntimeError):
    """The worker (the graph an episode runs on) did not answer or stopped publishing: the episode
    did not happen."""


def tick_pose(tick: Tick) -> tuple[float, float, float]:
    """(x, y, yaw) of the torso at ``tick``."""
    _, (x, y, _, *q) = tick
    return x, y, yaw_of_quaternion(*q)


@dataclass
class Episode:
    """What the sim sent of one episode: ``odometry``, a ``Tick`` per tick from the first after the
    unpause to the episode's last; ``margins``, support_margin of the same ticks (empty without
    cop_margin); ``fell``: it ended at a fall."""
    odometry: list
    margins: list
    fell: bool

    @property
    def t_start(self) -> float:
        return self.odometry[0][0]

    @property
    def t_end(self) -> float:
        return self.odometry[-1][0]

    @property
    def start(self) -> tuple[float, float, float]:
        return tick_pose(self.odometry[0])

    @property
    def end(self) -> tuple[float, float, float]:
        return tick_pose(self.odometry[-1])

    @property
    def duration_s(self) -> float:
        """From the first tick to the last, to the nanosecond of the stamps: the difference of two
        absolute times carries their rounding (a sim 600 s on: 9 s may come out 8.999999999999998),
        and cached results must not depend on when in the sim's life an episode ran."""
        return round(self.t_end - self.t_start, 9)


class EpisodeDriver:
    """The ticks of episodes on one namespace, through a GraphClient ``ros`` in it: odom (and
    support_margin) as the sim sends them once per tick, kept from an episode's start (tick k is
    element k), fallen latched (it comes on change); and the episode's end, decided from
    pause_physics' answer. Subscribed raw: at 100 ticks/s per worker, converting the messages to
    Python objects would cost the GA process more than the rest of its work.

    ``fail(why)`` makes the exception a failure raises (the graph did not do its part); ``alive()``
    says whether the graph still runs (a stage's node processes), checked while waiting."""

    def __init__(self, ros: GraphClient, stall_s: float = 30.0, cop_margin: bool = False,
                 fail: Callable[[str], Exception] = WorkerError, alive: Callable[[], bool] = lambda: True):
        """``cop_margin``: watch support_margin (EpisodeResult.cop_margin_m); without a subscriber
        the sim does not compute it, a tenth of its work per tick."""
        self.ros, self.stall_s, self.cop_margin, self.fail, self.alive = ros, stall_s, cop_margin, fail, alive
        self.ns = ros.node.get_namespace().rstrip("/")  # "" for the root namespace
        self.recording = False
        self.odometry: list[Tick] = []
        self.margins: list[float] = []
        self.fell = False
        self.last_wall = 0.0
        self.subscriptions = [
            ros.subscribe(Odometry, "odom", lambda d: self._on(self.odometry, cdr.read_odometry(d)), raw=True),
            ros.subscribe(Bool, "fallen", self._on_fallen, LATCHED)]
        if cop_margin:
            self.subscriptions.append(ros.subscribe(
                Float32, "support_margin", lambda d: self._on(self.margins, cdr.read_float32(d)), raw=True))

    def _on_fallen(self, msg: Bool) -> None:
        if self.recording and msg.data:
            self.fell = True

    def _on(self, into: list, value) -> None:
        self.last_wall = time.monotonic()
        if self.recording:
            into.append(value)

    def wait(self, condition: Callable[[], bool], timeout: float, what: str) -> None:
        """Spin until ``condition()``; ``fail`` with "``what`` within ``timeout`` s" if it does not
        come in time or the graph ends."""
        if not self.ros.spin_until(lambda: condition() or not self.alive(), timeout) or not self.alive():
            raise self.fail(f"{what} within {timeout:.0f} s")

    def wait_ready(self, timeout: float, joint_states_readers: int = 1) -> None:
        """Every topic watched here matched with its publisher, and the namespace's sim and cpg_node
        discovered by each other (``joint_states_readers``: cpg_node and any other reader of the
        sim's state, a recorder), so no tick of an episode is lost to discovery (a sim that does not
        yet see its controller steps without waiting: another distance for the same genes)."""
        node, ns = self.ros.node, self.ns

        def missing() -> list[str]:
            out = [sub.topic_name for sub in self.subscriptions if sub.get_publisher_count() == 0]
            # the sim runs in lockstep only once it sees cpg_node's commands
            if node.count_publishers(f"{ns}/joint_trajectory") == 0:
                out.append(f"{ns}/joint_trajectory (cpg_node)")
            if node.count_subscribers(f"{ns}/joint_states") < joint_states_readers:
                out.append(f"{ns}/joint_states (cpg_node)")
            return out

        if not self.ros.spin_until(lambda: not missing() or not self.alive(), timeout) or not self.alive():
            raise self.fail(f"no {missing()} within {timeout:.0f} s")
        self.ros.spin_for(1.0)  # the namespace's own processes see each other within moments of our seeing them

    def run(self, episode_s: float, start: Callable[[], None], pause: Callable[[], str],
            timeout: float | None = None, progress: Callable[[Tick, Tick], None] | None = None,
            poll: Callable[[list], None] | None = None) -> Episode:
        """One episode on a paused, reset sim: from ``start()`` (cpg_node/start, unpause_physics) to
        the first tick ``episode_s`` after the first, or the fall, where the sim paused itself; then
        ``pause()`` (pause_physics: its answer). ``timeout``: wall seconds it may take at most;
        ``progress(first, last)`` every 2 s of sim time; ``poll(odometry)`` after every spin (the
        ticks so far)."""
        self.odometry, self.margins, self.fell, self.recording = [], [], False, True
        try:
            start()
            timed = self._until_timed_or_fell(episode_s, timeout, progress, poll)
            end, fell = self._last_tick(timed, pause())
        finally:
            self.recording = False
        return Episode(self.odometry[:end + 1], self.margins[:end + 1], fell)

    def _until_timed_or_fell(self, episode_s: float, timeout: float | None,
                             progress: Callable[[Tick, Tick], None] | None,
                             poll: Callable[[list], None] | None = None) -> int | None:
        """Spin until the first tick ``episode_s`` after the first (its index) or the fall (None).
        A failure if the sim stops publishing for ``stall_s`` wall seconds, or after ``timeout``."""
        since = time.monotonic()
        timed, seen, reported = None, 0, None
        while timed is None and not self.fell:
            self.ros.spin_once(0.05)
            odometry = self.odometry
            for k in range(seen, len(odometry)):
                if odometry[k][0] - odometry[0][0] >= episode_s - 1e-6:  # stamps carry ~1e-9 s rounding
                    timed = k
                    break
            seen = len(odometry)
            if progress is not None and odometry:
                reported = odometry[0][0] if reported is None else reported
                if odometry[-1][0] - reported >= 2.0:
                    reported = odometry[-1][0]
                    progress(odometry[0], odometry[-1])
            if poll is not None and timed is None:
                poll(odometry)
            if not self.alive():
                raise self.fail("a node ended during the episode")
            if time.monotonic() - max(self.last_wall, since) > self.stall_s:
                raise self.fail(f"{self.ns}/sim_node published nothing for {self.stall_s:.0f} s")
            if timeout is not None and time.monotonic() - since > timeout:
                raise self.fail(f"no {episode_s:g} s of sim time walked within {timeout:.0f} s")
        return timed

    def _last_tick(self, timed: int | None, paused: str) -> tuple[int, bool]:
        """(index of the episode's last tick, fell): the timed tick or the one the physics stopped
        after (``paused``: pause_physics' answer, which also says whether the robot had fallen in
        it), whichever is earlier, once every topic up to it has arrived (the topics are not
        ordered with each other)."""
        t_paused, fell = paused_after(paused)
        t_end = t_paused if timed is None else min(t_paused, self.odometry[timed][0])

        def arrived() -> bool:
            n = len(self.odometry)
            return (n > 0 and self.odometry[-1][0] >= t_end - 1e-6
                    and (not self.cop_margin or len(self.margins) >= n))
        self.wait(arrived, self.stall_s, f"{self.ns}/odom of t={t_end:.3f} s did not arrive")
        end = next(k for k, (t, _) in enumerate(self.odometry) if t >= t_end - 1e-6)
        return end, fell and t_paused <= t_end + 1e-6


class RosWorker:
    """The episode API of one worker namespace ``W``, through a GraphClient of its own
    (``W/ga_episodes``, in the process's rclpy context) that only the thread running the episode
    spins: nothing crosses threads, and each wait set holds one worker's few entities (rclpy's
    per-callback cost grows with them)."""

    def __init__(self, namespace: str, call_timeout_s: float = 30.0, learn_timeout_s: float = 300.0,
                 stall_s: float = 30.0, cop_margin: bool = True):
        """``cop_margin``: watch support_margin (EpisodeResult.cop_margin_m)."""
        self.ns = "/" + namespace.strip("/")
        self.call_timeout_s, self.learn_timeout_s = call_timeout_s, learn_timeout_s
        self.ros = GraphClient("ga_episodes", namespace=self.ns, context=rclpy.get_default_context())
        self.driver = EpisodeDriver(self.ros, stall_s, cop_margin)
        self.pub_push = self.ros.publisher(WrenchStamped, "push")
        self._matched = self._push_ready = False
        self._terrain: dict | None = None  # the terrain parameters last set on the sim (None: as it started)

    def close(self) -> None:
        self.ros.close()

    def _call(self, srv_type, service: str, request, timeout: float):
        try:
            return self.ros.call(srv_type, service, request, timeout=timeout)
        except ClientError as exc:
            raise WorkerError(f"{self.ns}: {exc}") from None

    def trigger(self, service: str, timeout: float | None = None, must_succeed: bool = True) -> Trigger.Response:
        response = self._call(Trigger, service, Trigger.Request(), timeout or self.call_timeout_s)
        if must_succeed and not response.success:
            raise WorkerError(f"{self.ns}/{service} failed: {response.message}")
        return response

    def configure(self, values: dict, node: str = "cpg_node") -> None:
        request = SetParameters.Request(parameters=[parameter(k, v) for k, v in values.items()])
        response = self._call(SetParameters, f"{node}/set_parameters", request, self.call_timeout_s)
        bad = [f"{k}: {r.reason}" for k, r in zip(values, response.results) if not r.successful]
        if bad:
            raise ValueError(f"{self.ns}/{node} refused parameters: {'; '.join(bad)}")

    def episode(self, genes: dict, episode_s: float, fixed: dict | None = None,
                robust: tuple[str, ...] = ()) -> EpisodeResult:
        """Run one episode with the CPG parameters ``genes`` (and ``fixed`` other cpg_node parameters);
        with ``robust`` conditions, one under each, folded (nao_cpg.ga.conditions)."""
        if robust:
            return run_conditions(robust, lambda c: self._episode(genes, episode_s, fixed, c))
        return self._episode(genes, episode_s, fixed, None)

    def _set_terrain(self, condition: Condition) -> None:
        """The condition's terrain parameters on the sim (the others at their defaults), built at the
        next reset; set only when they change, since a new terrain builds the world afresh."""
        from nao_cpg.sim.terrain import PARAMETERS, Terrain
        wanted = {**{name: getattr(Terrain(), field) for name, field in PARAMETERS.items()}, **condition.terrain}
        if wanted != self._terrain:
            self.configure(wanted, "sim_node")
            self._terrain = wanted

    def _push(self, t: float, condition: Condition) -> None:
        """The condition's push, stamped ``t`` (ROS time), in the robot's heading frame."""
        if not self._push_ready:  # the first: the sim hears push and pushes as long as the conditions do
            if not self.ros.wait_for_subscriber(self.pub_push, self.call_timeout_s):
                raise WorkerError(f"{self.ns}/sim_node does not subscribe push within {self.call_timeout_s:.0f} s")
            self.configure({"push_s": PUSH_S}, "sim_node")
            self._push_ready = True
        msg = WrenchStamped()
        msg.header.stamp, msg.header.frame_id = stamp(t), "base_footprint"
        msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z = condition.push_force()
        self.pub_push.publish(msg)

    def _episode(self, genes: dict, episode_s: float, fixed: dict | None, condition: Condition | None) -> EpisodeResult:
        wall0 = time.monotonic()
        if not self._matched:  # before the first episode: the sim pauses itself at a fall from now on
            self.driver.wait_ready(self.call_timeout_s)
            self.configure({"pause_on_fall": True}, "sim_node")
            self._matched = True
        self.trigger("pause_physics")
        self.trigger("cpg_node/stop")
        if condition is not None:
            self._set_terrain(condition)
        reset_t = reset_at(self.trigger("reset_simulation").message)
        self.configure({**(fixed or {}), **{k: float(v) for k, v in genes.items()}})
        learned = self.trigger("cpg_node/learn", self.learn_timeout_s, must_succeed=False)
        if not learned.success:
            # a diverging or unlearnable setting: no walk; NaN distance costs +inf in every objective
            return EpisodeResult(float("nan"), worker=self.ns, wall_s=time.monotonic() - wall0,
                                 extra={"failed": learned.message[:300]})

        def start() -> None:
            self.trigger("cpg_node/start")
            if condition is not None and condition.push_ns:
                self._push(reset_t + condition.push_at_s, condition)  # stamped ahead: lands on its tick
            self.trigger("unpause_physics")
        ends: list[float] = []

        def pause_at_the_end(odometry: list) -> None:
            # the sim pauses itself at the episode's last tick: it runs no tick past it while this
            # process reads its way there, and pause_physics then only reads where it stopped
            if odometry and not ends:
                ends.append(odometry[0][0] + episode_s)
                self.configure({"pause_at_s": ends[0]}, "sim_node")
        walked = self.driver.run(episode_s, start, lambda: self.trigger("pause_physics").message,
                                 poll=pause_at_the_end)
        self.trigger("cpg_node/stop")
        moved = displacement(walked.start, walked.end)
        finite = [m for m in walked.margins if math.isfinite(m)]  # none without cop_margin
        return EpisodeResult(
            distance_m=moved.distance_m, forward_m=moved.forward_m, lateral_m=moved.lateral_m,
            heading_change_rad=moved.heading_change_rad, fell=walked.fell, duration_s=walked.duration_s,
            cop_margin_m=min(finite) if finite else None, worker=self.ns, wall_s=time.monotonic() - wall0)


class WorkerPool:
    """Runs a batch of episodes on all live workers at once; an episode whose worker fails is retried
    on another (at most ``retries`` times), the failed worker is dropped and reported."""

    def __init__(self, workers: list[RosWorker], episode_s: float, fixed: dict, retries: int = 2, log=print,
                 robust: tuple[str, ...] = ()):
        """``robust``: the conditions each episode is walked under (a robust objective's; nao_cpg.ga.conditions)."""
        self.workers, self.episode_s, self.fixed, self.retries, self.log = list(workers), episode_s, fixed, retries, log
        self.robust = tuple(robust)
        self.dropped: list[str] = []

    def evaluate(self, batch: list[dict], episode_s: float | None = None,
                 robust: tuple[str, ...] | None = None) -> list[EpisodeResult]:
        """One episode of each genes in ``batch`` (of ``episode_s``, under the conditions ``robust``;
        default: the pool's), in order."""
        episode_s = self.episode_s if episode_s is None else episode_s
        robust = self.robust if robust is None else tuple(robust)
        todo: queue.Queue = queue.Queue()
        for k, genes in enumerate(batch):
            todo.put((k, genes, 0))
        results: list[EpisodeResult | None] = [None] * len(batch)
        failure: list[str] = []
        lock = threading.Lock()

        def work(worker: RosWorker) -> None:
            while not failure:
                try:
                    k, genes, tries = todo.get_nowait()
                except queue.Empty:
                    return
                try:
                    results[k] = worker.episode(genes, episode_s, self.fixed, robust)
                except WorkerError as exc:
                    with lock:
                        self.workers.remove(worker)
                        self.dropped.append(worker.ns)
                        self.log(f"worker {worker.ns} dropped: {exc}")
                        if tries + 1 > self.retries:
                            failure.append(f"episode {genes} failed on {tries + 1} workers (last: {exc})")
                        elif not self.workers:
                            failure.append(f"no worker left (last: {exc})")
                        else:
                            todo.put((k, genes, tries + 1))
                    return
                except Exception as exc:  # a bug, not a dead worker: stop the run (it resumes from the output)
                    failure.append(f"episode {genes} on {worker.ns}: {type(exc).__name__}: {exc}")
                    return

        while any(r is None for r in results) and not failure:
            if not self.workers:
                failure.append("no worker left")
                break
            threads = [threading.Thread(target=work, args=(w,), daemon=True) for w in list(self.workers)]
            for t in threads:
                t.start()
            for t in threads:
                t.join()
        if failure:
            raise RuntimeError(failure[0])
        return results
