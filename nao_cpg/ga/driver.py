"""A seeded, resumable pygad driver around an episode runner (no ROS here).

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

Reproducibility: pygad 3.9.2 draws only from its own ``numpy_random_generator`` (RandomState) and
``python_random_generator`` (random.Random), both seeded from ``seed``; the global generators are
not used. The checkpoint saves both states (as JSON lists) at the top of a generation (population
evaluated, nothing drawn yet), so a resumed run draws exactly what the straight run would have.

Output folder (plain data only; nothing in it can run code when loaded):
  individuals.csv  one row per population member per generation (``evaluated`` = 1 if its episode
                   ran in that generation, 0 if its result came from the cache), flushed per generation
  checkpoint.json  written atomically per generation: settings, generation, population, costs,
                   RNG states, every evaluated individual's result, per-generation stats; a
                   finished run's checkpoint resumes too, when more generations are asked for
  best.yaml        the best genes as a ROS 2 params file (/**: ros__parameters: ...)
  fitness.png      best/mean/worst cost per generation (thesis Fig. 5.2.1/5.2.2)
"""
from __future__ import annotations

import csv
import dataclasses
import io
import json
import logging
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np
import yaml

from .objectives import OBJECTIVES, EpisodeResult, cost_of, dataclass_from_dict

CHECKPOINT = "checkpoint.json"
INDIVIDUALS = "individuals.csv"
BEST = "best.yaml"
PLOT = "fitness.png"
FORMAT = "nao_cpg.ga.checkpoint/1"
MUTATION_KINDS = ("redraw", "nudge")

Evaluate = Callable[[list[dict[str, float]]], Sequence[EpisodeResult]]


@dataclass(frozen=True)
class GaSettings:
    """GA settings; the defaults are the thesis' (4.3, 5.2).

    genes / gene_ranges: names (CPG parameter names) and their (low, high) search ranges.
    population, generations: 30, 20.
    crossover: probability a selected parent takes part in single-point crossover (pygad's reading).
    mutation: probability per gene.
    elitism: fraction of the population copied unchanged (keep_elitism = round(elitism * population)).
    seed: seeds pygad's generators (0 .. 2**32-1).
    objective: a name in nao_cpg.ga.objectives.OBJECTIVES.
    parents: parents selected per generation by tournament (K = 3); 0 -> population // 2.
    """

    genes: tuple[str, ...]
    gene_ranges: tuple[tuple[float, float], ...]
    population: int = 30
    generations: int = 20
    crossover: float = 0.9
    mutation: float = 0.2
    elitism: float = 0.1
    seed: int = 0
    objective: str = "thesis"
    mutation_kind: str = "redraw"
    nudge_sigma: float = 0.1
    parents: int = 0

    def __post_init__(self) -> None:
        set_ = object.__setattr__  # frozen: normalise lists from JSON/YAML into tuples
        set_(self, "genes", tuple(self.genes))
        try:
            set_(self, "gene_ranges", tuple((float(lo), float(hi)) for lo, hi in self.gene_ranges))
        except (TypeError, ValueError):
            raise ValueError(f"GaSettings.gene_ranges: expected (low, high) pairs, got {self.gene_ranges!r}") from None
        self._validate()

    def _validate(self) -> None:
        def bad(name: str, why: str) -> ValueError:
            return ValueError(f"GaSettings.{name}: {why} (got {getattr(self, name)!r})")

        if not self.genes or not all(isinstance(g, str) and g.isidentifier() for g in self.genes):
            raise bad("genes", "needs one or more identifier names")
        if len(set(self.genes)) != len(self.genes):
            raise bad("genes", "names must be unique")
        if len(self.gene_ranges) != len(self.genes):
            raise bad("gene_ranges", f"needs one (low, high) per gene ({len(self.genes)})")
        for lo, hi in self.gene_ranges:
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise bad("gene_ranges", "each range needs finite low < high")
        for name, lo in (("population", 2), ("generations", 1)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < lo:
                raise bad(name, f"needs an integer >= {lo}")
        for name in ("crossover", "mutation"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not 0.0 <= v <= 1.0:
                raise bad(name, "needs a probability in [0, 1]")
        if not isinstance(self.elitism, (int, float)) or not 0.0 <= self.elitism < 1.0:
            raise bad("elitism", "needs a fraction in [0, 1)")
        if self.keep_elitism >= self.population:
            raise bad("elitism", f"keeps {self.keep_elitism} of {self.population}: nothing left to evolve")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or not 0 <= self.seed < 2**32:
            raise bad("seed", "needs an integer in [0, 2**32)")
        if self.objective not in OBJECTIVES:
            raise bad("objective", f"valid: {', '.join(sorted(OBJECTIVES))}")
        if self.mutation_kind not in MUTATION_KINDS:
            raise bad("mutation_kind", f"valid: {', '.join(MUTATION_KINDS)}")
        if not isinstance(self.nudge_sigma, (int, float)) or not self.nudge_sigma > 0:
            raise bad("nudge_sigma", "needs a number > 0")
        if isinstance(self.parents, bool) or not isinstance(self.parents, int) or not 0 <= self.parents <= self.population:
            raise bad("parents", f"needs an integer in [0, population={self.population}]")
        if self.num_parents_mating < 2:
            raise bad("parents", "crossover needs at least 2 parents")

    @property
    def keep_elitism(self) -> int:
        return int(round(self.elitism * self.population))

    @property
    def num_parents_mating(self) -> int:
        return self.parents or self.population // 2

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["genes"] = list(self.genes)
        d["gene_ranges"] = [list(r) for r in self.gene_ranges]
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "GaSettings":
        return dataclass_from_dict(cls, d)


EXPERIMENTS: dict[int, GaSettings] = {
    1: GaSettings(genes=("epsilon", "eta"), gene_ranges=((0.001, 1.0), (0.001, 1.0))),
    2: GaSettings(genes=("epsilon", "eta", "gamma", "mu"),
                  gene_ranges=((0.001, 1.0), (0.001, 1.0), (0.001, 2.0), (0.001, 2.0))),
}
"""The thesis' experiments (5.2); vary them with dataclasses.replace(EXPERIMENTS[1], seed=...)."""


@dataclass
class GenerationStats:
    generation: int
    best_cost: float
    mean_cost: float
    worst_cost: float
    evaluated: int  # episodes run in this generation
    wall_s: float


@dataclass
class GaResult:
    best_genes: dict[str, float]
    best_cost: float
    best_result: EpisodeResult
    best_generation: int
    history: list[GenerationStats]
    evaluations: int  # episodes run in total (over all resumes)
    output_dir: Path


# ------------------------------------------------------------------------------ plain-data I/O
def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _rng_state_to_json(ga: Any) -> dict[str, Any]:
    name, keys, pos, has_gauss, cached = ga.numpy_random_generator.get_state()
    version, internal, gauss_next = ga.python_random_generator.getstate()
    return {"numpy": [name, [int(k) for k in keys], int(pos), int(has_gauss), float(cached)],
            "python": [version, list(internal), gauss_next]}


def _rng_state_from_json(ga: Any, state: dict[str, Any]) -> None:
    name, keys, pos, has_gauss, cached = state["numpy"]
    ga.numpy_random_generator.set_state((name, np.array(keys, dtype=np.uint32), pos, has_gauss, cached))
    version, internal, gauss_next = state["python"]
    ga.python_random_generator.setstate((version, tuple(internal), gauss_next))


class CheckpointError(ValueError):
    """An output folder's checkpoint (or log) that this run cannot resume: damaged, of another
    format, or written by a run of other settings; the message names the file and the problem."""


def load_checkpoint(output_dir: str | os.PathLike) -> dict[str, Any] | None:
    """The checkpoint in ``output_dir`` as plain data (json), or None if there is none;
    CheckpointError if it is not a whole checkpoint (e.g. cut short by a full disk)."""
    path = Path(output_dir) / CHECKPOINT
    try:
        ckpt = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CheckpointError(f"{path} is unreadable ({exc}); remove it to start the run afresh") from None
    if not isinstance(ckpt, dict) or ckpt.get("format") != FORMAT:
        got = ckpt.get("format") if isinstance(ckpt, dict) else type(ckpt).__name__
        raise CheckpointError(f"{path}: not a {FORMAT} checkpoint (format {got!r})")
    missing = [k for k in ("settings", "generation", "population", "rng", "evaluations", "evaluated", "history")
               if k not in ckpt]
    if missing:
        raise CheckpointError(f"{path}: not a whole checkpoint (no {', '.join(missing)})")
    return ckpt


def _settings_difference(saved: dict[str, Any], wanted: dict[str, Any]) -> list[str]:
    return [f"{k}: checkpoint {saved.get(k)!r} != asked {wanted.get(k)!r}"
            for k in sorted(set(saved) | set(wanted)) if saved.get(k) != wanted.get(k)]


def resumable(output_dir: str | os.PathLike, settings: GaSettings,
              conditions: dict[str, Any] | None = None) -> dict[str, Any] | None:
    """The checkpoint a run of ``settings`` under ``conditions`` (see run_ga) would continue in
    ``output_dir``, or None if it starts afresh. Another ``generations`` is no difference: the run
    goes on to the generations asked (a finished run is extended), unless the checkpoint is past
    them. CheckpointError naming the file and why it cannot be resumed."""
    out = Path(output_dir)
    ckpt = load_checkpoint(out)
    if ckpt is None:
        return None
    path = out / CHECKPOINT
    saved = ckpt["settings"] if isinstance(ckpt["settings"], dict) else {}
    diff = (_settings_difference({**saved, "generations": settings.generations}, settings.to_dict())
            + _settings_difference(ckpt.get("conditions", {}), json.loads(json.dumps(conditions or {}))))
    if diff:
        raise CheckpointError(f"{path} was written with other settings: " + "; ".join(diff)
                              + "; use another output folder, or the same settings")
    done = ckpt["generation"]
    if isinstance(done, bool) or not isinstance(done, int) or done < 0:
        raise CheckpointError(f"{path}: not a whole checkpoint (generation {done!r})")
    if done > settings.generations:
        raise CheckpointError(f"{path} holds generation {done!r}, more than the generations asked "
                              f"({settings.generations}): a run cannot be shortened; ask for {done!r} or more "
                              "(more extends it)")
    if not (out / INDIVIDUALS).exists():
        raise CheckpointError(f"{out / INDIVIDUALS} is missing but {path} exists; cannot resume the log")
    return ckpt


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
                 fixed: dict[str, Any], conditions: dict[str, Any]):
        self.s, self.evaluate, self.out, self.log, self.fixed = settings, evaluate, out, log, dict(fixed)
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
        keys = [tuple(float(x) for x in row) for row in np.atleast_2d(solutions)]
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
        return [-self.cost[k] for k in keys]

    # -- output per generation (called with the population evaluated, before any draw)
    def record(self, ga: Any, *_: Any) -> None:
        g = int(ga.generations_completed)
        if g <= self.recorded:
            return
        keys = [tuple(float(x) for x in row) for row in ga.population]
        costs = [self.cost[k] for k in keys]
        buf = io.StringIO()
        w = csv.writer(buf)
        if g == 0:
            w.writerow(self._csv_header())
        ran = dict(self.ran_now)
        for i, k in enumerate(keys):
            r = self.cache[k]
            wall = ran.pop(k, None)  # the first copy of a new individual carries its episode
            w.writerow([g, i, *[repr(x) for x in k], repr(r.distance_m), int(r.fell), repr(costs[i]),
                        repr(-costs[i]), int(wall is not None), r.worker or "",
                        "" if wall is None else f"{wall:.3f}"])
        with open(self.out / INDIVIDUALS, "a", encoding="utf-8", newline="") as f:
            f.write(buf.getvalue())
            f.flush()
            os.fsync(f.fileno())
        now = time.monotonic()
        stats = GenerationStats(g, min(costs), float(np.mean(costs)), max(costs), len(self.ran_now), now - self.t_gen)
        self.history.append(stats)
        self.ran_now.clear()
        self.recorded = g
        self._write_checkpoint(ga, g, keys, costs)
        self.gens_timed += 1
        left = self.s.generations - g
        eta = (now - self.t_start) / self.gens_timed * left
        best = keys[int(np.argmin(costs))]
        self.log(f"generation {g}/{self.s.generations}: cost best {stats.best_cost:.4g} mean {stats.mean_cost:.4g} "
                 f"worst {stats.worst_cost:.4g}; {stats.evaluated} episodes in {stats.wall_s:.1f} s; best "
                 + " ".join(f"{n}={v:.4g}" for n, v in zip(self.s.genes, best)) + f"; ETA {eta:.0f} s")
        self.t_gen = now

    def _csv_header(self) -> list[str]:
        return ["generation", "individual", *self.s.genes, "distance_m", "fell", "cost", "fitness",
                "evaluated", "worker", "wall_s"]

    def _write_checkpoint(self, ga: Any, g: int, keys: list[tuple[float, ...]], costs: list[float]) -> None:
        ckpt = {
            "format": FORMAT,
            "settings": self.s.to_dict(),
            "conditions": self.conditions,
            "generation": g,
            "done": g >= self.s.generations,
            "population": [list(k) for k in keys],
            "cost": costs,
            "rng": _rng_state_to_json(ga),
            "evaluations": self.evaluations,
            "evaluated": [{"genes": list(k), "result": r.to_dict()} for k, r in self.cache.items()],
            "history": [dataclasses.asdict(h) for h in self.history],
        }
        # a diverged episode (nan distance, inf cost) is written as NaN/Infinity, which Python's json reads back
        _write_atomic(self.out / CHECKPOINT, json.dumps(ckpt) + "\n")

    def restore(self, ckpt: dict[str, Any]) -> None:
        for item in ckpt["evaluated"]:
            self._add(tuple(float(x) for x in item["genes"]), EpisodeResult.from_dict(item["result"]))
        self.history = [GenerationStats(**h) for h in ckpt["history"]]
        self.evaluations = int(ckpt["evaluations"])
        self.recorded = int(ckpt["generation"])

    # -- final outputs
    def result(self) -> GaResult:
        best_key = min(self.cost, key=self.cost.__getitem__)  # first seen wins a tie
        best_gen = self._first_generation_of(best_key)
        best = GaResult(dict(zip(self.s.genes, best_key)), self.cost[best_key], self.cache[best_key], best_gen,
                        list(self.history), self.evaluations, self.out)
        params = {"/**": {"ros__parameters": {**self.fixed, **best.best_genes}}}
        header = (f"# nao_cpg GA best: objective {self.s.objective}, cost {best.best_cost!r}, "
                  f"distance {best.best_result.distance_m:.4f} m, fell {best.best_result.fell}, "
                  f"generation {best_gen}, seed {self.s.seed}\n")
        _write_atomic(self.out / BEST, header + yaml.safe_dump(params, sort_keys=False))
        _plot(self.history, self.s, self.out / PLOT)
        return best

    def _first_generation_of(self, key: tuple[float, ...]) -> int:
        with open(self.out / INDIVIDUALS, newline="", encoding="utf-8") as f:
            for row in csv.DictReader(f):
                if tuple(float(row[g]) for g in self.s.genes) == key:
                    return int(row["generation"])
        return -1  # pragma: no cover (every cached key has a row)


def _plot(history: list[GenerationStats], settings: GaSettings, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    g = [h.generation for h in history]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(g, [h.worst_cost for h in history], "v-", label="worst")
    ax.plot(g, [h.mean_cost for h in history], "o-", label="mean")
    ax.plot(g, [h.best_cost for h in history], "^-", label="best")
    ax.set_xlabel("generation")
    ax.set_ylabel(f"cost ({settings.objective})")
    ax.set_title(f"GA: {', '.join(settings.genes)}; seed {settings.seed}")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    tmp = path.with_name(path.name + ".tmp.png")
    fig.savefig(tmp, dpi=100)
    plt.close(fig)
    os.replace(tmp, path)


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
           conditions: dict[str, Any] | None = None) -> GaResult:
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
    re-reported, or extended to more generations.
    """
    out = Path(output_dir)
    out.mkdir(parents=True, exist_ok=True)
    run = _Run(settings, evaluate, out, log, fixed or {}, conditions or {})
    ckpt = resumable(out, settings, run.conditions)
    if ckpt is None:
        (out / INDIVIDUALS).unlink(missing_ok=True)  # a kill during generation 0 left nothing to resume
        ga = _make_ga(settings, run, settings.generations, None)
    else:
        try:
            run.restore(ckpt)
        except (KeyError, TypeError, ValueError) as exc:
            raise CheckpointError(f"{out / CHECKPOINT} is damaged ({exc!r}); remove it and {INDIVIDUALS} "
                                  "to start the run afresh") from None
        _truncate_individuals(out / INDIVIDUALS, run.recorded)  # rows of the generation in flight, if any
        g = run.recorded
        if g >= settings.generations:
            log(f"{out}: the run finished already (generation {g}); more --generations extend it")
            return run.result()
        if g >= ckpt["settings"].get("generations", settings.generations):
            log(f"{out}: extending the finished run from generation {g} to {settings.generations}")
        else:
            log(f"{out}: resuming after generation {g}/{settings.generations} ({run.evaluations} episodes so far)")
        ga = _make_ga(settings, run, settings.generations - g, ckpt["population"])
        ga.generations_completed = g
        _rng_state_from_json(ga, ckpt["rng"])
    ga.run()
    return run.result()


def _truncate_individuals(path: Path, last_generation: int) -> None:
    lines = path.read_text(encoding="utf-8").splitlines(keepends=True)
    keep = lines[:1]
    for n, line in enumerate(lines[1:], 2):
        try:
            generation = int(line.split(",", 1)[0])
        except ValueError:
            raise CheckpointError(f"{path} line {n} is not a row of the GA's log: {line.strip()[:60]!r}") from None
        if generation <= last_generation:
            keep.append(line)
    if len(keep) != len(lines):
        _write_atomic(path, "".join(keep))


def read_individuals(output_dir: str | os.PathLike) -> list[dict[str, str]]:
    """individuals.csv as a list of rows (strings), for tests and analysis."""
    with open(Path(output_dir) / INDIVIDUALS, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))
