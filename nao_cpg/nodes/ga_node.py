"""ga_node: tunes the CPG with the GA (thesis 4.3, 5.2) by running walking episodes on worker
namespaces over ROS services (nao_cpg.nodes.episode), the GA itself in nao_cpg.ga.

A batch job: it runs the GA when started, writes ``output_dir`` as it goes (individuals.csv,
checkpoint.json, best.yaml, fitness.png) and exits 0 when the run is complete, 1 if it cannot go on
(no worker left), 2 on a bad parameter, 3 if ``output_dir`` holds a checkpoint it cannot resume
(damaged, or of other settings). Started again on the same ``output_dir`` it resumes (and, with more
``generations``, extends a finished run). Its progress goes out on ``~/progress``
(diagnostic_msgs/DiagnosticStatus, transient local, the last 10: `ros2 topic echo /ga_node/progress`) after each
generation and at the end.
"""
from __future__ import annotations

import sys
import threading

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from nao_cpg import ga
from nao_cpg.nodes.common import ParameterError, declare, run_node
from nao_cpg.nodes.episode import RosWorker, WorkerPool


PROGRESS_QOS = QoSProfile(depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)


class GaNode(Node):
    def __init__(self):
        super().__init__("ga_node")
        d = lambda *a: declare(self, *a)  # noqa: E731
        values = {name: d(name, default, text) for name, default, text in ga.PARAMETERS}
        self.workers = d("workers", ["w0"], "worker namespaces, each holding a sim_node and a cpg_node")
        self.output_dir = d("output_dir", "ga", "where the log, checkpoint, best params and plot go")
        self.retries = d("retries", 2, "workers an episode is tried on before the run gives up")
        timeouts = [d(k, v, t) for k, v, t in (("call_timeout_s", 30.0, "wall s for a service answer"),
                                               ("learn_timeout_s", 300.0, "wall s for cpg_node/learn"),
                                               ("stall_s", 30.0, "wall s without odom before a worker is dead"))]
        if not self.workers or not all(self.workers):
            raise ParameterError(f"workers must name at least one namespace, got {self.workers}")
        try:
            self.ga_run = ga.ga_run(values)  # the check nao-cpg ga runs before it starts the workers
        except ValueError as exc:
            raise ParameterError(str(exc)) from None
        self.settings, self.episode_s, self.fixed = self.ga_run.settings, self.ga_run.episode_s, self.ga_run.fixed
        cop_margin = self.settings.objective == "cop_margin"
        self.episode_workers = [RosWorker(w, *timeouts, cop_margin=cop_margin) for w in self.workers]
        self.pool = WorkerPool(list(self.episode_workers), self.episode_s, self.fixed,
                               self.retries, log=self.get_logger().warning, robust=self.ga_run.robust)
        # latched, and kept 10 deep: a reader that falls behind (or comes late) still gets each generation
        self.pub_progress = self.create_publisher(DiagnosticStatus, "~/progress", PROGRESS_QOS)

    def report(self, p: ga.Progress) -> None:
        """One generation done: ~/progress says where the run is."""
        values = {"generation": p.generation, "generations": p.generations, "best_cost": p.best_cost,
                  "mean_cost": p.mean_cost, "episodes": p.evaluations, "eta_s": round(p.eta_s, 1),
                  "dropped_workers": ",".join(self.pool.dropped), **p.best_genes}
        done = p.generation >= p.generations
        self.pub_progress.publish(DiagnosticStatus(
            level=DiagnosticStatus.OK, name=self.get_fully_qualified_name(), hardware_id="nao_cpg GA",
            message=f"{'done' if done else 'running'}: generation {p.generation}/{p.generations}, "
                    f"best cost {p.best_cost:.4g}",
            values=[KeyValue(key=k, value=str(v)) for k, v in values.items()]))

    def run(self) -> ga.GaResult:
        log = self.get_logger()
        log.info(f"GA over {self.settings.genes} on workers {self.workers}, {self.settings.population} x "
                 f"{self.settings.generations}, episodes of {self.episode_s} s, output {self.output_dir}")
        result = ga.run_ga(self.settings, self.pool.evaluate, self.output_dir, log=log.info, fixed=self.fixed,
                           conditions=self.ga_run.conditions, progress=self.report,
                           validation=self.ga_run.validation(self.pool.evaluate))  # (batch, episode_s, robust)
        last = result.history[-1] if result.history else None
        self.report(ga.Progress(self.settings.generations, self.settings.generations, result.best_cost,
                                last.mean_cost if last else result.best_cost, result.evaluations, 0.0,
                                dict(result.best_genes)))
        # its readers (``ros2 topic echo``) hold the last word before the node ends
        self.pub_progress.wait_for_all_acked(Duration(seconds=2.0))
        best = ", ".join(f"{k} {v:.4g}" for k, v in result.best_genes.items())
        v = result.validated.result if result.validated is not None else None
        walked = f"; {v.duration_s:g} s walked {v.distance_m:.3f} m, fell {v.fell}" if v is not None else ""
        log.info(f"best: {best}: cost {result.best_cost:.4g} (distance {result.best_result.distance_m:.3f} m{walked}) "
                 f"after {result.evaluations} episodes; dropped workers: {self.pool.dropped or 'none'}")
        return result


def spin_ga(node: GaNode) -> int:
    """Run the GA, ga_node's own parameter services answered from a thread of their own (each
    worker thread spins its RosWorker's node itself): 0 complete, 1 it cannot go on, 3 a checkpoint
    it cannot resume. Interrupted, the workers are left to the process exit: their threads may still
    be spinning their nodes."""
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        node.run()
        code = 0
    except ga.CheckpointError as exc:
        print(f"[FATAL] cannot resume: {exc}", file=sys.stderr, flush=True)
        code = 3
    except RuntimeError as exc:
        node.get_logger().error(f"the GA stopped: {exc} (the output folder resumes it)")
        code = 1
    except KeyboardInterrupt:
        print("[ga_node] interrupted: the output folder resumes the run", file=sys.stderr, flush=True)
        raise
    finally:
        executor.shutdown(timeout_sec=2.0)
        spinner.join(timeout=2.0)
    for worker in node.episode_workers:
        worker.close()
    return code


def main(args=None) -> int:
    return run_node(GaNode, spin_ga, args, signals="interrupt")


if __name__ == "__main__":
    raise SystemExit(main())
