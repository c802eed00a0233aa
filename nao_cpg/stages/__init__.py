"""The pipeline's stages (``nao-cpg <stage>``); each reads and writes one output folder. Most run a
graph of node processes driven over ROS like a user would; the terrain and push studies call the
library in parallel processes."""
from __future__ import annotations

import signal
import tempfile
import zlib
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Iterator

if TYPE_CHECKING:
    from nao_cpg.cpg import HopfCpg


#: sim_node as the stages run it: lockstep, as fast as it goes, started paused (a lockstep sim without
#: its controller runs flat out, a core's worth while the other nodes start); the stage's first
#: pause and reset find it at t=0
LOCKSTEP_SIM = {"lockstep": True, "real_time_factor": 0.0, "lockstep_timeout_s": 5.0, "start_paused": True}


class StageError(RuntimeError):
    """A stage could not do its job; the message says why (and where the node logs are).
    ``exit_code``: what ``nao-cpg`` exits with (see the README)."""

    exit_code = 1


class InputError(StageError):
    """An argument or the output folder a stage cannot work with, found before anything started."""

    exit_code = 2


class ResumeError(StageError):
    """The output folder holds a GA run this one cannot resume (a damaged checkpoint, or other settings)."""

    exit_code = 3


def output_folder(output: str | Path, *sub: str) -> Path:
    """The folder ``output``/``sub``..., made if need be and proven writable (a file created and
    removed in it); InputError naming the folder and the reason if not."""
    folder = Path(output, *sub)
    if folder.exists() and not folder.is_dir():
        raise InputError(f"cannot write the output folder {folder}: it is a file")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as exc:
        raise InputError(f"cannot write the output folder {folder}: {exc.strerror or exc}") from None
    return folder


def per_cell(trials: int) -> str:
    return f"{trials} trial{'' if trials == 1 else 's'} per cell"


def default_cpg_file(output: Path) -> Path:
    """The CPG a study walks: ``<output>/cpg_tuned.yaml`` (``nao-cpg walk --tuned``) unless
    ``cpg.yaml`` was learned after it (from another recording, maybe: the tuned one is stale), else
    ``<output>/cpg.yaml`` (``nao-cpg learn``); StageError naming both."""
    tuned, learned = output / "cpg_tuned.yaml", output / "cpg.yaml"
    if tuned.is_file() and not (learned.is_file() and learned.stat().st_mtime_ns > tuned.stat().st_mtime_ns):
        return tuned
    if learned.is_file():
        return learned
    raise StageError(f"no CPG to walk: neither {tuned} (run `nao-cpg walk --tuned`) nor {learned} "
                     "(run `nao-cpg learn`) exists; or give cpg_file")


def load_study_cpg(output: str | Path, cpg_file: str | Path | None = None) -> tuple[Path, "HopfCpg"]:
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


#: the studies' walker gaits: ``walker``, the CPG walker with the steered feedback at the learned gait
#: (``nao_cpg.cpg.walker.STEERED``), and ``walker_tuned``, the same with a tuned walker's inputs and
#: feedback (``--walker-params``: experiment 3's best.yaml), so one study puts them side by side
WALKER_GAITS = ("walker", "walker_tuned")


def walker_params_of(gaits, walker_params: dict | None) -> dict | None:
    """``walker_params`` checked against the studied ``gaits``: the ``walker_tuned`` gait walks them,
    and only it; StageError if one comes without the other."""
    tuned = "walker_tuned" in gaits
    if tuned and not walker_params:
        raise StageError("the walker_tuned gait walks a tuned walker's parameters: give --walker-params FILE")
    if walker_params and not tuned:
        raise StageError("--walker-params are the walker_tuned gait's: add walker_tuned to the gaits")
    return walker_params if tuned else None


def trial_seed(seed: int, *names: str | int | float) -> int:
    """The 32-bit seed of one trial of a study seeded with ``seed``, the trial named by ``names``
    (e.g. terrain and trial number), the same in every process and Python run (no ``hash()``);
    a float name counts in millionths."""
    import numpy as np

    words = [int(seed) & 0xFFFFFFFF] + [zlib.crc32(n.encode()) if isinstance(n, str) else
                                        int(round(n * 1e6)) if isinstance(n, float) else int(n) for n in names]
    return int(np.random.SeedSequence(words).generate_state(1)[0])


def _start_worker(initializer: Callable | None, initargs: tuple) -> None:
    # A forked worker inherits nao-cpg's SIGTERM handler (raise KeyboardInterrupt), which the executor's
    # worker loop would catch and report as a result before taking the next queued call; and Ctrl-C
    # in a terminal reaches the whole process group. The parent alone decides: it terminates us.
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if initializer is not None:
        initializer(*initargs)


@contextmanager
def process_pool(workers: int, initializer: Callable | None = None,
                 initargs: tuple = ()) -> Iterator[ProcessPoolExecutor]:
    """A ProcessPoolExecutor whose workers leave signals to the parent and that, when the block raises
    (Ctrl-C, SIGTERM, a failed trial), drops its queued work and ends its worker processes at once
    instead of waiting for them (the executor has no public way to do that: its ``_processes``)."""
    pool = ProcessPoolExecutor(max_workers=workers, initializer=_start_worker, initargs=(initializer, initargs))
    try:
        yield pool
    except BaseException:
        for proc in list((getattr(pool, "_processes", None) or {}).values()):
            proc.terminate()
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown()
