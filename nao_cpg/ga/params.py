"""A GA run's parameters as ga_node declares them and ``nao-cpg ga`` passes them: one table (name,
default, meaning) and one check, ``ga_run``, that turns values into the run's settings. ga_node calls
it at start-up and the command line before it starts any worker process (no ROS here)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence

from nao_cpg.model import LEG_JOINTS

from . import conditions
from .objectives import OBJECTIVES, ROBUST, EpisodeResult
from .settings import EXPERIMENTS, GaSettings
from .validation import Validation

PARAMETERS: tuple[tuple[str, Any, str], ...] = (
    ("experiment", 1, "thesis experiment 1 (epsilon, eta) or 2 (+ gamma, mu); 3: the walker's inputs and "
                      "reflex gain (the network learned once); 0: genes/gene_ranges"),
    ("optimizer", "ga", "ga (pygad, the thesis) or cmaes (CMA-ES), on the same episodes"),
    ("cmaes_sigma", 0.3, "CMA-ES: the initial step, a fraction of each gene's range"),
    ("genes", [""], "gene names (CpgParameters fields), with experiment 0"),
    ("gene_ranges", [0.0], "low, high per gene, flattened, with experiment 0"),
    ("population", 30, "individuals per generation"),
    ("generations", 20, "generations"),
    ("crossover", 0.9, "single-point crossover probability"),
    ("mutation", 0.2, "mutation probability per gene"),
    ("elitism", 0.1, "fraction kept unchanged"),
    ("seed", 0, "seeds the GA"),
    ("objective", "thesis", f"one of {', '.join(OBJECTIVES)}"),
    ("mutation_kind", "redraw", "redraw (pygad with a gene space) or nudge"),
    ("episode_s", 20.0, "sim seconds per episode (fewer if it falls)"),
    ("validate_top", 5, "after the last generation the best N distinct genes walk validate_s on flat ground, "
                        "and best.yaml gets the farthest of them that did not fall (0 = off: the lowest cost)"),
    ("validate_s", 60.0, "sim seconds of each validation walk"),
    ("conditions", [""], f"the robust objectives' conditions, each genes walked under every one "
                         f"(['']: {', '.join(conditions.DEFAULT)}); of {', '.join(conditions.CONDITIONS)}"),
    ("joints", list(LEG_JOINTS), "the joints the CPG drives (thesis: the 10 leg joints)"),
    ("max_learning_s", 150.0, "each episode's learning budget (s of teaching signal)"),
)
DEFAULTS: dict[str, Any] = {name: default for name, default, _ in PARAMETERS}
_SETTINGS = ("population", "generations", "crossover", "mutation", "elitism", "seed", "objective", "mutation_kind",
             "optimizer", "cmaes_sigma")


def untuned_genes(experiment: int) -> dict[str, float]:
    """An experiment's genes as they are untuned: the CPG's default parameters (experiments 1, 2) or
    the walker at the learned gait with the studies' reflex gain (3)."""
    from nao_cpg.cpg import CpgParameters
    from nao_cpg.cpg.drive import Drive
    from nao_cpg.cpg.walker import STEERED
    defaults = (CpgParameters(),) if experiment in (1, 2) else (Drive(), STEERED)
    return {g: float(next(getattr(d, g) for d in defaults if hasattr(d, g))) for g in EXPERIMENTS[experiment].genes}


def walker_fixed() -> dict[str, float]:
    """What experiment 3's episodes set on cpg_node besides the genes: the rest of the studies'
    steered feedback (its body rhythm and heading hold; ``nao_cpg.cpg.walker.STEERED``), and no
    look-ahead, which a balance reflex wants (docs/cpg.md)."""
    from nao_cpg.cpg.walker import STEERED
    return {"body_tau": STEERED.body_tau, "heading_kp": STEERED.heading_kp, "lookahead_s": 0.0}


@dataclass(frozen=True)
class GaRun:
    """A GA run: the GA's settings and what defines its episodes (the checkpoint keeps both)."""

    settings: GaSettings
    episode_s: float
    fixed: dict[str, Any]  # the cpg_node parameters every episode sets besides the genes
    parameters: dict[str, Any]  # what it was made of, every name of PARAMETERS: ga_node's parameters
    robust: tuple[str, ...] = ()  # the conditions each genes is walked under (a robust objective's)
    validate_top: int = 0  # the best genes walked validate_s before best.yaml is written (0: none)
    validate_s: float = 60.0

    def validation(self, walk: Callable[[list[dict[str, float]], float, tuple[str, ...]], Sequence[EpisodeResult]]
                   ) -> Validation | None:
        """The run's validation with ``walk(genes_batch, episode_s, conditions)`` (the run's evaluate, of
        another length, under other conditions), or None when ``validate_top`` is 0: on flat ground
        (a robust run's sims set back to it)."""
        if not self.validate_top:
            return None
        flat = ("flat",) if self.robust else ()
        return Validation(lambda batch: walk(batch, self.validate_s, flat), self.validate_top, self.validate_s)

    @property
    def conditions(self) -> dict[str, Any]:
        """What ``run_ga`` writes into the checkpoint and compares on a resume."""
        return {**self.fixed, "episode_s": self.episode_s, **({"robust": list(self.robust)} if self.robust else {})}


def ga_run(values: Mapping[str, Any]) -> GaRun:
    """The run ``values`` (names from PARAMETERS; a missing one takes its default) describe;
    ValueError naming the first bad parameter and its value."""
    unknown = set(values) - set(DEFAULTS)
    if unknown:
        raise ValueError(f"unknown GA parameters {sorted(unknown)}")
    v = {**DEFAULTS, **values}
    experiment = v["experiment"]
    if experiment in EXPERIMENTS and not isinstance(experiment, bool):
        base = EXPERIMENTS[experiment]
        genes, pairs = list(base.genes), list(base.gene_ranges)
    elif experiment == 0 and not isinstance(experiment, bool):
        genes, ranges = list(v["genes"]), list(v["gene_ranges"])
        if len(ranges) != 2 * len(genes):
            raise ValueError(f"gene_ranges must hold 2 values per gene ({len(genes)} genes), got {len(ranges)}")
        pairs = [(ranges[2 * k], ranges[2 * k + 1]) for k in range(len(genes))]
    else:
        raise ValueError(f"experiment must be 0, 1, 2 or 3, got {experiment!r}")
    for name in ("episode_s", "max_learning_s", "validate_s"):
        x = v[name]
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not (math.isfinite(x) and x > 0):
            raise ValueError(f"{name} must be a number > 0, got {x!r}")
    top = v["validate_top"]
    if isinstance(top, bool) or not isinstance(top, int) or top < 0:
        raise ValueError(f"validate_top must be an integer >= 0, got {top!r}")
    joints = v["joints"]
    if isinstance(joints, str) or not joints or not all(isinstance(j, str) and j for j in joints):
        raise ValueError(f"joints must name one or more joints, got {joints!r}")
    settings = GaSettings(genes=tuple(genes), gene_ranges=tuple(pairs), **{k: v[k] for k in _SETTINGS})
    fixed = {"joints": list(joints), "max_learning_s": float(v["max_learning_s"])}
    if experiment == 3:
        fixed.update(walker_fixed())
    asked = [] if list(v["conditions"]) == [""] else list(v["conditions"])
    if settings.objective in ROBUST:
        robust = conditions.check_names(asked or conditions.DEFAULT)
    elif asked:
        raise ValueError(f"conditions {asked} are the robust objectives' ({', '.join(ROBUST)}), "
                         f"not {settings.objective}'s")
    else:
        robust = ()
    return GaRun(settings, float(v["episode_s"]), fixed, v, robust, top, float(v["validate_s"]))
