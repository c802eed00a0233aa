"""Stage ``ga``: the thesis' GA experiments (5.2) as a graph of processes.

Starts ``workers`` worker namespaces ``w0``, ``w1``, … (each a lockstep ``sim_node`` and a
``cpg_node`` learning from the recorded bag) and one ``ga_node`` that runs the GA over them, on a
domain of their own; waits for ga_node to finish and ends everything. Writes ``<output>/ga/``
(individuals.csv, checkpoint.json, best.yaml, fitness.png, the node logs under graph/). Started
again on the same output it resumes the run.
"""
from __future__ import annotations

import os
import time
from pathlib import Path

from nao_cpg.graph import NodeGraph
from nao_cpg.stages import StageError

#: What a worker's sim_node runs with: lockstep (repeatable episodes), as fast as it can.
WORKER_SIM = {"lockstep": True, "real_time_factor": 0.0, "lockstep_timeout_s": 5.0}


def start_workers(graph: NodeGraph, n: int, teach_bag: str, model_dir: Path) -> list[str]:
    """``n`` worker namespaces on ``graph``: their names."""
    names = []
    for k in range(n):
        ns = f"w{k}"
        graph.start("sim_node", params=WORKER_SIM, namespace="/" + ns, log=f"{ns}_sim_node")
        # use_sim_time off: cpg_node stamps each command with the state it answers and never reads its
        # clock, and a namespaced sim publishes <ns>/clock, one more message per tick to deliver
        graph.start("cpg_node", params={"use_sim_time": False, "teach_bag": teach_bag,
                                        "model_file": str(model_dir / f"{ns}_cpg.yaml")},
                    namespace="/" + ns, log=f"{ns}_cpg_node")
        names.append("/" + ns)
    return names


def run_ga_stage(output: str | Path, experiment: int = 1, workers: int | None = None, population: int = 30,
                 generations: int = 20, episode_s: float = 20.0, seed: int = 0, objective: str = "thesis",
                 max_learning_s: float = 150.0, teach_bag: str | None = None, domain_id: int | None = None,
                 log=print) -> Path:
    """Run the GA (see the module doc); returns the GA's output folder."""
    from nao_cpg.stages.learn import default_teach_bag

    out = Path(output)
    ga_dir = out / "ga"
    ga_dir.mkdir(parents=True, exist_ok=True)
    bag = str(teach_bag or default_teach_bag(out))
    n = workers or os.cpu_count() or 1
    with NodeGraph(domain_id=domain_id, workdir=ga_dir / "graph") as graph:
        log(f"[ga] experiment {experiment}: {population} x {generations}, episodes of {episode_s} s, "
            f"{n} worker(s) on ROS_DOMAIN_ID={graph.domain_id} (localhost only), learning from {bag}")
        names = start_workers(graph, n, bag, ga_dir / "graph")
        proc = graph.start("ga_node", params={
            "experiment": experiment, "workers": names, "population": population, "generations": generations,
            "episode_s": float(episode_s), "seed": seed, "objective": objective,
            "max_learning_s": float(max_learning_s), "output_dir": str(ga_dir)})
        shown = 0
        while proc.poll() is None:
            time.sleep(0.5)
            lines = graph.log("ga_node").splitlines()
            for line in lines[shown:]:
                if "generation" in line or "best" in line or "dropped" in line or "resum" in line:
                    log(f"[ga] {line.split('] ', 2)[-1]}")
            shown = len(lines)
        if proc.returncode != 0:
            raise StageError(f"ga_node ended with {proc.returncode}:\n{graph.log('ga_node')[-3000:]}")
    return ga_dir
