"""GA tuning of the CPG parameters (thesis 4.3, 5.2) around an episode-runner callable; no ROS.

See driver.py for the design (evaluation in batches, caching, seeding, resume, output folder) and
objectives.py for the cost convention (minimised, pygad fitness = -cost), params.py for the run's
parameters as ga_node and ``nao-cpg ga`` take them.
"""
from .driver import (EXPERIMENTS, CheckpointError, GaResult, GaSettings, GenerationStats, load_checkpoint,
                     read_individuals, resumable, run_ga)
from .objectives import OBJECTIVES, EpisodeResult, cost_of, get_objective
from .params import PARAMETERS, GaRun, ga_run

__all__ = ["EXPERIMENTS", "CheckpointError", "GaResult", "GaSettings", "GenerationStats", "load_checkpoint",
           "read_individuals", "resumable", "run_ga", "OBJECTIVES", "EpisodeResult", "cost_of", "get_objective",
           "PARAMETERS", "GaRun", "ga_run"]
