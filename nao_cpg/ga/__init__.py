"""GA tuning of the CPG parameters (thesis 4.3, 5.2) around an episode-runner callable; no ROS.

See driver.py for the design (evaluation in batches, caching, seeding, resume), checkpoint.py for
the output folder's files, settings.py for the GA's settings, objectives.py for the cost convention
(minimised, pygad fitness = -cost), params.py for the run's parameters as ga_node and ``nao-cpg ga``
take them.
"""
from .checkpoint import CheckpointError, load_checkpoint, read_individuals, resumable
from .driver import GaResult, GenerationStats, Progress, run_ga
from .objectives import OBJECTIVES, EpisodeResult, cost_of, get_objective
from .params import PARAMETERS, GaRun, ga_run
from .settings import EXPERIMENTS, GaSettings

__all__ = ["EXPERIMENTS", "CheckpointError", "GaResult", "GaSettings", "GenerationStats", "Progress", "load_checkpoint",
           "read_individuals", "resumable", "run_ga", "OBJECTIVES", "EpisodeResult", "cost_of", "get_objective",
           "PARAMETERS", "GaRun", "ga_run"]
