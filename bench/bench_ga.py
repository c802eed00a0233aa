"""The GA at the thesis' size: experiment 2 (epsilon, eta in [0.001, 1], gamma, mu in [0.001, 2]),
population 30 x 20 generations, learning in the loop, on parallel worker processes over ROS; and what
one episode costs over ROS against the same episode in one process. ``--experiment 3``: the walker's
inputs and reflex gain, the network learned once; ``--optimizer cmaes``: CMA-ES on the same episodes.

    python bench/bench_ga.py [--experiment 2] [--optimizer ga] [--workers 2] [--population 30]
                             [--generations 20] [--episode-s 20] [--max-learning-s 150] [--output /tmp/bench_ga]

Prints the run's wall time (the issue's target: <= 15 min with 2 workers; the thesis: 30 hours), the
learning budget, the best genes and distance, the best against the initial population's best
(target >= 1.5x) and against the untuned CPG (the defaults: one episode over ROS), and one episode's
wall time over ROS vs in-process. No asserts: measurements of this machine.
"""
from __future__ import annotations

import argparse
import csv
import functools
import math
import os
import shutil
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # the source tree's nao_cpg


def untuned_over_ros(experiment: int, episode_s: float, max_learning_s: float, workdir: Path):
    """One episode with the experiment's untuned genes (``ga.params.untuned_genes``) on one fresh
    worker, over ROS."""
    import rclpy

    from nao_cpg.ga import ga_run
    from nao_cpg.ga.params import untuned_genes
    from nao_cpg.graph import NodeGraph
    from nao_cpg.nodes.episode import RosWorker
    from nao_cpg.stages.ga import start_workers

    genes = untuned_genes(experiment)
    fixed = ga_run({"experiment": experiment, "max_learning_s": max_learning_s}).fixed
    with NodeGraph(workdir=workdir) as graph:
        (name,) = start_workers(graph, 1, "", workdir)
        for key in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "RMW_IMPLEMENTATION"):
            os.environ[key] = graph.env[key]
        rclpy.init()
        worker = RosWorker(name)
        try:
            worker.episode(genes, 1.0, fixed)  # discovery and first-call costs out of the measurement
            return genes, fixed, worker.episode(genes, episode_s, fixed)
        finally:
            worker.close()
            rclpy.shutdown()


_WORKER: dict = {}


def _init_worker(experiment: int, fixed: dict, episode_s: float, max_learning_s: float, robust: tuple) -> None:
    from nao_cpg import cpg, model
    from nao_cpg.cpg.teach import teaching_signal
    from nao_cpg.files import package_file
    from nao_cpg.sim import NaoSim
    signal = teaching_signal(package_file("data/reference_walk"), model.LEG_JOINTS)
    _WORKER.update(sim=NaoSim(), signal=signal, args=(experiment, fixed, episode_s, max_learning_s), robust=robust)
    if experiment == 3:
        _WORKER["net"], _ = cpg.learn(signal.t, signal.q, fundamental_hz=signal.fundamental_hz, joints=signal.joints,
                                      stop=cpg.StopRule(max_time_s=max_learning_s), source=signal.bag)


def _episode(genes: dict, episode_s: float | None = None, robust: tuple | None = None):
    from nao_cpg.ga.conditions import run_conditions
    from nao_cpg.ga.episode import run_episode, run_walker_episode
    experiment, fixed, run_episode_s, max_learning_s = _WORKER["args"]
    episode_s = run_episode_s if episode_s is None else episode_s
    robust = _WORKER["robust"] if robust is None else robust

    def under(condition):
        if experiment == 3:
            return run_walker_episode(_WORKER["sim"], _WORKER["net"], genes, episode_s, fixed, condition)
        return run_episode(_WORKER["sim"], _WORKER["signal"], genes, episode_s, max_learning_s, condition)
    return run_conditions(robust, under) if robust else under(None)


def in_process(experiment: int, genes: dict, fixed: dict, episode_s: float, max_learning_s: float):
    """The same episode in this process, set up as the in-process run's workers are (experiment 3: the
    network learned once)."""
    _init_worker(experiment, fixed, episode_s, max_learning_s, ())
    try:
        return _episode(genes)
    finally:
        _WORKER.pop("sim").close()
        _WORKER.clear()


def run_in_process(args, out: Path) -> Path:
    """The same run with the episodes in a pool of ``args.workers`` processes, no ROS (what the
    episodes cost without the graph: the run over ROS is that times the ROS / in-process ratio)."""
    from nao_cpg.ga import ga_run, run_ga
    from nao_cpg.stages import process_pool
    run = ga_run({"experiment": args.experiment, "population": args.population, "generations": args.generations,
                  "episode_s": args.episode_s, "max_learning_s": args.max_learning_s, "optimizer": args.optimizer,
                  "objective": args.objective, "validate_top": args.validate_top, "validate_s": args.validate_s,
                  "conditions": args.conditions or [""]})
    with process_pool(args.workers, _init_worker, (args.experiment, run.fixed, args.episode_s,
                                                   args.max_learning_s, run.robust)) as pool:
        def walk(batch: list[dict], episode_s: float | None = None, robust: tuple | None = None) -> list:
            return list(pool.map(functools.partial(_episode, episode_s=episode_s, robust=robust), batch))
        run_ga(run.settings, walk, out, fixed=run.fixed, conditions=run.conditions, validation=run.validation(walk))
    return out


def _interrupt(signum, frame):
    raise KeyboardInterrupt(f"signal {signum}")


def main() -> None:
    import signal
    signal.signal(signal.SIGTERM, _interrupt)  # ends the worker processes too (the GA resumes from --output)
    from nao_cpg.ga import EXPERIMENTS
    from nao_cpg.stages.ga import run_ga_stage

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--experiment", type=int, default=2, choices=(1, 2, 3))
    ap.add_argument("--optimizer", default="ga", choices=("ga", "cmaes"))
    ap.add_argument("--objective", default="thesis", help="e.g. robust_worst: each genes on flat, pushed, uphill")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--population", type=int, default=30)
    ap.add_argument("--generations", type=int, default=20)
    ap.add_argument("--episode-s", type=float, default=20.0)
    ap.add_argument("--max-learning-s", type=float, default=150.0)
    ap.add_argument("--conditions", nargs="+", default=None, help="the robust objectives' (nao_cpg.ga.conditions)")
    ap.add_argument("--validate-top", type=int, default=5, help="the best N walk --validate-s at the end")
    ap.add_argument("--validate-s", type=float, default=60.0)
    ap.add_argument("--output", default="/tmp/bench_ga")
    ap.add_argument("--skip-ga", action="store_true", help="only the episode costs")
    ap.add_argument("--in-process", action="store_true", help="the run's episodes in worker processes, no ROS")
    args = ap.parse_args()
    out = Path(args.output)

    genes, fixed, ros = untuned_over_ros(args.experiment, args.episode_s, args.max_learning_s, out / "untuned")
    local = in_process(args.experiment, genes, fixed, args.episode_s, args.max_learning_s)
    print(f"bench_ga: experiment {args.experiment}, untuned {genes}; learning budget "
          f"{args.max_learning_s:g} s of teaching signal, episode {args.episode_s:g} s")
    print(f"one episode over ROS: {ros.wall_s:.2f} s wall, {ros.distance_m:.3f} m, fell {ros.fell}; in-process: "
          f"{local.wall_s:.2f} s wall, {local.distance_m:.3f} m, fell {local.fell}; ROS / in-process = "
          f"{ros.wall_s / local.wall_s:.2f}")
    if args.skip_ga:
        return

    ga_out = out / "run"
    if ga_out.exists():
        shutil.rmtree(ga_out)
    wall = time.perf_counter()
    if args.in_process:
        ga_dir = run_in_process(args, ga_out)
    else:
        ga_dir = run_ga_stage(ga_out, experiment=args.experiment, workers=args.workers, population=args.population,
                              generations=args.generations, episode_s=args.episode_s, seed=0,
                              max_learning_s=args.max_learning_s, optimizer=args.optimizer, objective=args.objective,
                              validate_top=args.validate_top, validate_s=args.validate_s, conditions=args.conditions)
    wall = time.perf_counter() - wall
    with open(ga_dir / "individuals.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    names = EXPERIMENTS[args.experiment].genes
    dist = lambda r: float(r["distance_m"]) if math.isfinite(float(r["distance_m"])) else 0.0  # noqa: E731
    initial = max((r for r in rows if r["generation"] == "0"), key=dist)
    best = min(rows, key=lambda r: float(r["cost"]))
    episodes = sum(r["evaluated"] == "1" for r in rows)
    where = "in-process" if args.in_process else "ROS"
    print(f"{args.optimizer} experiment {args.experiment}: {args.population} x {args.generations} on {args.workers} "
          f"{where} workers: "
          f"{wall / 60:.1f} min wall ({episodes} episodes; target <= 15 min; the thesis: 30 h)")
    print("best genes: " + ", ".join(f"{n} {float(best[n]):.4g}" for n in names) +
          f"; distance {dist(best):.3f} m (fell {best['fell']}) in {args.episode_s:g} s")
    print(f"best / initial population's best ({dist(initial):.3f} m) = {dist(best) / max(dist(initial), 1e-9):.2f} "
          f"(target >= 1.5); best / untuned CPG ({ros.distance_m:.3f} m) = "
          f"{dist(best) / max(ros.distance_m, 1e-9):.2f}")
    validation = ga_dir / "validation.csv"
    if validation.exists():
        with open(validation, newline="") as f:
            for row in csv.DictReader(f):
                print(f"validation {row['rank']}: " + ", ".join(f"{n} {float(row[n]):.4g}" for n in names) +
                      f"; {float(row['episode_s']):g} s: {float(row['distance_m']):.3f} m, {row['speed_m_s']} m/s, "
                      f"fell {row['fell']}")
        print("best.yaml (the farthest validation walk without a fall): "
              + next(line for line in (ga_dir / "best.yaml").read_text().splitlines() if "validated" in line))
    print(f"log {ga_dir / 'individuals.csv'}; plot {ga_dir / 'fitness.png'}; best params {ga_dir / 'best.yaml'}")


if __name__ == "__main__":
    main()
