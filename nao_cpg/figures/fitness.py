"""The GA's cost per generation, best, mean and worst (the thesis' Figs. 5.2.1/5.2.2).

Rendering uses ``matplotlib.figure.Figure`` on an Agg canvas: no display, no pyplot state.
"""
from __future__ import annotations

import io
from pathlib import Path
from typing import TYPE_CHECKING, Sequence

from nao_cpg.files import write_atomic

if TYPE_CHECKING:
    from nao_cpg.ga.driver import GenerationStats
    from nao_cpg.ga.settings import GaSettings


def _axes():
    """A figure of the size these plots share, on an Agg canvas, and its one axes."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6, 3.5))
    FigureCanvasAgg(fig)
    return fig, fig.subplots()


def _save(fig, ax, path: Path) -> Path:
    """Legend, grid and layout, then the PNG to ``path`` (atomically: a reader never sees half a picture)."""
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    png = io.BytesIO()
    fig.savefig(png, format="png", dpi=100)
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_atomic(path, png.getvalue())


def fitness_figure(history: Sequence["GenerationStats"], settings: "GaSettings", path: Path) -> Path:
    """Write the worst, mean and best cost of each generation in ``history`` to the PNG ``path``."""
    g = [h.generation for h in history]
    fig, ax = _axes()
    ax.plot(g, [h.worst_cost for h in history], "v-", label="worst")
    ax.plot(g, [h.mean_cost for h in history], "o-", label="mean")
    ax.plot(g, [h.best_cost for h in history], "^-", label="best")
    ax.set_xlabel("generation")
    ax.set_ylabel(f"cost ({settings.objective})")
    name = {"ga": "GA", "cmaes": "CMA-ES"}[settings.optimizer]
    ax.set_title(f"{name}: {', '.join(settings.genes)}; seed {settings.seed}")
    return _save(fig, ax, path)


def best_so_far(rows: Sequence[dict]) -> tuple[list[int], list[float]]:
    """(episodes run, best cost after them) from an individuals.csv's ``rows``, in the order they ran."""
    episodes, best, n, low = [], [], 0, float("inf")
    for r in rows:
        if r["evaluated"] == "1":
            n += 1
            low = min(low, float(r["cost"]))
            episodes.append(n)
            best.append(low)
    return episodes, best


def optimizers_figure(runs: dict[str, Sequence[dict]], objective: str, path: Path) -> Path:
    """The best cost reached against the episodes run, one line per run (``runs``: label ->
    individuals.csv rows), to the PNG ``path``: GA against CMA-ES on the same experiment."""
    fig, ax = _axes()
    for label, rows in runs.items():
        ax.step(*best_so_far(rows), where="post", label=label)
    ax.set_xlabel("episodes run")
    ax.set_ylabel(f"best cost so far ({objective})")
    return _save(fig, ax, path)
