"""The run's best genes walked again over a longer episode, before best.yaml is written (no ROS here).

An objective scored over 20 s episodes cannot see a fall at 30 s, and the genes it ranks first are
the ones pushed hardest: the fastest gait of a run is often one that falls soon after the episode's
end (docs/architecture.md, "The pipeline"). So after the last generation the ``top`` best distinct
genes by the run's cost walk ``episode_s`` (60 s by default) on flat ground, and best.yaml gets the
one that walked farthest without a fall (if all fell, the farthest). Flat ground whatever the run's
conditions: they are what the run's own episodes test, and its grounds end a few metres on.

``validation.csv`` in the output folder holds each long walk (plain data, as individuals.csv): a
resumed or re-reported run reuses the rows of the same genes and length instead of walking them again.
"""
from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

from nao_cpg.files import write_atomic

from .objectives import EpisodeResult

VALIDATION = "validation.csv"
#: validation.csv's columns after ``rank`` and the genes
FIELDS = ("run_cost", "episode_s", "distance_m", "fell", "duration_s", "speed_m_s", "result")

Key = tuple[float, ...]


@dataclass(frozen=True)
class Validation:
    """How a run validates its best: ``walk(genes_batch)`` runs episodes of ``episode_s`` on flat
    ground (the run's evaluate, longer and without its conditions), for the ``top`` best distinct genes."""
    walk: Callable[[list[dict[str, float]]], Sequence[EpisodeResult]]
    top: int
    episode_s: float

    def __post_init__(self) -> None:
        if isinstance(self.top, bool) or not isinstance(self.top, int) or self.top < 1:
            raise ValueError(f"validation needs top >= 1 genes, got {self.top!r}")
        if not (isinstance(self.episode_s, (int, float)) and math.isfinite(self.episode_s) and self.episode_s > 0):
            raise ValueError(f"validation needs episode_s > 0, got {self.episode_s!r}")


@dataclass(frozen=True)
class Validated:
    """One of the best genes over the long walk: ``run_cost`` its cost in the run's episodes,
    ``result`` the long walk's."""
    key: Key
    run_cost: float
    result: EpisodeResult

    @property
    def speed_m_s(self) -> float:
        return self.result.distance_m / self.result.duration_s if self.result.duration_s > 0 else 0.0


def candidates(cost: dict[Key, float], top: int) -> list[Key]:
    """The ``top`` lowest-cost gene tuples with a finite cost, best first (the first seen wins a tie)."""
    ranked = sorted((k for k, c in cost.items() if math.isfinite(c)), key=cost.__getitem__)
    return ranked[:top]


def chosen(validated: list[Validated]) -> Validated:
    """The one best.yaml gets: the farthest long walk among those that did not fall, else of all (the
    first of a tie: the better by the run's cost)."""
    standing = [v for v in validated if not v.result.fell] or validated
    return max(standing, key=lambda v: v.result.distance_m if math.isfinite(v.result.distance_m) else -math.inf)


def _header(genes: Sequence[str]) -> list[str]:
    return ["rank", *genes, *FIELDS]


def _read(path: Path, genes: Sequence[str], episode_s: float) -> dict[Key, EpisodeResult]:
    """The long walks validation.csv holds of ``episode_s`` (rows of another length are not reused)."""
    if not path.exists():
        return {}
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    out = {}
    for row in rows:
        try:
            if float(row["episode_s"]) == float(episode_s):
                out[tuple(float(row[g]) for g in genes)] = EpisodeResult.from_dict(json.loads(row["result"]))
        except (KeyError, TypeError, ValueError):
            continue  # a damaged row: that walk is taken again
    return out


def validate(out: Path, genes: Sequence[str], cost: dict[Key, float], validation: Validation,
             log: Callable[[str], object] = print) -> tuple[Validated, list[Validated]]:
    """Walk the best genes of ``cost`` (the run's costs by gene tuple) as ``validation`` says, those
    validation.csv does not hold yet in one batch; write validation.csv. (the chosen one, all of them
    best first by the run's cost)."""
    path = out / VALIDATION
    keys = candidates(cost, validation.top)
    known = _read(path, genes, validation.episode_s)
    new = [k for k in keys if k not in known]
    if new:
        log(f"validation: the best {len(keys)} genes walk {validation.episode_s:g} s each on flat ground "
            f"({len(keys) - len(new)} walked already)")
        results = list(validation.walk([dict(zip(genes, k)) for k in new]))
        if len(results) != len(new):
            raise ValueError(f"validation walked {len(results)} episodes for {len(new)} genes")
        known.update(zip(new, results))
    validated = [Validated(k, cost[k], known[k]) for k in keys]
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(_header(genes))
    for rank, v in enumerate(validated):
        r = v.result
        w.writerow([rank, *[repr(x) for x in v.key], repr(v.run_cost), repr(float(validation.episode_s)),
                    repr(r.distance_m), int(r.fell), repr(r.duration_s), f"{v.speed_m_s:.4f}",
                    json.dumps(r.to_dict(), sort_keys=True)])
    write_atomic(path, buf.getvalue())
    best = chosen(validated)
    for rank, v in enumerate(validated):
        mark = " <- best.yaml" if v is best else ""
        log(f"validation {rank}: {validation.episode_s:g} s walked {v.result.distance_m:.3f} m "
            f"({v.speed_m_s:.3f} m/s), {'fell' if v.result.fell else 'no fall'} (run cost {v.run_cost:.4g}){mark}")
    return best, validated
