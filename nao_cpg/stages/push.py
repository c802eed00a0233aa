"""Stage ``push``: the perturbation test the thesis proposed, in simulation (pure library, no ROS):
forward, backward and lateral pushes of a given impulse at random gait phases during the CPG walk;
survival rate against impulse.

One trial (in a process of its own pool, as the GA's in-process episode walks: ``NaoSim`` reset,
``CpgPlayer`` from the reset posture, the commands sent and acted on in the same tick):

1. the CPG walks ``settle_s`` (4 s: the player's ramp-in, 1 s move + 2 gait periods = 2.7 s for the
   reference gait, then > 1 s of steady walking), then a random extra delay in [0, one gait period)
   (whole control ticks) drawn from the trial's seed: the random gait phase;
2. ``NaoSim.push``: impulse / ``push_s`` newtons on the torso's centre of mass for ``push_s`` (0.1 s),
   horizontal, in the direction relative to the torso's heading (yaw) at that tick: ``forward``
   (+x of the robot), ``backward``, ``lateral`` (to its left, +y of the robot) or ``right``;
3. the walk goes on for ``observe_s`` (5 s) from the start of the push: survived = not ``fallen``
   (torso lower than 0.20 m or tilted more than 0.8 rad) in that time. Measured on the reference
   CPG (``nao-cpg learn``): of the default study's 154 falls, 153 came 0.34-1.96 s after the push
   start, one 4.1 s after it (lateral, 4 N*s); observing 10 s instead of 5 changed none of the 60
   trials at 2.5 N*s (the steepest level). Unpushed (impulse 0), the walk did not fall in 12 trials.

The trial's seed is ``SeedSequence([seed, crc32(direction), round(impulse * 1e6), trial])`` (its
first 32-bit word is recorded), so every trial has its own phase whatever the others are, and the
study gives the same numbers for the same arguments, with any number of workers (each trial starts
from ``NaoSim.reset``, which replays bit for bit). ``phase`` is where in the gait cycle the push began:
the CPG's LHipPitch fundamental oscillator's phase θ₀ / 2π mod 1 (0 = its x rising through 0), so
trials can be compared across impulses and directions; ``delay_s`` is the extra delay drawn.

    from nao_cpg.stages.push import run_push_study
    study = run_push_study("out")            # <out>/cpg_tuned.yaml, else <out>/cpg.yaml
    print(study.table_markdown())            # survival rate: rows impulses, columns directions
    # <out>/push.yaml: per direction x impulse trials, survived, rate and every trial;
    # <out>/figures/push_survival.png: survival rate against impulse, one line per direction
"""
from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np
import yaml

from nao_cpg.geometry import PUSH_DIRECTIONS
from nao_cpg.progress import tracked
from nao_cpg.stages import (WALKER_GAITS, StageError, load_study_cpg, output_folder, process_pool, trial_seed,
                             walker_params_of)

#: Default impulse levels (N*s): on the reference CPG 100 % survival at 1 N*s, 0 % at 4 N*s (3 x 20
#: trials each), 45-70 % at 2.5 N*s (see push.yaml's half_survival_ns).
IMPULSES_NS = (1.0, 1.5, 2.0, 2.5, 3.0, 4.0)
SETTLE_S = 4.0
OBSERVE_S = 5.0
PHASE_JOINT = "LHipPitch"
GAITS = ("cpg", *WALKER_GAITS)
YAML_FILE = "push.yaml"
FIGURE_FILE = "push_survival.png"


@dataclass
class PushTrial:
    trial: int
    seed: int  # the trial's 32-bit seed (what its random delay came from)
    delay_s: float  # extra delay after settle_s (within one gait period)
    phase: float  # gait phase at the push, in [0, 1) (see the module doc)
    push_time_s: float  # sim time the push began
    heading_rad: float  # torso yaw then
    survived: bool
    fall_after_s: float | None  # sim s from the push start to the first fallen tick (None: survived)
    fell_before_push: bool = False  # the walk fell by itself before the push (counts as not survived)

    def as_dict(self) -> dict:
        return dict(trial=self.trial, seed=self.seed, delay_s=round(self.delay_s, 6), phase=round(self.phase, 6),
                    push_time_s=round(self.push_time_s, 6), heading_rad=round(self.heading_rad, 6),
                    survived=self.survived,
                    fall_after_s=None if self.fall_after_s is None else round(self.fall_after_s, 6),
                    fell_before_push=self.fell_before_push)


@dataclass
class PushLevel:
    direction: str
    impulse_ns: float
    force_n: float
    runs: list  # PushTrial per trial, in trial order

    @property
    def trials(self) -> int:
        return len(self.runs)

    @property
    def survived(self) -> int:
        return sum(r.survived for r in self.runs)

    @property
    def rate(self) -> float:
        return self.survived / self.trials if self.trials else math.nan

    def as_dict(self) -> dict:
        return dict(impulse_ns=self.impulse_ns, force_n=self.force_n, trials=self.trials, survived=self.survived,
                    rate=self.rate, fell_before_push=sum(r.fell_before_push for r in self.runs),
                    runs=[r.as_dict() for r in self.runs])


@dataclass
class PushStudy:
    cpg_file: Path
    impulses_ns: list
    directions: list
    trials: int
    seed: int
    push_s: float
    settle_s: float
    observe_s: float
    period_s: float  # the gait period the random delay spans
    robot_mass_kg: float
    wall_s: float
    workers: int
    levels: dict = field(default_factory=dict)  # direction -> [PushLevel per impulse]
    gait: str = "cpg"  # cpg: the open-loop player; walker: with the steered feedback; walker_tuned: as walker_params
    walker_params: dict | None = None  # the walker_tuned gait's inputs and feedback
    yaml_file: Path | None = None
    figure: Path | None = None

    def rate(self, direction: str, impulse_ns: float) -> float:
        return self.level(direction, impulse_ns).rate

    def level(self, direction: str, impulse_ns: float) -> PushLevel:
        for lv in self.levels[direction]:
            if lv.impulse_ns == impulse_ns:
                return lv
        raise KeyError(f"no impulse {impulse_ns} N*s in the study ({self.impulses_ns})")

    def half_survival_ns(self, direction: str) -> float | None:
        """The impulse (N*s) where the survival rate first falls to 50 %, linearly interpolated between
        the levels; None if it never does."""
        levels = self.levels[direction]
        if levels and levels[0].rate < 0.5:
            return levels[0].impulse_ns  # at or below the smallest level
        for a, b in zip(levels, levels[1:]):
            if a.rate >= 0.5 > b.rate:
                return a.impulse_ns + (a.rate - 0.5) / (a.rate - b.rate) * (b.impulse_ns - a.impulse_ns)
        return None

    def table_markdown(self) -> str:
        return survival_table(self.to_dict())

    def to_dict(self) -> dict:
        return dict(
            cpg_file=str(self.cpg_file), seed=self.seed, trials=self.trials, push_s=self.push_s,
            settle_s=self.settle_s, observe_s=self.observe_s, period_s=self.period_s,
            robot_mass_kg=self.robot_mass_kg, impulses_ns=list(self.impulses_ns), directions=list(self.directions),
            gait=self.gait, walker_params=self.walker_params, wall_s=round(self.wall_s, 2), workers=self.workers,
            half_survival_ns={d: self.half_survival_ns(d) for d in self.directions},
            results={d: [lv.as_dict() for lv in self.levels[d]] for d in self.directions},
            figure=str(self.figure) if self.figure else None)


def survival_table(study: dict) -> str:
    """A study's survival rates (``PushStudy.to_dict()``, or push.yaml as read back) as a markdown
    table: one row per impulse, one column per direction."""
    directions, push_s, mass = study["directions"], study["push_s"], study["robot_mass_kg"]
    rows = ["| impulse (N·s) | force (N) | Δv (m/s) | " + " | ".join(directions) + " |",
            "|---:|---:|---:|" + "---:|" * len(directions)]
    for k, imp in enumerate(study["impulses_ns"]):
        cells = [f"{lv['rate']:.0%} ({lv['survived']}/{lv['trials']})"
                 for lv in (study["results"][d][k] for d in directions)]
        rows.append(f"| {imp:g} | {imp / push_s:g} | {imp / mass:.2f} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


# ------------------------------------------------------------------ one trial (in a worker process)
_WORKER: dict = {}


def _init_worker(cpg_doc: dict, cpg_where: str, gait: str = "cpg", walker_params: dict | None = None) -> None:
    from nao_cpg import cpg
    from nao_cpg.sim import NaoSim
    _WORKER.clear()
    _WORKER["net"] = cpg.from_dict(cpg_doc, cpg_where)
    _WORKER["sim"] = NaoSim()
    _WORKER["gait"] = gait
    _WORKER["walker_params"] = walker_params


def _trial(spec: tuple) -> PushTrial:
    from nao_cpg.cpg.player import CpgPlayer
    from nao_cpg.episode import StepController, run, torso_pose

    direction, impulse, trial, seed, push_s, settle_s, observe_s, period_s = spec
    sim, net = _WORKER["sim"], _WORKER["net"].copy()
    hz = sim.control_hz
    rng = np.random.default_rng(seed)
    delay_ticks = int(rng.integers(0, max(1, int(round(period_s * hz)))))
    push_tick = int(round(settle_s * hz)) + delay_ticks
    end_tick = push_tick + int(round(observe_s * hz))
    ref = net.joints.index(PHASE_JOINT) if PHASE_JOINT in net.joints else 0
    at_push = dict(phase=math.nan, heading=math.nan, time=math.nan)
    sim.reset()
    if _WORKER["gait"] in WALKER_GAITS:
        from nao_cpg.episode import walker_on
        from nao_cpg.ga.episode import study_walker
        feedback, drive = study_walker(_WORKER["walker_params"])  # None for the untuned walker
        controller, walker = walker_on(sim, net, feedback, start=drive)
        net = walker.cpg  # the network that walks (the walker's own copy)
    else:
        player = CpgPlayer.from_sim(net, sim)
        controller = StepController(net.joints, player.dt, player.step)

    def push_at_its_tick(k: int) -> None:
        if k != push_tick:
            return
        _, _, at_push["heading"] = torso_pose(sim)
        a = at_push["heading"] + PUSH_DIRECTIONS[direction]
        at_push["time"] = sim.time
        at_push["phase"] = float((net.theta0[ref] / (2 * math.pi)) % 1.0)
        sim.push([impulse / push_s * math.cos(a), impulse / push_s * math.sin(a), 0.0], push_s)

    walked = run(sim, controller, end_tick, before_tick=push_at_its_tick)
    fell_at = walked.ticks - 1 if walked.fell else None  # the index of the tick it fell in
    before = fell_at is not None and fell_at < push_tick
    after = None if fell_at is None or before else (fell_at + 1 - push_tick) / hz  # the push began with push_tick
    return PushTrial(trial=trial, seed=seed, delay_s=delay_ticks / hz, phase=at_push["phase"],
                     push_time_s=at_push["time"], heading_rad=at_push["heading"], survived=not sim.fallen,
                     fall_after_s=after, fell_before_push=before)


# ------------------------------------------------------------------ the study
def _check_args(impulses_ns, directions, trials, push_s) -> tuple[list, list]:
    impulses = [float(i) for i in impulses_ns]
    if not impulses or not all(math.isfinite(i) and i >= 0 for i in impulses):
        raise StageError(f"impulses_ns must be finite numbers >= 0, got {impulses_ns!r}")
    if len(set(impulses)) != len(impulses):
        raise StageError(f"impulses_ns has repeated levels: {impulses_ns!r}")
    directions = list(directions)
    bad = [d for d in directions if d not in PUSH_DIRECTIONS]
    if not directions or bad or len(set(directions)) != len(directions):
        raise StageError(f"directions must be distinct names from {list(PUSH_DIRECTIONS)}, got {directions!r}")
    if isinstance(trials, bool) or int(trials) != trials or trials < 1:
        raise StageError(f"trials must be an integer >= 1, got {trials!r}")
    if not (math.isfinite(push_s) and push_s > 0):
        raise StageError(f"push_s must be finite and > 0, got {push_s!r}")
    return sorted(impulses), directions


def run_push_study(output: str | Path, impulses_ns: Sequence[float] = IMPULSES_NS,
                   directions: Sequence[str] = ("forward", "backward", "lateral"),
                   trials: int = 20, cpg_file: str | Path | None = None, seed: int = 0, push_s: float = 0.1,
                   workers: int | None = None, settle_s: float = SETTLE_S, observe_s: float = OBSERVE_S,
                   gait: str = "cpg", log: Callable[[str], Any] = print,
                   walker_params: dict | None = None) -> PushStudy:
    """Push the CPG's walk (see the module doc); writes ``<output>/push.yaml`` and
    ``<output>/figures/push_survival.png``. ``gait``: ``cpg``, the open-loop player (the thesis), or
    ``walker``, the CPG walker with the steered feedback (``nao_cpg.cpg.walker.STEERED``), or
    ``walker_tuned``, the walker with ``walker_params`` (a tuned walker's best.yaml). StageError
    naming a bad argument or a missing CPG."""
    impulses, directions = _check_args(impulses_ns, directions, trials, push_s)
    if gait not in GAITS:
        raise StageError(f"gait must be one of {', '.join(GAITS)}, got {gait!r}")
    walker_params = walker_params_of((gait,), walker_params)
    if not (math.isfinite(settle_s) and settle_s >= 0 and math.isfinite(observe_s) and observe_s > 0):
        raise StageError(f"settle_s must be >= 0 and observe_s > 0, got {settle_s!r}, {observe_s!r}")
    out = output_folder(output)
    from nao_cpg import cpg  # pybullet prints its banner on import: not before a refusal
    from nao_cpg.sim import NaoSim
    path, net = load_study_cpg(out, cpg_file)
    period = 1.0 / net.fundamental_hz
    with NaoSim() as probe:
        mass = float(probe.link_masses.sum())
        push_s = probe.push([0.0, 0.0, 0.0], push_s)  # the duration the sim will apply (whole physics steps)
    trials = int(trials)
    specs = [(d, imp, k, trial_seed(seed, d, imp, k), push_s, float(settle_s), float(observe_s), period)
             for d in directions for imp in impulses for k in range(trials)]
    workers = max(1, min(int(workers or os.cpu_count() or 1), len(specs)))
    log(f"[push] {path}: {len(directions)} directions x {len(impulses)} impulses x {trials} trials = "
        f"{len(specs)} walks of {settle_s + period / 2 + observe_s:.1f} s on {workers} worker(s)")
    wall0 = time.monotonic()
    results = _run_trials(specs, workers, (cpg.to_dict(net), str(path), gait, walker_params))
    wall = time.monotonic() - wall0
    it = iter(results)
    levels = {d: [PushLevel(d, imp, imp / push_s, [next(it) for _ in range(trials)]) for imp in impulses]
              for d in directions}
    study = PushStudy(cpg_file=path, impulses_ns=impulses, directions=directions, trials=trials, seed=int(seed),
                      push_s=push_s, settle_s=float(settle_s), observe_s=float(observe_s), period_s=period,
                      robot_mass_kg=mass, wall_s=wall, workers=workers, levels=levels, gait=gait,
                      walker_params=walker_params)
    _log_falls(results, wall, log)
    study.figure = survival_figure(study, out / "figures" / FIGURE_FILE)
    study.yaml_file = out / YAML_FILE
    study.yaml_file.write_text(yaml.safe_dump(study.to_dict(), sort_keys=False))
    for line in study.table_markdown().splitlines():
        log(f"[push] {line}")
    return study


def _run_trials(specs: list, workers: int, init: tuple) -> list:
    """Every trial of ``specs`` (in order), in this process or in a pool of ``workers`` processes,
    each set up by ``_init_worker(*init)``."""
    if workers == 1:
        _init_worker(*init)
        try:
            return [_trial(s) for s in specs]
        finally:
            _WORKER.pop("sim").close()
            _WORKER.clear()
    with process_pool(workers, _init_worker, init) as pool:
        return list(tracked(pool.map(_trial, specs), len(specs), "push walks"))  # a walk per task: an
        # interrupt waits for none


def _log_falls(results: list, wall: float, log: Callable[[str], Any]) -> None:
    before = sum(r.fell_before_push for r in results)
    if before:
        log(f"[push] WARNING: {before} of {len(results)} walks fell before their push (counted as not survived)")
    falls = [r.fall_after_s for r in results if r.fall_after_s is not None]
    log(f"[push] {len(results)} walks in {wall:.1f} s wall; falls {min(falls, default=math.nan):.2f}-"
        f"{max(falls, default=math.nan):.2f} s after the push")


def wilson_interval(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval of a binomial rate k/n."""
    if n == 0:
        return 0.0, 1.0
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def survival_figure(study: PushStudy, path: Path) -> Path:
    """Survival rate against impulse, one line per direction, 95 % Wilson intervals as bars."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 4.2))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    n = len(study.directions)
    span = (max(study.impulses_ns) - min(study.impulses_ns)) or 1.0
    for i, d in enumerate(study.directions):
        levels = study.levels[d]
        x = np.array([lv.impulse_ns for lv in levels]) + (i - (n - 1) / 2) * 0.006 * span  # bars side by side
        rate = np.array([lv.rate for lv in levels]) * 100
        lo, hi = np.array([wilson_interval(lv.survived, lv.trials) for lv in levels]).T * 100
        ax.errorbar(x, rate, yerr=[rate - lo, hi - rate], marker="o", capsize=3, label=d)
    ax.set_xlabel("impulse (N·s)")
    ax.set_ylabel("survival (%)")
    ax.set_ylim(-3, 103)
    ax.grid(alpha=0.3)
    ax.legend(title="push")
    ax.set_title(f"Pushes of {study.push_s:g} s on the torso at random gait phases\n"
                 f"{study.trials} trials per point (95 % intervals), fall within {study.observe_s:g} s", fontsize=10)
    secondary = ax.secondary_xaxis("top", functions=(lambda j: j / study.robot_mass_kg,
                                                     lambda v: v * study.robot_mass_kg))
    secondary.set_xlabel(f"Δv = impulse / {study.robot_mass_kg:.2f} kg (m/s)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path
