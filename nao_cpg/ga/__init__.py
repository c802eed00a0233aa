"""GA tuning of the CPG parameters (thesis 4.3, 5.2) around an episode-runner callable; no ROS.

See driver.py for the design (evaluation in batches, caching, seeding, resume, output folder) and
objectives.py for the cost convention (minimised, pygad fitness = -cost).
"""
from .driver import (EXPERIMENTS, GaResult, GaSettings, GenerationStats, load_checkpoint,
                     read_individuals, run_ga)
from .objectives import OBJECTIVES, EpisodeResult, cost_of, get_objective

__all__ = ["EXPERIMENTS", "GaResult", "GaSettings", "GenerationStats", "load_checkpoint",
           "read_individuals", "run_ga", "OBJECTIVES", "EpisodeResult", "cost_of", "get_objective"]
