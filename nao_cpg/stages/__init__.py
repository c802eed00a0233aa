"""The pipeline's stages (``nao-cpg <stage>``); each reads and writes one output folder. Most run a
graph of node processes driven over ROS like a user would; the terrain and push studies call the
library in parallel processes."""
from __future__ import annotations

from pathlib import Path


class StageError(RuntimeError):
    """A stage could not do its job; the message says why (and where the node logs are)."""


def default_cpg_file(output: Path) -> Path:
    """The CPG a study walks: ``<output>/cpg_tuned.yaml`` (``nao-cpg walk --tuned``) if it exists,
    else ``<output>/cpg.yaml`` (``nao-cpg learn``); StageError naming both."""
    tuned, learned = output / "cpg_tuned.yaml", output / "cpg.yaml"
    for f in (tuned, learned):
        if f.is_file():
            return f
    raise StageError(f"no CPG to walk: neither {tuned} (run `nao-cpg walk --tuned`) nor {learned} "
                     "(run `nao-cpg learn`) exists; or give cpg_file")
