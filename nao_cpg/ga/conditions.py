"""The conditions of the robust objectives: the same genes walked on a small fixed set of grounds and
pushes, the results folded into one (no ROS here).

A ``Condition`` is what the sim is set to before an episode: its terrain (sim_node's terrain
parameters, built at the reset) and a push on the torso at a fixed time after the start (so at a
fixed phase of each gait), in the robot's heading frame. The set and everything in it is fixed
per run, so the episodes stay repeatable and their results cacheable by genes. ``fold`` makes one
``EpisodeResult`` of the per-condition ones; the objectives ``robust_worst`` and ``robust_mean``
(nao_cpg.ga.objectives) score it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Mapping

from nao_cpg.geometry import PUSH_DIRECTIONS

from .objectives import EpisodeResult

PUSH_S = 0.1  # how long a condition's push acts (s), as the push study's


@dataclass(frozen=True)
class Condition:
    """terrain: sim_node's terrain parameters (the others at their defaults); push_at_s: when the push
    begins, in sim s after the episode's start (0: no push); push_ns: its impulse (N·s) over
    ``PUSH_S``; push_direction: a key of ``PUSH_DIRECTIONS``, relative to the robot's heading."""
    terrain: Mapping = field(default_factory=lambda: {"terrain": "flat"})
    push_at_s: float = 0.0
    push_ns: float = 0.0
    push_direction: str = "backward"

    @property
    def sim_terrain(self):
        """The ``nao_cpg.sim.Terrain`` of ``terrain`` (imported here: pybullet prints its banner on import)."""
        from nao_cpg.sim.terrain import PARAMETERS, Terrain
        return Terrain(**{PARAMETERS[k]: v for k, v in self.terrain.items()})

    def push_force(self, yaw: float = 0.0) -> tuple[float, float, float]:
        """The push's force (N) in the world frame with the torso at heading ``yaw``; at 0, in the
        robot's heading frame (sim_node's ``push`` in base_footprint)."""
        a = yaw + PUSH_DIRECTIONS[self.push_direction]
        f = self.push_ns / PUSH_S
        return f * math.cos(a), f * math.sin(a), 0.0


#: the conditions a run may name: grounds of the thesis' terrain study (the 1 cm step down, the 6°
#: slopes, each from 0.3 m ahead, sim_node's terrain_distance_m) and our rough ground, and the push
#: study's pushes of 2.5 N·s (where the untuned walker's survival falls off), 8 s into the walk
CONDITIONS: dict[str, Condition] = {
    "flat": Condition(),
    "step_down_1cm": Condition(terrain={"terrain": "step", "terrain_step_height_m": -0.01}),
    "incline_up_6": Condition(terrain={"terrain": "incline", "terrain_incline_deg": 6.0}),
    "incline_down_6": Condition(terrain={"terrain": "incline", "terrain_incline_deg": -6.0}),
    "rough": Condition(terrain={"terrain": "rough", "terrain_rough_amplitude_m": 0.01, "seed": 7}),
    **{f"push_{d}": Condition(push_at_s=8.0, push_ns=2.5, push_direction=d)
       for d in ("forward", "backward", "lateral")},
}
#: the robust objectives' default set (the CPG-walker issue's: flat, a push, an incline)
DEFAULT = ("flat", "push_backward", "incline_up_6")


def check_names(names) -> tuple[str, ...]:
    """``names`` as a tuple of known, distinct condition names; ValueError naming what is wrong."""
    names = tuple(names)
    unknown = [n for n in names if n not in CONDITIONS]
    if unknown or not names or len(set(names)) != len(names):
        raise ValueError(f"conditions must be distinct names from {', '.join(CONDITIONS)}, got {list(names)}")
    return names


def fold(results: Mapping[str, EpisodeResult]) -> EpisodeResult:
    """One result of the per-condition ``results`` (name -> result, in the run's order): the mean
    distance, a fall if any fell, the summed time, the smallest CoP margin; ``extra["conditions"]``
    keeps each condition's distance and fall for the robust objectives."""
    rs = list(results.values())
    margins = [r.cop_margin_m for r in rs if r.cop_margin_m is not None]
    return EpisodeResult(
        distance_m=sum(r.distance_m for r in rs) / len(rs), forward_m=sum(r.forward_m for r in rs) / len(rs),
        lateral_m=sum(r.lateral_m for r in rs) / len(rs), fell=any(r.fell for r in rs),
        duration_s=sum(r.duration_s for r in rs), cop_margin_m=min(margins) if margins else None,
        worker=rs[0].worker, wall_s=sum(r.wall_s or 0.0 for r in rs),
        extra={"conditions": {n: {"distance_m": r.distance_m, "fell": r.fell, **r.extra} for n, r in results.items()}})


def run_conditions(names, episode: Callable[[Condition], EpisodeResult]) -> EpisodeResult:
    """``episode(condition)`` for each condition of ``names``, folded."""
    return fold({n: episode(CONDITIONS[n]) for n in names})
