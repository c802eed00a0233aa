"""A seeded, resumable pygad driver around an episode runner (no ROS here), and CMA-ES beside it
(``GaSettings.optimizer``: the same evaluation, cache, log, checkpoint and outputs; ``_evolve_cmaes``).

How evaluation works: pygad runs the generations; its ``fitness_func`` is called in batch form
(``fitness_batch_size`` = population) with the individuals pygad has no stored fitness for. The
driver drops those it has already evaluated (its own cache, by gene tuple, over the whole run and
across resumes) and passes the rest, all at once, to ``evaluate(genes_batch) -> [EpisodeResult]``,
so the caller can spread one generation over parallel workers.

Caching: pygad itself never re-evaluates elites, kept parents and unchanged copies; we extend that
to any gene tuple seen before. This is honest only if episodes are deterministic (same genes ->
same result). If they are not, a cached individual keeps whatever (possibly lucky) score it first
got, and elites are never re-tested.

Mutation: ``mutation`` is a probability per gene. ``mutation_kind="redraw"`` is pygad's random
mutation with ``gene_space``: a mutated gene is re-drawn uniformly from its range (a restart, not a
step). ``"nudge"`` adds N(0, (nudge_sigma * (high - low))^2) and reflects into the range.

Reproducibility: pygad draws only from its own ``numpy_random_generator`` (RandomState) and
``python_random_generator`` (random.Random), both seeded from ``seed``, not from the global
generators (docs/environment.md, pygad). The checkpoint saves both states at the top of a generation
(population evaluated, nothing drawn yet), so a resumed run draws exactly what the straight run would have.

Output folder (plain data only; nothing in it can run code when loaded): individuals.csv and
checkpoint.json (nao_cpg.ga.checkpoint), and at the end
  validation.csv   with a ``Validation``: the best genes walked longer (nao_cpg.ga.validation)
  best.yaml        the best genes as a ROS 2 params file (/**: ros__parameters: ...): with a
                   ``Validation``, the farthest long walk without a fall, else the run's lowest cost
  fitness.png      best/mean/worst cost per generation (thesis Fig. 5.2.1/5.2.2; nao_cpg.figures.fitness)
"""
from __future__ import annotations

import csv
import dataclasses
import io
import logging
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np
import yaml

from nao_cpg.figures.fitness import fitness_figure
from nao_cpg.files import write_atomic

from .checkpoint import (CHECKPOINT, INDIVIDUALS, CheckpointError, append_individuals, first_generation_of,
                         individuals_header, resumable, rng_state_from_json, rng_state_to_json,
                         truncate_individuals, write_checkpoint)
from .objectives import EpisodeResult, cost_of
from .settings import GaSettings
from .validation import Validated, Validation, validate

BEST = "best.yaml"
PLOT = "fitness.png"

Evaluate = Callable[[list[dict[str, float]]], Sequence[EpisodeResult]]


@dataclass
class GenerationStats:
    generation: int
    best_cost: float
    mean_cost: float
    worst_cost: float
    evaluated: int  # episodes run in this generation
    wall_s: float


@dataclass
class Progress:
    """Where a run is after a generation (what ga_node puts on ``~/progress``)."""
    generation: int
    generations: int
    best_cost: float  # this generation's
    mean_cost: float
    evaluations: int  # episodes run so far, in all
    eta_s: float
    best_genes: dict[str, float]


@dataclass
class GaResult:
    """The run's outcome: ``best_*`` what best.yaml holds (its cost and result in the run's episodes);
    ``validation``: the best genes' long walks, best first by the run's cost (empty without one), of
    which ``validated`` is best.yaml's."""
    best_genes: dict[str, float]
    best_cost: float
    best_result: EpisodeResult
    best_generation: int
    history: list[GenerationStats]
    evaluations: int  # episodes run in total (over all resumes)
    output_dir: Path
    validation: list[Validated] = dataclasses.field(default_factory=list)
    validated: Validated | None = None


# ------------------------------------------------------------------------------ the run
def _nudge_mutation(settings: GaSettings) -> Callable[[np.ndarray, Any], np.ndarray]:
    lo = np.array([r[0] for r in settings.gene_ranges])
    hi = np.array([r[1] for r in settings.gene_ranges])
    sigma = settings.nudge_sigma * (hi - lo)

    def mutate(offspring: np.ndarray, ga: Any) -> np.ndarray:
        rng = ga.numpy_random_generator  # pygad's own, so it is checkpointed with the rest
        out = np.array(offspring, dtype=float)
        mask = rng.random_sample(out.shape) < settings.mutation
        out = out + mask * rng.normal(0.0, 1.0, out.shape) * sigma
        width = hi - lo  # reflect into [lo, hi] (a step past an edge comes back in)
        out = lo + np.abs(np.mod(out - lo + width, 2 * width) - width)
        return np.clip(out, lo, hi)

    return mutate


class _Run:
    def __init__(self, settings: GaSettings, evaluate: Evaluate, out: Path, log: Callable[[str], Any],
                 fixed: dict[str, Any], conditions: dict[str, Any],
                 progress: Callable[[Progress], Any] | None = None):
        self.s, self.evaluate, self.out, self.log, self.fixed = settings, evaluate, out, log, dict(fixed)
        self.progress = progress
        self.conditions = {**fixed, **conditions}
        self.cache: dict[tuple[float, ...], EpisodeResult] = {}
        self.cost: dict[tuple[float, ...], float] = {}
        self.history: list[GenerationStats] = []
        self.evaluations = 0
        self.recorded = -1
        self.ran_now: dict[tuple[float, ...], float] = {}  # key -> wall_s, since the last record
        self.t_gen = time.monotonic()
        self.t_start = time.monotonic()
        self.gens_timed = 0

    # -- evaluation
    def _add(self, key: tuple[float, ...], result: EpisodeResult) -> None:
        self.cache[key] = result
        self.cost[key] = cost_of(self.s.objective, result)[0]

    def fitness_batch(self, ga: Any, solutions: np.ndarray, indices: Any) -> list[float]:
        return [-c for c in self.costs([tuple(float(x) for x in row) for row in np.atleast_2d(solutions)])]

    def costs(self, keys: list[tuple[float, ...]]) -> list[float]:
        """The cost of each gene tuple in ``keys``, the new ones evaluated in one batch."""
        new = list(dict.fromkeys(k for k in keys if k not in self.cache))
        if new:
            t0 = time.monotonic()
            results = list(self.evaluate([dict(zip(self.s.genes, k)) for k in new]))
            wall = time.monotonic() - t0
            if len(results) != len(new):
                raise ValueError(f"evaluate returned {len(results)} results for {len(new)} individuals")
            for k, r in zip(new, results):
                if not isinstance(r, EpisodeResult):
                    raise TypeError(f"evaluate must return EpisodeResult, got {type(r).__name__}")
                self._add(k, r)
                self.ran_now[k] = r.wall_s if r.wall_s is not None else wall / len(new)
            self.evaluations += len(new)
        return [self.cost[k] for k in keys]

    # -- output per generation (called with the population evaluated, before any draw)
    def record(self, ga: Any, *_: Any) -> None:
        g = int(ga.generations_completed)
        if g <= self.recorded:
            return
        self.record_generation(g, [tuple(float(x) for x in row) for row in ga.population], rng_state_to_json(ga))

    def record_generation(self, g: int, keys: list[tuple[float, ...]], rng: dict[str, Any] | None) -> None:
        """Generation ``g``'s population ``keys`` (evaluated) into the log and the checkpoint; ``rng``:
        the optimiser's generator states to resume from (None: CMA-ES, which replays instead)."""
        costs = [self.cost[k] for k in keys]
        buf = io.StringIO()
        w = csv.writer(buf)
        if g == 0:
            w.writerow(individuals_header(self.s.genes))
        ran = dict(self.ran_now)
        for i, k in enumerate(keys):
            r = self.cache[k]
            wall = ran.pop(k, None)  # the first copy of a new individual carries its episode
            w.writerow([g, i, *[repr(x) for x in k], repr(r.distance_m), int(r.fell), repr(costs[i]),
                        repr(-costs[i]), int(wall is not None), r.worker or "",
                        "" if wall is None else f"{wall:.3f}"])
        append_individuals(self.out, buf.getvalue())
        now = time.monotonic()
        stats = GenerationStats(g, min(costs), float(np.mean(costs)), max(costs), len(self.ran_now), now - self.t_gen)
        self.history.append(stats)
        self.ran_now.clear()
        self.recorded = g
        self._write_checkpoint(g, keys, costs, rng)
        self.gens_timed += 1
        left = self.s.generations - g
        eta = (now - self.t_start) / self.gens_timed * left
        best = keys[int(np.argmin(costs))]
        self.log(f"generation {g}/{self.s.generations}: cost best {stats.best_cost:.4g} mean {stats.mean_cost:.4g} "
                 f"worst {stats.worst_cost:.4g}; {stats.evaluated} episodes in {stats.wall_s:.1f} s; best "
                 + " ".join(f"{n}={v:.4g}" for n, v in zip(self.s.genes, best)) + f"; ETA {eta:.0f} s")
        if self.progress is not None:
            self.progress(Progress(g, self.s.generations, stats.best_cost, stats.mean_cost, self.evaluations, eta,
                                   dict(zip(self.s.genes, (float(v) for v in best)))))
        self.t_gen = now

    def _write_checkpoint(self, g: int, keys: list[tuple[float, ...]], costs: list[float],
                          rng: dict[str, Any] | None) -> None:
        write_checkpoint(self.out, {
            "settings": self.s.to_dict(),
            "conditions": self.conditions,
            "generation": g,
            "done": g >= self.s.generations,
            "population": [list(k) for k in keys],
            "cost": costs,
            "rng": rng,
            "evaluations": self.evaluations,
            "evaluated": [{"genes": list(k), "result": r.to_dict()} for k, r in self.cache.items()],
            "history": [dataclasses.asdict(h) for h in self.history],
        })

    def restore(self, ckpt: dict[str, Any]) -> None:
        for item in ckpt["evaluated"]:
            self._add(tuple(float(x) for x in item["genes"]), EpisodeResult.from_dict(item["result"]))
        self.history = [GenerationStats(**h) for h in ckpt["history"]]
        self.evaluations = int(ckpt["evaluations"])
        self.recorded = int(ckpt["generation"])

    # -- final outputs
    def result(self, validation: Validation | None = None) -> GaResult:
        best_key = min(self.cost, key=self.cost.__getitem__)  # first seen wins a tie
        validated, walked = None, []
        if validation is not None and math.isfinite(self.cost[best_key]):
            validated, walked = validate(self.out, self.s.genes, self.cost, validation, self.log)
            best_key = validated.key
        best_gen = first_generation_of(self.out, self.s.genes, best_key)
        best = GaResult(dict(zip(self.s.genes, best_key)), self.cost[best_key], self.cache[best_key], best_gen,
                        list(self.history), self.evaluations, self.out, walked, validated)
        params = {"/**": {"ros__parameters": {**self.fixed, **best.best_genes}}}
        header = (f"# nao_cpg GA best: objective {self.s.objective}, cost {best.best_cost!r}, "
                  f"distance {best.best_result.distance_m:.4f} m, fell {best.best_result.fell}, "
                  f"generation {best_gen}, seed {self.s.seed}\n")
        if validated is not None:
            rank = walked.index(validated)
            header += (f"# validated: {validation.episode_s:g} s walked {validated.result.distance_m:.4f} m, "
                       f"fell {validated.result.fell} (number {rank + 1} of the best {len(walked)} by the run's "
                       f"cost; validation.csv)\n")
        write_atomic(self.out / BEST, header + yaml.safe_dump(params, sort_keys=False))
        fitness_figure(self.history, self.s, self.out / PLOT)
        return best


def _quiet_logger() -> logging.Logger:
    # pygad logs the traceback of any exception it re-raises; we let the exception speak for itself
    logger = logging.getLogger("nao_cpg.ga.pygad")
    if not logger.handlers:
        logger.addHandler(logging.NullHandler())
        logger.propagate = False
    return logger


def _make_ga(s: GaSettings, run: _Run, num_generations: int, initial_population: list[list[float]] | None) -> Any:
    import pygad

    kwargs: dict[str, Any] = {}
    if s.mutation_kind == "redraw":
        kwargs.update(mutation_type="random", mutation_by_replacement=True)
    else:
        kwargs.update(mutation_type=_nudge_mutation(s))
    return pygad.GA(
        num_generations=num_generations,
        num_parents_mating=s.num_parents_mating,
        fitness_func=run.fitness_batch,
        fitness_batch_size=s.population,
        sol_per_pop=s.population,
        num_genes=len(s.genes),
        initial_population=initial_population,
        gene_type=float,
        gene_space=[{"low": lo, "high": hi} for lo, hi in s.gene_ranges],
        parent_selection_type="tournament",
        K_tournament=3,
        keep_elitism=s.keep_elitism,
        crossover_type="single_point",
        crossover_probability=s.crossover,
        mutation_probability=s.mutation,
        on_fitness=run.record,
        on_generation=run.record,
        random_seed=s.seed,
        save_solutions=False,
        save_best_solutions=False,
        suppress_warnings=True,
        logger=_quiet_logger(),
        **kwargs,
    )


def run_ga(settings: GaSettings, evaluate: Evaluate, output_dir: str | os.PathLike,
           log: Callable[[str], Any] = print, fixed: dict[str, Any] | None = None,
           conditions: dict[str, Any] | None = None, progress: Callable[[Progress], Any] | None = None,
           validation: Validation | None = None) -> GaResult:
    """Evolve ``settings.genes`` with ``evaluate`` scoring each generation's new individuals.

    ``evaluate(genes_batch)`` gets a list of {gene name: value} (only individuals never evaluated
    before) and returns one EpisodeResult per item, in order. Writes the output folder as it goes
    (see the module doc); ``fixed``: the episode's other cpg_node parameters (e.g. joints and the
    learning budget), written into best.yaml with the genes so that the file sets a cpg_node up as
    the episodes had it. ``conditions``: what else defines an episode (e.g. its length); with
    ``fixed`` they go into the checkpoint. If ``output_dir`` holds a checkpoint, the run continues
    after its generation (settings and conditions must match, since results are cached by genes;
    ``generations`` may grow: see ``resumable``, whose CheckpointError names what does not match or
    is damaged), and gives the same generations as an uninterrupted run; a finished run is just
    re-reported, or extended to more generations. ``progress`` gets a ``Progress`` after each generation.
    ``validation``: after the last generation the best genes walk longer and best.yaml gets the
    farthest of those walks without a fall (nao_cpg.ga.validation); a re-reported run reuses the
    walks validation.csv holds.
    """
    out = Path(output_dir)
    out.mkdir(parents=True, exist_ok=True)
    run = _Run(settings, evaluate, out, log, fixed or {}, conditions or {}, progress)
    ckpt = resumable(out, settings, run.conditions)
    cmaes = settings.optimizer == "cmaes"
    if ckpt is None:
        (out / INDIVIDUALS).unlink(missing_ok=True)  # a kill during generation 0 left nothing to resume
        ga = None if cmaes else _make_ga(settings, run, settings.generations, None)
    else:
        try:
            run.restore(ckpt)
        except (KeyError, TypeError, ValueError) as exc:
            raise CheckpointError(f"{out / CHECKPOINT} is damaged ({exc!r}); remove it and {INDIVIDUALS} "
                                  "to start the run afresh") from None
        truncate_individuals(out / INDIVIDUALS, run.recorded)  # rows of the generation in flight, if any
        g = run.recorded
        if g >= settings.generations:
            log(f"{out}: the run finished already (generation {g}); more --generations extend it")
            return run.result(validation)
        if g >= ckpt["settings"].get("generations", settings.generations):
            log(f"{out}: extending the finished run from generation {g} to {settings.generations}")
        else:
            log(f"{out}: resuming after generation {g}/{settings.generations} ({run.evaluations} episodes so far)")
        if not cmaes:
            ga = _make_ga(settings, run, settings.generations - g, ckpt["population"])
            ga.generations_completed = g
            rng_state_from_json(ga, ckpt["rng"])
    if cmaes:
        _evolve_cmaes(settings, run, run.recorded)
    else:
        ga.run()
    return run.result(validation)


def _evolve_cmaes(s: GaSettings, run: _Run, done: int) -> None:
    """Generations ``done`` + 1 .. ``s.generations`` of CMA-ES (``s.population`` samples each, as many
    as the GA's generations hold). A resumed run replays the generations up to ``done`` from the
    cached costs: the same seed asks for the same samples, told the same costs, so the optimiser is
    where the straight run had it, with no state of its own in the checkpoint."""
    from cmaes import CMA

    lo = np.array([r[0] for r in s.gene_ranges])
    width = np.array([r[1] for r in s.gene_ranges]) - lo
    n = len(s.genes)
    cma = CMA(mean=np.full(n, 0.5), sigma=s.cmaes_sigma, bounds=np.array([[0.0, 1.0]] * n), seed=s.seed,
              population_size=s.population)
    for g in range(s.generations + 1):
        unit = [cma.ask() for _ in range(s.population)]
        keys = [tuple(float(v) for v in lo + u * width) for u in unit]
        if g > done:
            run.costs(keys)
            run.record_generation(g, keys, None)
        elif any(k not in run.cost for k in keys):
            raise CheckpointError(f"{run.out / CHECKPOINT}: generation {g}'s samples are not in it (a checkpoint "
                                  "of another CMA-ES); remove it and individuals.csv to start afresh")
        # a diverged episode (cost inf) ranks last; CMA-ES wants finite values
        cma.tell([(u, min(run.cost[k], 1e12)) for u, k in zip(unit, keys)])
