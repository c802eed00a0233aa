"""The GA's settings (thesis 4.3, 5.2), the thesis' two experiments and experiment 3 (the CPG
walker's gait: its inputs and reflex gain, the network learned once); no ROS here.

``GaSettings`` checks itself against one table, ``RULES``: a rule names the field it is about,
says what the field needs, and holds the test; the first rule that fails is the ValueError
``GaSettings.<field>: <what it needs> (got <value>)``.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Callable

from .objectives import OBJECTIVES, dataclass_from_dict

MUTATION_KINDS = ("redraw", "nudge")
OPTIMIZERS = ("ga", "cmaes")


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
    mutation_kind: ``redraw`` (a mutated gene is drawn anew from its range) or ``nudge`` (a step of
    N(0, (nudge_sigma * (high - low))^2), reflected into the range).
    parents: parents selected per generation by tournament (K = 3); 0 -> population // 2.
    optimizer: ``ga`` (pygad, the thesis) or ``cmaes`` (CMA-ES of the ``cmaes`` package, Hansen's
        (mu/mu_w, lambda) with ``population`` = lambda, on the genes scaled to [0, 1] by their ranges,
        from the ranges' middle); crossover, mutation, elitism and parents are the GA's alone.
    cmaes_sigma: CMA-ES's initial step size, as a fraction of each gene's range.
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
    optimizer: str = "ga"
    cmaes_sigma: float = 0.3

    def __post_init__(self) -> None:
        set_ = object.__setattr__  # frozen: normalise lists from JSON/YAML into tuples
        set_(self, "genes", tuple(self.genes))
        try:
            set_(self, "gene_ranges", tuple((float(lo), float(hi)) for lo, hi in self.gene_ranges))
        except (TypeError, ValueError):
            raise ValueError(f"GaSettings.gene_ranges: expected (low, high) pairs, got {self.gene_ranges!r}") from None
        for name, needs, ok in RULES:
            if not ok(self):
                why = needs.format(s=self, n_genes=len(self.genes))
                raise ValueError(f"GaSettings.{name}: {why} (got {getattr(self, name)!r})")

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


def _integer(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _number(v: Any) -> bool:
    return isinstance(v, (int, float))


def _probability(v: Any) -> bool:
    return _number(v) and 0.0 <= v <= 1.0


#: (field, what it needs — a str.format template of ``s`` (the settings) and ``n_genes`` —, the test),
#: checked in this order: a later test may rely on the fields an earlier one passed.
RULES: tuple[tuple[str, str, Callable[[GaSettings], bool]], ...] = (
    ("genes", "needs one or more identifier names",
     lambda s: bool(s.genes) and all(isinstance(g, str) and g.isidentifier() for g in s.genes)),
    ("genes", "names must be unique", lambda s: len(set(s.genes)) == len(s.genes)),
    ("gene_ranges", "needs one (low, high) per gene ({n_genes})", lambda s: len(s.gene_ranges) == len(s.genes)),
    ("gene_ranges", "each range needs finite low < high",
     lambda s: all(math.isfinite(lo) and math.isfinite(hi) and lo < hi for lo, hi in s.gene_ranges)),
    ("population", "needs an integer >= 2", lambda s: _integer(s.population) and s.population >= 2),
    ("generations", "needs an integer >= 1", lambda s: _integer(s.generations) and s.generations >= 1),
    ("crossover", "needs a probability in [0, 1]", lambda s: _probability(s.crossover)),
    ("mutation", "needs a probability in [0, 1]", lambda s: _probability(s.mutation)),
    ("elitism", "needs a fraction in [0, 1)", lambda s: _number(s.elitism) and 0.0 <= s.elitism < 1.0),
    ("elitism", "keeps {s.keep_elitism} of {s.population}: nothing left to evolve",
     lambda s: s.keep_elitism < s.population),
    ("seed", "needs an integer in [0, 2**32)", lambda s: _integer(s.seed) and 0 <= s.seed < 2**32),
    ("objective", "valid: " + ", ".join(sorted(OBJECTIVES)), lambda s: s.objective in OBJECTIVES),
    ("mutation_kind", "valid: " + ", ".join(MUTATION_KINDS), lambda s: s.mutation_kind in MUTATION_KINDS),
    ("nudge_sigma", "needs a number > 0", lambda s: _number(s.nudge_sigma) and s.nudge_sigma > 0),
    ("parents", "needs an integer in [0, population={s.population}]",
     lambda s: _integer(s.parents) and 0 <= s.parents <= s.population),
    ("parents", "crossover needs at least 2 parents", lambda s: s.num_parents_mating >= 2),
    ("optimizer", "valid: " + ", ".join(OPTIMIZERS), lambda s: s.optimizer in OPTIMIZERS),
    ("cmaes_sigma", "needs a number in (0, 1]", lambda s: _number(s.cmaes_sigma) and 0 < s.cmaes_sigma <= 1),
)


#: experiment 3's genes: the CPG walker's inputs (``nao_cpg.cpg.drive.Drive``) and its ankle reflex's
#: gain (``nao_cpg.cpg.walker.Feedback``), each over the range it walked without a fall alone
#: (docs/cpg.md, "The walker's inputs"; the reflex gain: "Feedback off and on")
WALKER_GENES: dict[str, tuple[float, float]] = {
    "cadence": (0.7, 1.45), "sagittal": (0.3, 1.5), "lateral": (0.75, 1.25), "lean_rad": (-0.15, 0.1),
    "width_rad": (-0.04, 0.12), "balance_pitch": (0.0, 0.1)}


EXPERIMENTS: dict[int, GaSettings] = {
    1: GaSettings(genes=("epsilon", "eta"), gene_ranges=((0.001, 1.0), (0.001, 1.0))),
    2: GaSettings(genes=("epsilon", "eta", "gamma", "mu"),
                  gene_ranges=((0.001, 1.0), (0.001, 1.0), (0.001, 2.0), (0.001, 2.0))),
    3: GaSettings(genes=tuple(WALKER_GENES), gene_ranges=tuple(WALKER_GENES.values())),
}
"""The thesis' experiments (5.2) and experiment 3; vary them with dataclasses.replace(EXPERIMENTS[1], seed=...)."""
