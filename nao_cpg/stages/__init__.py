"""The pipeline's stages (``nao-cpg <stage>``); each reads and writes one output folder. Most run a
graph of node processes driven over ROS like a user would; the terrain and push studies call the
library in parallel processes."""
from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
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


def load_study_cpg(output: Path, cpg_file=None):
    """(path, HopfCpg): the CPG a study walks, ``cpg_file`` or ``default_cpg_file(output)``;
    StageError if it is missing, unreadable or has no gait period (CpgPlayer times its start by it)."""
    from nao_cpg import cpg

    path = Path(cpg_file) if cpg_file else default_cpg_file(Path(output))
    if not path.exists():
        raise StageError(f"no CPG file {path}")
    try:
        net = cpg.load(path)
    except (ValueError, OSError) as exc:
        raise StageError(f"cannot load the CPG: {exc}") from None
    if not net.fundamental_hz:
        raise StageError(f"{path} has no fundamental frequency: no gait period to time the walk by")
    return path, net


@contextmanager
def process_pool(workers: int, initializer=None, initargs=()):
    """A ProcessPoolExecutor that, when the block raises (Ctrl-C, SIGTERM, a failed trial), drops its
    queued work and ends its worker processes at once instead of waiting for them (the executor has
    no public way to do that: its ``_processes``)."""
    pool = ProcessPoolExecutor(max_workers=workers, initializer=initializer, initargs=initargs)
    try:
        yield pool
    except BaseException:
        for proc in list((getattr(pool, "_processes", None) or {}).values()):
            proc.terminate()
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown()
