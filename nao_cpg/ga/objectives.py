"""What one walking episode measured, and the objectives that score it.

Convention: an objective is a *cost*, minimised, as in the thesis (4.3: 1/(walkDistance + 0.01)).
pygad maximises, so the driver hands it fitness = -cost (monotone for any sign of cost, unlike
1/cost). Each objective is a plain function ``f(result) -> (cost, terms)``, Gymnasium-style: the
value plus its named components, so a log can show why an individual scored what it scored.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Callable

FALL_PENALTY_M = 1.0
"""Cost added for a fall, in metres of distance: a fall costs as much as 1 m of walking."""
COP_MARGIN_WEIGHT = 5.0
"""Metres of distance one metre of CoP margin is worth (1 cm of margin = 5 cm of walk)."""
HEADING_WEIGHT_M_PER_RAD = 0.5
"""Metres of distance one radian of heading drift costs."""


def dataclass_from_dict(cls, d: dict[str, Any]):
    """``cls(**d)``, refusing keys that are not fields of the dataclass ``cls`` (ValueError naming them)."""
    unknown = set(d) - {f.name for f in dataclasses.fields(cls)}
    if unknown:
        raise ValueError(f"{cls.__name__}: unknown fields {sorted(unknown)}")
    return cls(**d)


@dataclass(frozen=True)
class EpisodeResult:
    """One episode, as the episode runner reports it.

    distance_m: |xy_end - xy_start| of the torso (m), the thesis' walkDistance.
    forward_m, lateral_m: that displacement in the start heading's frame (m).
    heading_change_rad: torso yaw at the end minus at the start, wrapped to (-pi, pi].
    fell: the robot fell (the runner decides how; e.g. torso height or tilt).
    duration_s: simulated time the episode lasted (s); shorter than asked if it fell.
    cop_margin_m: min over the episode of the signed distance of the CoP to the support polygon
        edge (m, > 0 inside); None if the runner did not measure it.
    worker: which worker ran it (for the log), if the runner says.
    wall_s: wall time of the episode (s), if the runner measured it.
    extra: anything else plain (numbers, strings) the runner wants logged/checkpointed.
    """

    distance_m: float
    forward_m: float = 0.0
    lateral_m: float = 0.0
    heading_change_rad: float = 0.0
    fell: bool = False
    duration_s: float = 0.0
    cop_margin_m: float | None = None
    worker: str | None = None
    wall_s: float | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "EpisodeResult":
        return dataclass_from_dict(cls, d)


Objective = Callable[[EpisodeResult], "tuple[float, dict[str, float]]"]


def thesis(r: EpisodeResult) -> tuple[float, dict[str, float]]:
    """The thesis' objective (4.3): cost = 1 / (distance_m + 0.01), in 1/m.

    Blind to falls and direction; saturates: 0 -> 0.1 m changes it by 91, 1 -> 2 m by 0.5.
    """
    return 1.0 / (r.distance_m + 0.01), {"distance_m": r.distance_m}


def distance_fall_penalty(r: EpisodeResult) -> tuple[float, dict[str, float]]:
    """cost = -distance_m + FALL_PENALTY_M * fell, in m. Linear in distance (no saturation)."""
    fall = FALL_PENALTY_M if r.fell else 0.0
    return -r.distance_m + fall, {"distance_m": r.distance_m, "fall_penalty_m": fall}


def cop_margin(r: EpisodeResult) -> tuple[float, dict[str, float]]:
    """cost = -distance_m - COP_MARGIN_WEIGHT * cop_margin_m + FALL_PENALTY_M * fell, in m.

    Rewards walks that keep the CoP inside the support polygon with room to spare (a negative
    margin, the CoP on or past the edge, costs). Needs ``cop_margin_m``.
    """
    if r.cop_margin_m is None:
        raise ValueError("objective 'cop_margin' needs EpisodeResult.cop_margin_m; the runner gave None")
    fall = FALL_PENALTY_M if r.fell else 0.0
    margin = COP_MARGIN_WEIGHT * r.cop_margin_m
    return -r.distance_m - margin + fall, {"distance_m": r.distance_m, "cop_margin_term_m": margin,
                                           "fall_penalty_m": fall}


def heading(r: EpisodeResult) -> tuple[float, dict[str, float]]:
    """cost = -distance_m + HEADING_WEIGHT_M_PER_RAD * |heading_change_rad| + FALL_PENALTY_M * fell, in m.

    Distance penalised by the drift of the heading (a walk that curls round scores less).
    """
    fall = FALL_PENALTY_M if r.fell else 0.0
    drift = HEADING_WEIGHT_M_PER_RAD * abs(r.heading_change_rad)
    return -r.distance_m + drift + fall, {"distance_m": r.distance_m, "heading_penalty_m": drift,
                                          "fall_penalty_m": fall}


def _per_condition(r: EpisodeResult) -> dict[str, float]:
    """Each condition's cost -distance_m + FALL_PENALTY_M * fell (m) of a folded result."""
    conditions = r.extra.get("conditions")
    if not conditions:
        raise ValueError("the robust objectives need the episode walked under the run's conditions "
                         "(EpisodeResult.extra['conditions']; nao_cpg.ga.conditions)")
    return {f"{name}_m": (-c["distance_m"] if c["distance_m"] == c["distance_m"] else math.inf)
            + (FALL_PENALTY_M if c["fell"] else 0.0) for name, c in conditions.items()}


def robust_worst(r: EpisodeResult) -> tuple[float, dict[str, float]]:
    """The same genes under each of the run's conditions (flat, a push, an incline: nao_cpg.ga.conditions);
    cost = the worst condition's -distance_m + FALL_PENALTY_M * fell, in m."""
    terms = _per_condition(r)
    return max(terms.values()), terms


def robust_mean(r: EpisodeResult) -> tuple[float, dict[str, float]]:
    """As ``robust_worst``, the conditions' costs averaged."""
    terms = _per_condition(r)
    return sum(terms.values()) / len(terms), terms


#: the objectives whose episodes are walked under the run's conditions
ROBUST = ("robust_worst", "robust_mean")

OBJECTIVES: dict[str, Objective] = {
    "thesis": thesis,
    "distance_fall_penalty": distance_fall_penalty,
    "cop_margin": cop_margin,
    "heading": heading,
    "robust_worst": robust_worst,
    "robust_mean": robust_mean,
}


def get_objective(name: str) -> Objective:
    """The objective called ``name``; ValueError listing the valid names otherwise."""
    try:
        return OBJECTIVES[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown objective {name!r}; valid: {', '.join(sorted(OBJECTIVES))}") from None


def cost_of(name: str, r: EpisodeResult) -> tuple[float, dict[str, float]]:
    """(cost, terms) of ``r`` under objective ``name``; a non-finite cost (a diverged episode) -> +inf."""
    cost, terms = get_objective(name)(r)
    cost = float(cost)
    return (cost if math.isfinite(cost) else math.inf), terms
