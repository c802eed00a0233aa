"""Stage ``learn``: the CPG learns the reference gait (thesis ch. 4.2 and 5.1).

Reads the bag of the ``record`` stage (``<output>/reference_walk``; without one, the shipped
``data/reference_walk``), learns every walking joint with the default parameters to the stop rule
and writes the network to ``<output>/cpg.yaml`` (what ``cpg_node``'s ``model_file`` loads). Then it
measures what the thesis showed: the reproduction after the teaching signal is removed, the thesis'
low against its high learning rates (Fig. 5.1.1-5.1.8, same learning budget for both; also with
the network in the thesis' own form, ``cpg.THESIS_FORM``, numbers only), and the
recovery from a 0.5 s perturbation (Fig. 3.1.6/3.1.7). Figures go to ``<output>/figures``, the
numbers to ``<output>/learn.yaml``. Learning is the library (``nao_cpg.cpg``), the same code
``cpg_node``'s ``~/learn`` runs, here with its log kept for the figures; the runs of the comparison
share the cores (worker processes, one per core).
"""
from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from nao_cpg import cpg, model
from nao_cpg.files import package_file
from nao_cpg.stages import StageError, output_folder, process_pool

MODEL_FILE = "cpg.yaml"
#: The thesis' two settings of ch. 5.1 (everything else: our defaults).
THESIS_RATES = {"low": dict(epsilon=0.08, eta=0.02), "high": dict(epsilon=10.5, eta=10.9)}
#: Fig. 5.1.1-5.1.4 are the low rates, 5.1.5-5.1.8 the high ones; the defaults are drawn as 5.1.1-5.1.4.
FIGURE_NUMBERS = {"default": 1, "low": 1, "high": 5}
#: The perturbation of Fig. 3.1.6: every oscillator pushed (ẋ += −3, ẏ += 3 rad/s) from 2 to 2.5 s;
#: drawn for the joint that is off its limit cycle the longest.
PUSH = dict(dx=-3.0, dy=3.0)


@dataclass
class Learned:
    model: Path
    bag: str
    source: str
    cycles: int
    period_s: float
    stopped: str
    learning_s: float
    wall_s: float
    fundamental_hz: float  # of the teaching signal (its period)
    learned_fundamental_hz: list  # [min, max] over the joints of ω₀/2π
    rms_legs_max: float  # reproduction over 10 cycles against the teaching signal, rad
    rms_arms_max: float
    rms: dict  # joint -> rad
    perturbation: dict
    rates: dict = field(default_factory=dict)  # low / high / default -> what they learned and reproduced
    figures: list = field(default_factory=list)

    def to_yaml(self) -> str:
        d = dataclasses.asdict(self)
        d["model"] = str(self.model)
        d["figures"] = [str(f) for f in self.figures]
        return yaml.safe_dump(d, sort_keys=False)


def default_teach_bag(output: Path) -> Path:
    """``<output>/reference_walk`` if the record stage wrote one, else the shipped bag."""
    own = output / "reference_walk"
    if (own / "metadata.yaml").exists():
        return own
    try:
        return package_file("data/reference_walk")
    except FileNotFoundError:
        raise StageError(f"no bag to learn from: neither {own} (run `nao-cpg record`) nor a shipped reference "
                         "walk") from None


def _learn_run(signal, name: str, params: cpg.CpgParameters, stop: cpg.StopRule, figures_dir: Path):
    """One run of the comparison, in a worker process: (name, its learn.yaml entry, the figures it
    drew, (network, log, reproduction RMS) of the default run, else None)."""
    from nao_cpg.figures.cpg import learning_figures

    try:
        net, learning = cpg.learn(signal.t, signal.q, params, fundamental_hz=signal.fundamental_hz, stop=stop,
                                  joints=signal.joints, source=signal.bag)
    except cpg.CpgDiverged as exc:
        return name, dict(epsilon=params.epsilon, eta=params.eta, diverged=str(exc)), [], None
    rms = signal.reproduction_rms(net, cycles=10)
    entry = dict(epsilon=params.epsilon, eta=params.eta, stopped=learning.stopped,
                 learning_s=round(learning.learning_s, 1), wall_s=round(learning.wall_s, 2),
                 last_loop_rms_max=float(learning.rms_error[-1].max()),
                 reproduction_rms_max=float(rms.max()), reproduction_rms_mean=float(rms.mean()))
    drawn = learning_figures(net, learning, figures_dir, name, FIGURE_NUMBERS[name]) if name in FIGURE_NUMBERS else []
    return name, entry, drawn, (net, learning, rms) if name == "default" else None


def _runs(compare_rates: bool) -> dict[str, cpg.CpgParameters]:
    """The learning runs: the defaults and, to compare, the thesis' rates with our form and with its own."""
    runs = {"default": cpg.CpgParameters()}
    if compare_rates:
        runs.update({name: cpg.CpgParameters(**rates) for name, rates in THESIS_RATES.items()})
        runs.update({f"thesis_form_{name}": cpg.CpgParameters(**rates, **cpg.THESIS_FORM)
                     for name, rates in THESIS_RATES.items()})
    return runs


def _learn_all(signal, runs: dict, figures_dir: Path, log) -> tuple[dict, list, tuple]:
    """Every run learned (in parallel) and logged: (learn.yaml entries by run, the figures drawn, (network,
    log, reproduction RMS) of the default run). StageError if the default run diverged."""
    stop = cpg.StopRule()
    with process_pool(min(len(runs), os.cpu_count() or 1)) as pool:  # the runs are independent
        done = [pool.submit(_learn_run, signal, name, params, stop, figures_dir) for name, params in runs.items()]
        outcomes = [job.result() for job in done]
    results, figures = {}, []
    for name, entry, drawn, kept in outcomes:
        results[name], figures = entry, figures + drawn
        rates = f"{name} rates (epsilon {entry['epsilon']:g}, eta {entry['eta']:g})"
        if "diverged" in entry:
            if name == "default":
                raise StageError(f"learning with the default parameters diverged: {entry['diverged']}")
            log(f"[learn] {rates}: diverged")
            continue
        log(f"[learn] {rates}: {entry['stopped']} after {entry['learning_s']:.0f} s of learning "
            f"({entry['wall_s']:.1f} s wall); RMS worst joint {entry['last_loop_rms_max']:.4f} rad while learning, "
            f"{entry['reproduction_rms_max']:.4f} rad reproducing")
        if kept is not None:
            best = kept
    return results, figures, best


def _perturbation(net: cpg.HopfCpg, joints: tuple[str, ...], figures_dir: Path, log) -> tuple[dict, list]:
    """The push of Fig. 3.1.6 on ``net``: (its learn.yaml entry, the figures of the joint off its cycle longest)."""
    from nao_cpg.figures.cpg import perturbation_figures

    response = cpg.perturbation_response(net, **PUSH)
    after = response.t >= response.end_s
    slowest = joints[int(np.abs(response.perturbed - response.on_cycle)[after].max(axis=0).argmax())]
    figures = perturbation_figures(response, slowest, figures_dir)  # the thesis drew LShoulderPitch
    back = response.recovered_s(0.02)
    log(f"[learn] pushed for 0.5 s: back within 0.02 rad of the learned gait {back:.2f} s after release "
        f"(phase left {np.abs(response.phase_shift).max():.3f} rad)")
    entry = dict(**PUSH, start_s=response.start_s, end_s=response.end_s,
                 phase_shift_rad_max=float(np.abs(response.phase_shift).max()),
                 recovered_s=float(back), tolerance_rad=0.02, joint_drawn=slowest)
    return entry, figures


def learn_cpg(output: str | Path, bag: str | Path | None = None, source: str = "joint_trajectory",
              compare_rates: bool = True, log=print) -> Learned:
    """Learn, save, measure and draw (see the module doc)."""
    from nao_cpg.cpg.teach import teaching_signal

    out = output_folder(output)
    figures_dir = out / "figures"
    teach_bag = Path(bag) if bag else default_teach_bag(out)
    try:
        signal = teaching_signal(teach_bag, model.WALK_JOINTS, source)
    except (ValueError, OSError) as exc:
        raise StageError(str(exc)) from None
    log(f"[learn] {len(signal.joints)} joints from {teach_bag} ({source}): {signal.cycles} cycles of "
        f"{signal.period_s:.3f} s")
    results, figures, (best, best_log, best_rms) = _learn_all(signal, _runs(compare_rates), figures_dir, log)
    cpg.save(best, out / MODEL_FILE)
    perturbation, drawn = _perturbation(best, signal.joints, figures_dir, log)
    legs = [k for k, j in enumerate(signal.joints) if j in model.LEG_JOINTS]
    arms = [k for k, j in enumerate(signal.joints) if j not in model.LEG_JOINTS]
    f0 = best.omega[:, 0] / (2 * math.pi)
    result = Learned(
        model=out / MODEL_FILE, bag=str(teach_bag), source=source, cycles=signal.cycles,
        period_s=signal.period_s, stopped=best_log.stopped, learning_s=round(best_log.learning_s, 1),
        wall_s=round(best_log.wall_s, 2), fundamental_hz=signal.fundamental_hz,
        learned_fundamental_hz=[float(f0.min()), float(f0.max())],
        rms_legs_max=float(best_rms[legs].max()) if legs else math.nan,
        rms_arms_max=float(best_rms[arms].max()) if arms else math.nan,
        rms={j: float(e) for j, e in zip(signal.joints, best_rms)},
        perturbation=perturbation, rates=results, figures=figures + drawn)
    (out / "learn.yaml").write_text(result.to_yaml())
    return result
