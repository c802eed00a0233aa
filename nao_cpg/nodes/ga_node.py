"""ga_node: tunes the CPG with the GA (thesis 4.3, 5.2) by running walking episodes on worker
namespaces over ROS services (nao_cpg.nodes.episode), the GA itself in nao_cpg.ga.

A batch job: it runs the GA when started, writes ``output_dir`` as it goes (individuals.csv,
checkpoint.json, best.yaml, fitness.png) and exits 0 when the run is complete, 1 if it cannot go on
(no worker left), 2 on a bad parameter. Started again on the same ``output_dir`` it resumes.
"""
from __future__ import annotations

import signal
import sys
import threading

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from nao_cpg import ga
from nao_cpg.model import LEG_JOINTS
from nao_cpg.nodes.common import ParameterError, declare
from nao_cpg.nodes.episode import RosWorker, WorkerPool


class GaNode(Node):
    def __init__(self):
        super().__init__("ga_node")
        d = lambda *a: declare(self, *a)  # noqa: E731
        experiment = d("experiment", 1, "thesis experiment 1 (epsilon, eta) or 2 (+ gamma, mu); 0: genes/gene_ranges")
        genes = d("genes", [""], "gene names (CpgParameters fields), with experiment 0")
        ranges = d("gene_ranges", [0.0], "low, high per gene, flattened, with experiment 0")
        values = {k: d(k, default, text) for k, default, text in (
            ("population", 30, "individuals per generation"), ("generations", 20, "generations"),
            ("crossover", 0.9, "single-point crossover probability"), ("mutation", 0.2, "mutation probability per gene"),
            ("elitism", 0.1, "fraction kept unchanged"), ("seed", 0, "seeds the GA"),
            ("objective", "thesis", f"one of {', '.join(ga.OBJECTIVES)}"),
            ("mutation_kind", "redraw", "redraw (pygad with a gene space) or nudge"))}
        self.episode_s = d("episode_s", 20.0, "sim seconds per episode (fewer if it falls)")
        self.workers = d("workers", ["w0"], "worker namespaces, each holding a sim_node and a cpg_node")
        self.output_dir = d("output_dir", "ga", "where the log, checkpoint, best params and plot go")
        joints = d("joints", list(LEG_JOINTS), "the joints the CPG drives (thesis: the 10 leg joints)")
        max_learning_s = d("max_learning_s", 150.0, "each episode's learning budget (s of teaching signal)")
        self.retries = d("retries", 2, "workers an episode is tried on before the run gives up")
        timeouts = [d(k, v, t) for k, v, t in (("call_timeout_s", 30.0, "wall s for a service answer"),
                                               ("learn_timeout_s", 300.0, "wall s for cpg_node/learn"),
                                               ("stall_s", 30.0, "wall s without odom before a worker is dead"))]
        if experiment in ga.EXPERIMENTS:
            base = ga.EXPERIMENTS[experiment]
            genes, pairs = list(base.genes), list(base.gene_ranges)
        elif experiment == 0:
            if len(ranges) != 2 * len(genes):
                raise ParameterError(f"gene_ranges must hold 2 values per gene ({len(genes)} genes), got {len(ranges)}")
            pairs = [(ranges[2 * k], ranges[2 * k + 1]) for k in range(len(genes))]
        else:
            raise ParameterError(f"experiment must be 0, 1 or 2, got {experiment}")
        if self.episode_s <= 0:
            raise ParameterError(f"episode_s must be > 0, got {self.episode_s}")
        if not self.workers or not all(self.workers):
            raise ParameterError(f"workers must name at least one namespace, got {self.workers}")
        try:
            self.settings = ga.GaSettings(genes=tuple(genes), gene_ranges=tuple(pairs), **values)
        except ValueError as exc:
            raise ParameterError(str(exc)) from None
        self.fixed = {"joints": list(joints), "max_learning_s": float(max_learning_s)}
        cop_margin = self.settings.objective == "cop_margin"
        self.episode_workers = [RosWorker(w, *timeouts, cop_margin=cop_margin) for w in self.workers]
        self.pool = WorkerPool(list(self.episode_workers), self.episode_s, self.fixed,
                               self.retries, log=self.get_logger().warning)

    def run(self) -> ga.GaResult:
        log = self.get_logger()
        log.info(f"GA over {self.settings.genes} on workers {self.workers}, {self.settings.population} x "
                 f"{self.settings.generations}, episodes of {self.episode_s} s, output {self.output_dir}")
        result = ga.run_ga(self.settings, self.pool.evaluate, self.output_dir, log=log.info, fixed=self.fixed,
                            conditions={"episode_s": self.episode_s})
        best = ", ".join(f"{k} {v:.4g}" for k, v in result.best_genes.items())
        log.info(f"best: {best}: cost {result.best_cost:.4g} (distance {result.best_result.distance_m:.3f} m) "
                 f"after {result.evaluations} episodes; dropped workers: {self.pool.dropped or 'none'}")
        return result


def _interrupt(signum, frame):
    raise KeyboardInterrupt(f"signal {signum}")


def main(args=None) -> int:
    # our own handlers: rclpy's would shut the context down under the worker threads' feet, leaving
    # them waiting for answers that never come; a KeyboardInterrupt in the main thread ends the run
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _interrupt)
    node = None
    try:
        try:
            node = GaNode()
        except (ParameterError, ValueError) as exc:
            print(f"[FATAL] bad parameter: {exc}", file=sys.stderr, flush=True)
            return 2
        # ga_node's own parameter services; each worker thread spins its RosWorker's node itself
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        spinner = threading.Thread(target=executor.spin, daemon=True)
        spinner.start()
        try:
            node.run()
        except RuntimeError as exc:
            node.get_logger().error(f"the GA stopped: {exc} (the output folder resumes it)")
            return 1
        finally:
            executor.shutdown(timeout_sec=2.0)
            spinner.join(timeout=2.0)
        return 0
    except KeyboardInterrupt:
        print("[ga_node] interrupted: the output folder resumes the run", file=sys.stderr, flush=True)
        node = None  # worker threads may still be spinning their nodes: leave them to the process exit
        return 130
    finally:
        if node is not None:
            for worker in node.episode_workers:
                worker.close()
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


if __name__ == "__main__":
    raise SystemExit(main())
