"""Stage ``ga``: the thesis' GA experiments (5.2), and experiment 3, as a graph of processes.

Starts ``workers`` worker namespaces ``w0``, ``w1``, … (each a lockstep ``sim_node`` and a
``cpg_node`` learning from the recorded bag) and one ``ga_node`` that runs the GA over them, on a
domain of their own; waits for ga_node to finish and ends everything. Writes ``<output>/ga/``
(individuals.csv, checkpoint.json, best.yaml, fitness.png, the node logs under graph/). Started
again on the same output it resumes the run. CMA-ES (``optimizer`` cmaes) on the same episodes writes
``<output>/cmaes/``, experiment 3 ``<output>/ga_walker/`` or ``<output>/cmaes_walker/`` (``run_folder``).
"""
from __future__ import annotations

import os
import re
import time
from pathlib import Path

from nao_cpg import ga
from nao_cpg.graph import NodeGraph
from nao_cpg.progress import bar
from nao_cpg.stages import LOCKSTEP_SIM, InputError, ResumeError, StageError, output_folder


def run_folder(experiment: int, optimizer: str = "ga") -> str:
    """The folder of the output a run writes: ``ga`` for the thesis' GA (the one ``walk --tuned``
    reads), ``cmaes`` for CMA-ES, each with ``_walker`` for experiment 3 (the walker's gait): runs of
    either optimizer and either kind of genes lie side by side, each resumable."""
    return optimizer + ("_walker" if experiment == 3 else "")


def start_workers(graph: NodeGraph, n: int, teach_bag: str, model_dir: Path, prefix: str = "w") -> list[str]:
    """``n`` worker namespaces on ``graph`` (``<prefix>0``, ``<prefix>1``, ...): their names."""
    names = []
    for k in range(n):
        ns = f"{prefix}{k}"
        graph.start("sim_node", params=LOCKSTEP_SIM, namespace="/" + ns, log=f"{ns}_sim_node")
        # use_sim_time off: cpg_node stamps each command with the state it answers and never reads its
        # clock, and a namespaced sim publishes <ns>/clock, one more message per tick to deliver
        graph.start("cpg_node", params={"use_sim_time": False, "teach_bag": teach_bag,
                                        "model_file": str(model_dir / f"{ns}_cpg.yaml")},
                    namespace="/" + ns, log=f"{ns}_cpg_node")
        names.append("/" + ns)
    return names


def prepare_ga(output: str | Path, experiment: int = 1, workers: int | None = None, population: int = 30,
               generations: int = 20, episode_s: float = 20.0, seed: int = 0, objective: str = "thesis",
               max_learning_s: float = 150.0, optimizer: str = "ga", conditions: list[str] | None = None,
               validate_top: int = 5, validate_s: float = 60.0) -> tuple[ga.GaRun, Path, int]:
    """What the stage checks before it starts a process: (the run, the GA's folder ``<output>/ga``,
    the worker count). The GA parameters go through ga_node's own check (``ga.ga_run``); a
    checkpoint in the folder must be one this run resumes. InputError / ResumeError naming the problem."""
    try:
        run = ga.ga_run({"experiment": experiment, "population": population, "generations": generations,
                         "episode_s": float(episode_s), "seed": seed, "objective": objective,
                         "max_learning_s": float(max_learning_s), "optimizer": optimizer,
                         "conditions": list(conditions or [""]), "validate_top": validate_top,
                         "validate_s": float(validate_s)})
    except ValueError as exc:
        raise InputError(str(exc)) from None
    n = (os.cpu_count() or 1) if workers is None else workers
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise InputError(f"workers must be an integer >= 1, got {workers!r}")
    ga_dir = output_folder(output, run_folder(experiment, optimizer))
    try:
        ga.resumable(ga_dir, run.settings, run.conditions)
    except ga.CheckpointError as exc:
        raise ResumeError(str(exc)) from None
    return run, ga_dir, n


def _new_lines(path: Path, offset: int) -> tuple[list[str], int]:
    """The whole lines written to ``path`` after byte ``offset``, and the offset after them."""
    try:
        with open(path, "rb") as f:
            f.seek(offset)
            data = f.read()
    except FileNotFoundError:
        return [], offset
    whole = data[:data.rfind(b"\n") + 1]
    return whole.decode(errors="replace").splitlines(), offset + len(whole)


def _text(line: str) -> str:
    """A node log line without its ``[LEVEL] [time] [node]:`` prefix."""
    return re.sub(r"^(\[[^\]]*\]:?\s*)+", "", line)


def _ga_node_failed(returncode: int, lines: list[str], log_path: Path) -> StageError:
    said = [_text(line) for line in lines if line.strip()]
    why = said[-1] if said else "no output"
    if returncode < 0:
        why = f"killed by signal {-returncode}"
    error = {2: InputError, 3: ResumeError}.get(returncode, StageError)
    return error(f"ga_node exited with {returncode}: {why} (log {log_path})")


def run_ga_stage(output: str | Path, experiment: int = 1, workers: int | None = None, population: int = 30,
                 generations: int = 20, episode_s: float = 20.0, seed: int = 0, objective: str = "thesis",
                 max_learning_s: float = 150.0, teach_bag: str | None = None, domain_id: int | None = None,
                 log=print, optimizer: str = "ga", conditions: list[str] | None = None, validate_top: int = 5,
                 validate_s: float = 60.0) -> Path:
    """Run the GA (see the module doc); returns the GA's output folder. Checks everything it can
    (``prepare_ga``) before it starts a process."""
    from nao_cpg.stages.learn import default_teach_bag

    run, ga_dir, n = prepare_ga(output, experiment, workers, population, generations, episode_s, seed, objective,
                                max_learning_s, optimizer, conditions, validate_top, validate_s)
    bag = str(teach_bag or default_teach_bag(Path(output)))
    with NodeGraph(domain_id=domain_id, workdir=ga_dir / "graph") as graph:
        log(f"[ga] experiment {experiment} ({optimizer}): {population} x {generations}, episodes of {episode_s} s, "
            f"{n} worker(s) on ROS_DOMAIN_ID={graph.domain_id} (localhost only), learning from {bag}")
        names = start_workers(graph, n, bag, ga_dir / "graph")
        # the node logs are appended to: this run's lines are those after the current end
        log_path = graph.workdir / "ga_node.log"
        offset = log_path.stat().st_size if log_path.exists() else 0
        proc = graph.start("ga_node", params={**run.parameters, "workers": names, "output_dir": str(ga_dir)})
        said: list[str] = []
        with bar(generations + 1, "GA generations") as generations_done:
            while True:
                running = proc.poll() is None
                lines, offset = _new_lines(log_path, offset)
                said += lines
                for line in lines:
                    if any(w in line for w in ("generation", "best", "dropped", "resum", "extending", "validation")):
                        log(f"[ga] {_text(line)}")
                    done = re.search(r"generation (\d+)/\d+:", line)
                    if done:
                        generations_done.update(int(done.group(1)) + 1 - generations_done.n)
                if not running:
                    break
                time.sleep(0.5)
        if proc.returncode != 0:
            raise _ga_node_failed(proc.returncode, said, log_path)
    return ga_dir
