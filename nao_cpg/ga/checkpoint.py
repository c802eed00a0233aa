"""A GA run's output folder as files: the checkpoint it resumes from and the log of individuals.

  individuals.csv  one row per population member per generation (``evaluated`` = 1 if its episode
                   ran in that generation, 0 if its result came from the cache), flushed per generation
  checkpoint.json  written atomically per generation: settings, generation, population, costs,
                   RNG states, every evaluated individual's result, per-generation stats; a
                   finished run's checkpoint resumes too, when more generations are asked for

Plain data only: nothing in the folder can run code when loaded. No ROS here.
"""
from __future__ import annotations

import csv
import dataclasses
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from nao_cpg.files import write_atomic

from .settings import GaSettings

CHECKPOINT = "checkpoint.json"
INDIVIDUALS = "individuals.csv"
FORMAT = "nao_cpg.ga.checkpoint/1"


class CheckpointError(ValueError):
    """An output folder's checkpoint (or log) that this run cannot resume: damaged, of another
    format, or written by a run of other settings; the message names the file and the problem."""


def rng_state_to_json(ga: Any) -> dict[str, Any]:
    """The states of pygad's two generators (``numpy_random_generator``, ``python_random_generator``)
    as JSON lists."""
    name, keys, pos, has_gauss, cached = ga.numpy_random_generator.get_state()
    version, internal, gauss_next = ga.python_random_generator.getstate()
    return {"numpy": [name, [int(k) for k in keys], int(pos), int(has_gauss), float(cached)],
            "python": [version, list(internal), gauss_next]}


def rng_state_from_json(ga: Any, state: dict[str, Any]) -> None:
    """Set pygad's generators to a state ``rng_state_to_json`` saved."""
    name, keys, pos, has_gauss, cached = state["numpy"]
    ga.numpy_random_generator.set_state((name, np.array(keys, dtype=np.uint32), pos, has_gauss, cached))
    version, internal, gauss_next = state["python"]
    ga.python_random_generator.setstate((version, tuple(internal), gauss_next))


def write_checkpoint(output_dir: Path, ckpt: dict[str, Any]) -> None:
    """``ckpt`` (plain data, ``format`` added) to ``output_dir/checkpoint.json``, atomically."""
    # a diverged episode (nan distance, inf cost) is written as NaN/Infinity, which Python's json reads back
    write_atomic(output_dir / CHECKPOINT, json.dumps({"format": FORMAT, **ckpt}) + "\n")


def load_checkpoint(output_dir: str | os.PathLike) -> dict[str, Any] | None:
    """The checkpoint in ``output_dir`` as plain data (json), or None if there is none;
    CheckpointError if it is not a whole checkpoint (e.g. cut short by a full disk)."""
    path = Path(output_dir) / CHECKPOINT
    try:
        ckpt = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CheckpointError(f"{path} is unreadable ({exc}); remove it to start the run afresh") from None
    if not isinstance(ckpt, dict) or ckpt.get("format") != FORMAT:
        got = ckpt.get("format") if isinstance(ckpt, dict) else type(ckpt).__name__
        raise CheckpointError(f"{path}: not a {FORMAT} checkpoint (format {got!r})")
    missing = [k for k in ("settings", "generation", "population", "rng", "evaluations", "evaluated", "history")
               if k not in ckpt]
    if missing:
        raise CheckpointError(f"{path}: not a whole checkpoint (no {', '.join(missing)})")
    return ckpt


def _settings_difference(saved: dict[str, Any], wanted: dict[str, Any]) -> list[str]:
    return [f"{k}: checkpoint {saved.get(k)!r} != asked {wanted.get(k)!r}"
            for k in sorted(set(saved) | set(wanted)) if saved.get(k) != wanted.get(k)]


def resumable(output_dir: str | os.PathLike, settings: GaSettings,
              conditions: dict[str, Any] | None = None) -> dict[str, Any] | None:
    """The checkpoint a run of ``settings`` under ``conditions`` (see run_ga) would continue in
    ``output_dir``, or None if it starts afresh. Another ``generations`` is no difference: the run
    goes on to the generations asked (a finished run is extended), unless the checkpoint is past
    them. CheckpointError naming the file and why it cannot be resumed."""
    out = Path(output_dir)
    ckpt = load_checkpoint(out)
    if ckpt is None:
        return None
    path = out / CHECKPOINT
    saved = ckpt["settings"] if isinstance(ckpt["settings"], dict) else {}
    # a field added since the checkpoint was written had its default then
    saved = {**{f.name: f.default for f in dataclasses.fields(GaSettings) if f.default is not dataclasses.MISSING},
             **saved}
    diff = (_settings_difference({**saved, "generations": settings.generations}, settings.to_dict())
            + _settings_difference(ckpt.get("conditions", {}), json.loads(json.dumps(conditions or {}))))
    if diff:
        raise CheckpointError(f"{path} was written with other settings: " + "; ".join(diff)
                              + "; use another output folder, or the same settings")
    done = ckpt["generation"]
    if isinstance(done, bool) or not isinstance(done, int) or done < 0:
        raise CheckpointError(f"{path}: not a whole checkpoint (generation {done!r})")
    if done > settings.generations:
        raise CheckpointError(f"{path} holds generation {done!r}, more than the generations asked "
                              f"({settings.generations}): a run cannot be shortened; ask for {done!r} or more "
                              "(more extends it)")
    if not (out / INDIVIDUALS).exists():
        raise CheckpointError(f"{out / INDIVIDUALS} is missing but {path} exists; cannot resume the log")
    return ckpt


def individuals_header(genes: tuple[str, ...]) -> list[str]:
    """individuals.csv's columns for a run of ``genes``."""
    return ["generation", "individual", *genes, "distance_m", "fell", "cost", "fitness", "evaluated", "worker",
            "wall_s"]


def append_individuals(output_dir: Path, text: str) -> None:
    """Append CSV rows ``text`` to individuals.csv and sync them to disk."""
    with open(output_dir / INDIVIDUALS, "a", encoding="utf-8", newline="") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())


def truncate_individuals(path: Path, last_generation: int) -> None:
    """Drop the rows of generations after ``last_generation`` (those of a generation in flight when
    the run stopped); CheckpointError naming a line that is no row of the log."""
    lines = path.read_text(encoding="utf-8").splitlines(keepends=True)
    keep = lines[:1]
    for n, line in enumerate(lines[1:], 2):
        try:
            generation = int(line.split(",", 1)[0])
        except ValueError:
            raise CheckpointError(f"{path} line {n} is not a row of the GA's log: {line.strip()[:60]!r}") from None
        if generation <= last_generation:
            keep.append(line)
    if len(keep) != len(lines):
        write_atomic(path, "".join(keep))


def first_generation_of(output_dir: Path, genes: tuple[str, ...], key: tuple[float, ...]) -> int:
    """The first generation individuals.csv lists the gene values ``key`` in (-1 if none)."""
    with open(output_dir / INDIVIDUALS, newline="", encoding="utf-8") as f:
        for row in csv.DictReader(f):
            if tuple(float(row[g]) for g in genes) == key:
                return int(row["generation"])
    return -1


def read_individuals(output_dir: str | os.PathLike) -> list[dict[str, str]]:
    """individuals.csv as a list of rows (strings), for tests and analysis."""
    with open(Path(output_dir) / INDIVIDUALS, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))
