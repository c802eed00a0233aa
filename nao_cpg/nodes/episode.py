"""Walking episodes over ROS on worker namespaces, for ga_node (the shell around nao_cpg.ga).

A worker is a namespace ``W`` holding a ``sim_node`` (lockstep) and a ``cpg_node``. An episode on it,
with the physics paused so that nothing moves between the calls (repeatable, so the GA's caching is
honest):

    W/pause_physics, W/reset_simulation            the robot back in StandInit at the origin
    W/cpg_node/set_parameters                      the genes (+ joints, learning budget)
    W/cpg_node/learn                               from its teach_bag with those parameters
    W/cpg_node/start, W/unpause_physics            the CPG begins at the first state after the reset
    ... until episode_s of sim time (W/odom stamps) or W/fallen (the sim pauses itself at the fall:
    W/sim_node's pause_on_fall, set once)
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

import rclpy
from nav_msgs.msg import Odometry
from rcl_interfaces.srv import SetParameters
from std_msgs.msg import Bool, Float32
from std_srvs.srv import Trigger

from nao_cpg.ga import EpisodeResult
from nao_cpg import cdr
from nao_cpg.nodes.common import make_executor
from nao_cpg.nodes.common import LATCHED
from nao_cpg.nodes.messages import parameter, paused_after
from nao_cpg.geometry import yaw_of_quaternion
from nao_cpg.walk.runner import displacement


class WorkerError(RuntimeError):
    """The worker did not answer or stopped publishing: the episode did not happen."""


class RosWorker:
    """The episode API of one worker namespace ``W``, through a node of its own (``W/ga_episodes``,
    no parameter services) that only the thread running the episode spins: nothing crosses threads,
    and each wait set holds one worker's few entities (rclpy's per-callback cost grows with them)."""

    def __init__(self, namespace: str, call_timeout_s: float = 30.0, learn_timeout_s: float = 300.0,
                 stall_s: float = 30.0, cop_margin: bool = True):
        """``cop_margin``: watch support_margin (EpisodeResult.cop_margin_m); without a subscriber the
        sim does not compute it, a tenth of its work per tick."""
        self.ns = "/" + namespace.strip("/")
        self.call_timeout_s, self.learn_timeout_s, self.stall_s = call_timeout_s, learn_timeout_s, stall_s
        self.node = rclpy.create_node("ga_episodes", namespace=self.ns,
                                      start_parameter_services=False)
        self.executor = make_executor()
        self.executor.add_node(self.node)
        node = self.node
        self.clients = {s: node.create_client(Trigger, s)
                        for s in ("pause_physics", "unpause_physics", "reset_simulation", "cpg_node/learn",
                                  "cpg_node/start", "cpg_node/stop")}
        self.set_params = {n: node.create_client(SetParameters, f"{n}/set_parameters")
                           for n in ("cpg_node", "sim_node")}
        self._settled: set = set()
        # the sim publishes odom and support_margin once per tick: kept as lists since the unpause
        # (one thread takes them in order), tick k of each is element k; fallen comes on change
        self.recording = False
        self.odoms: list = []
        self.margins: list = []
        self.fell = False
        self.last_wall = 0.0
        # raw: at 100 ticks/s per worker, converting the messages to Python objects would cost the GA
        # process more than the rest of its work
        self.subscriptions = [
            node.create_subscription(Odometry, "odom", lambda d: self._on(self.odoms, cdr.read_odometry(d)),
                                     1000, raw=True),
            node.create_subscription(Bool, "fallen", self._on_fallen, LATCHED)]
        if cop_margin:
            self.subscriptions.append(node.create_subscription(
                Float32, "support_margin", lambda d: self._on(self.margins, cdr.read_float32(d)), 1000, raw=True))
        self.cop_margin = cop_margin
        self._matched = False

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()

    def _on_fallen(self, msg: Bool) -> None:
        if self.recording and msg.data:
            self.fell = True

    def _on(self, into: list, value) -> None:
        self.last_wall = time.monotonic()
        if self.recording:
            into.append(value)

    def _spin_until(self, condition, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while not condition():
            left = deadline - time.monotonic()
            if left <= 0:
                return False
            self.executor.spin_once(timeout_sec=min(left, 0.05))
        return True

    # ------------------------------------------------------------------ services
    def _call(self, client, request, timeout: float):
        if client not in self._settled:
            if not self._spin_until(client.service_is_ready, timeout):
                raise WorkerError(f"{client.srv_name} not available within {timeout:.0f} s")
            self._spin_until(lambda: False, 0.3)  # Fast DDS drops answers to a client whose response reader is not matched yet
            self._settled.add(client)
        future = client.call_async(request)
        deadline, gone = time.monotonic() + timeout, 0
        while not self._spin_until(future.done, 1.0):
            gone = 0 if client.service_is_ready() else gone + 1
            if gone >= 3 or time.monotonic() > deadline:  # the server left the graph: the worker died
                client.remove_pending_request(future)
                why = "its server left the graph" if gone >= 3 else f"no answer within {timeout:.0f} s"
                raise WorkerError(f"{client.srv_name}: {why}")
        return future.result()

    def trigger(self, service: str, timeout: float | None = None, must_succeed: bool = True) -> Trigger.Response:
        response = self._call(self.clients[service], Trigger.Request(), timeout or self.call_timeout_s)
        if must_succeed and not response.success:
            raise WorkerError(f"{self.ns}/{service} failed: {response.message}")
        return response

    def configure(self, values: dict, node: str = "cpg_node") -> None:
        request = SetParameters.Request(parameters=[parameter(k, v) for k, v in values.items()])
        response = self._call(self.set_params[node], request, self.call_timeout_s)
        bad = [f"{k}: {r.reason}" for k, r in zip(values, response.results) if not r.successful]
        if bad:
            raise ValueError(f"{self.ns}/{node} refused parameters: {'; '.join(bad)}")

    # ------------------------------------------------------------------ one episode
    def episode(self, genes: dict, episode_s: float, fixed: dict | None = None) -> EpisodeResult:
        """Run one episode with the CPG parameters ``genes`` (and ``fixed`` other cpg_node parameters)."""
        wall0 = time.monotonic()
        self._match_topics()
        self.trigger("pause_physics")
        self.trigger("cpg_node/stop")
        self.trigger("reset_simulation")
        self.configure({**(fixed or {}), **{k: float(v) for k, v in genes.items()}})
        learned = self.trigger("cpg_node/learn", self.learn_timeout_s, must_succeed=False)
        if not learned.success:
            # a diverging or unlearnable setting: no walk; NaN distance costs +inf in every objective
            return EpisodeResult(float("nan"), worker=self.ns, wall_s=time.monotonic() - wall0,
                                 extra={"failed": learned.message[:300]})
        self.odoms, self.margins, self.fell, self.recording = [], [], False, True
        self.trigger("cpg_node/start")
        self.trigger("unpause_physics")
        end, fell = self._wait(episode_s)
        self.trigger("cpg_node/stop")
        self.recording = False
        odoms, margins = self.odoms[:end + 1], self.margins[:end + 1]
        (t0, (x0, y0, _, *q0)), (t1, (x1, y1, _, *q1)) = odoms[0], odoms[-1]
        moved = displacement((x0, y0, yaw_of_quaternion(*q0)), (x1, y1, yaw_of_quaternion(*q1)))
        finite = [m for m in margins if math.isfinite(m)]  # none without cop_margin
        return EpisodeResult(
            distance_m=moved.distance_m, forward_m=moved.forward_m, lateral_m=moved.lateral_m,
            heading_change_rad=moved.heading_change_rad, fell=fell, duration_s=t1 - t0,
            cop_margin_m=min(finite) if finite else None, worker=self.ns, wall_s=time.monotonic() - wall0)

    def _match_topics(self) -> None:
        """Before the first episode: every topic matched with its publisher, and the worker's sim and
        cpg_node discovered by each other, so no tick of the episode is lost to discovery (a sim that
        does not yet see its controller steps without waiting: another distance for the same genes)."""
        if self._matched:
            return
        deadline = time.monotonic() + self.call_timeout_s
        node, ns = self.node, self.ns

        def missing() -> list[str]:
            out = [sub.topic_name for sub in self.subscriptions if sub.get_publisher_count() == 0]
            # the worker's own pair: the sim runs in lockstep only once it sees cpg_node's commands
            if node.count_publishers(f"{ns}/joint_trajectory") == 0:
                out.append(f"{ns}/joint_trajectory (cpg_node)")
            if node.count_subscribers(f"{ns}/joint_states") == 0:
                out.append(f"{ns}/joint_states (cpg_node)")
            return out

        while missing():
            if time.monotonic() > deadline:
                raise WorkerError(f"no {missing()} within {self.call_timeout_s:.0f} s")
            self._spin_until(lambda: False, 0.05)
        self._spin_until(lambda: False, 1.0)  # the worker's own processes see each other within moments of our seeing them
        self.configure({"pause_on_fall": True}, "sim_node")
        self._matched = True

    def _wait(self, episode_s: float) -> tuple[int, bool]:
        """(index of the episode's last tick, fell): the first tick whose odom is ``episode_s`` after
        the first, or the fall, where the sim paused itself. Both are decided from pause_physics'
        answer (the tick the physics stopped after, and whether the robot had fallen in it) once
        every topic up to that tick has arrived (the topics are not ordered with each other).
        WorkerError if the sim stops publishing for ``stall_s`` wall seconds."""
        since = time.monotonic()
        timed, seen = None, 0
        while timed is None and not self.fell:
            self.executor.spin_once(timeout_sec=0.05)
            odoms = self.odoms
            for k in range(seen, len(odoms)):
                if odoms[k][0] - odoms[0][0] >= episode_s - 1e-6:  # stamps carry ~1e-9 s rounding
                    timed = k
                    break
            seen = len(odoms)
            if time.monotonic() - max(self.last_wall, since) > self.stall_s:
                raise WorkerError(f"{self.ns}: the sim published nothing for {self.stall_s:.0f} s")
        t_paused, fell = paused_after(self.trigger("pause_physics").message)
        t_end = t_paused if timed is None else min(t_paused, self.odoms[timed][0])

        def arrived() -> bool:
            n = len(self.odoms)
            return (n > 0 and self.odoms[-1][0] >= t_end - 1e-6
                    and (not self.cop_margin or len(self.margins) >= n))
        if not self._spin_until(arrived, self.stall_s):
            raise WorkerError(f"{self.ns}: the odometry of t={t_end:.3f} s did not arrive within {self.stall_s:.0f} s")
        end = next(k for k, (t, _) in enumerate(self.odoms) if t >= t_end - 1e-6)
        return end, fell and t_paused <= t_end + 1e-6


class WorkerPool:
    """Runs a batch of episodes on all live workers at once; an episode whose worker fails is retried
    on another (at most ``retries`` times), the failed worker is dropped and reported."""

    def __init__(self, workers: list[RosWorker], episode_s: float, fixed: dict, retries: int = 2, log=print):
        self.workers, self.episode_s, self.fixed, self.retries, self.log = list(workers), episode_s, fixed, retries, log
        self.dropped: list[str] = []

    def evaluate(self, batch: list[dict]) -> list[EpisodeResult]:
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
                    results[k] = worker.episode(genes, self.episode_s, self.fixed)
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
