"""Stage ``terrain``: the thesis' robustness study on uneven ground, in simulation (no ROS).

The reference walk and the learned (tuned) CPG gait each walk ``trials`` times on every ground of
``TERRAINS``: flat, a 1 cm step down, 4° and 6° inclines up and down, rough ground. A trial succeeds
when the torso gets 1.0 m ahead (along the start heading, horizontally) without a fall, within
``timeout_s`` of sim time. The thesis tried the real NAO: the 1 cm step was fine, 4° inclines 100 %,
6° inclines 50 %; ``TerrainStudy.table_markdown()`` puts those next to the simulated success rates.

Each gait is run as it is elsewhere in the package, in this process's library (``NaoSim`` stepped
by ``nao_cpg.episode.run``, as ``ga.episode`` does):

* ``reference``: ``WalkEngine`` (arm swing on, no odometry feedback: how ``record`` recorded the
  walk the CPG learned) from StandInit, ``move_to(REFERENCE_GOAL_M, 0, 0)``. The engine plans open
  loop; a trial where it stands again short of 1 m is a failure ("stopped").
* ``cpg``: the network in ``cpg_file`` (default ``<output>/cpg_tuned.yaml`` from ``walk --tuned``,
  else ``<output>/cpg.yaml`` from ``learn``), started by ``CpgPlayer`` from the reset posture. It drives
  the joints it learned; the others (the arms, for the GA's 10 leg joints) hold StandInit.

Trial k of a terrain gets its own seed, from (``seed``, the terrain's name, k): it draws where the
feature begins, ``distance_m`` uniform in ``FEATURE_START_M`` (so the step or the incline meets the
gait at different phases), and the height field of rough ground. Flat ground has nothing to draw:
its trials are the same run (the sim is deterministic), so it is simulated once per gait and
reported ``trials`` times. Same arguments, same table: every trial is a deterministic function of
its terrain and gait, whichever worker process runs it.

Trials run in parallel processes (pybullet holds the GIL while it steps: threads would not help),
one ``NaoSim`` each. The numbers go to ``<output>/terrain.yaml``.
"""
from __future__ import annotations

import concurrent.futures
import math
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Sequence

import numpy as np
import yaml

from nao_cpg.progress import tracked
from nao_cpg.stages import (WALKER_GAITS, StageError, load_study_cpg, output_folder, process_pool, trial_seed,
                             walker_params_of)

if TYPE_CHECKING:
    from nao_cpg.sim.terrain import Terrain

GAITS = ("reference", "cpg", *WALKER_GAITS)  # walker: the CPG with the steered walker's feedback
DEFAULT_GAITS = ("reference", "cpg")  # the thesis' two
SUCCESS_M = 1.0  # forward distance of a success (the thesis' 1 m)
REFERENCE_GOAL_M = 1.2  # the reference engine's moveTo: past 1 m, with the ~0.1 m it may fall short by
FEATURE_START_M = (0.2, 0.5)  # where step / incline / rough begin, uniform per trial (m ahead of the start)
#: Sim seconds a trial may take. Both gaits walk ~0.08-0.09 m/s once going (1 m in ~12 s) after a
#: start of ~2-3 s (the engine's moveInit, the CPG player's 1 s move and 2-cycle ramp): ~15 s on
#: flat ground; twice that leaves room for a slower gait uphill. A gait that needs longer fails.
TIMEOUT_S = 30.0
#: Rough ground: ``Terrain.rough_amplitude_m`` is the peak-to-peak height (bumps of ~5 cm, uniform in
#: ±amplitude/2 on a 5 cm grid, bilinearly smoothed). 1 cm, the height of the step the real NAO took
#: "fine" in the thesis: the same obstacle height, now under every step and at any place of the sole.
ROUGH_AMPLITUDE_M = 0.01
HEIGHTFIELD_SIZE_M = 3.0  # the robot walks <= ~1.3 m from the origin; a smaller field is cheaper to build


@dataclass(frozen=True)
class TerrainCase:
    """One ground of the study; ``thesis`` is the real NAO's result on it (None: not tried)."""

    name: str
    kind: str  # nao_cpg.sim.terrain.Terrain kind
    incline_deg: float = 0.0
    step_height_m: float = 0.0
    rough_amplitude_m: float = 0.0
    thesis: str | None = None

    def terrain(self, feature_start_m: float, rough_seed: int) -> "Terrain":
        from nao_cpg.sim.terrain import Terrain
        if self.kind == "flat":
            return Terrain("flat")
        return Terrain(self.kind, incline_deg=self.incline_deg, step_height_m=self.step_height_m,
                       distance_m=feature_start_m, rough_amplitude_m=self.rough_amplitude_m,
                       seed=rough_seed, size_m=HEIGHTFIELD_SIZE_M)


#: The thesis' grounds (its real-NAO results where it reports one).
TERRAINS = (
    TerrainCase("flat", "flat"),
    TerrainCase("step_down_1cm", "step", step_height_m=-0.01, thesis="fine"),
    TerrainCase("incline_up_4", "incline", incline_deg=4.0, thesis="100 %"),
    TerrainCase("incline_down_4", "incline", incline_deg=-4.0, thesis="100 %"),
    TerrainCase("incline_up_6", "incline", incline_deg=6.0, thesis="50 %"),
    TerrainCase("incline_down_6", "incline", incline_deg=-6.0, thesis="50 %"),
    TerrainCase("rough", "rough", rough_amplitude_m=ROUGH_AMPLITUDE_M),
)
TERRAIN_NAMES = tuple(t.name for t in TERRAINS)


def trial_setup(case: TerrainCase, seed: int, k: int) -> dict:
    """Trial ``k``'s seed, feature start (m; None on flat ground) and rough-ground seed."""
    s = trial_seed(seed, case.name, k)
    rng = np.random.default_rng(s)
    start = float(rng.uniform(*FEATURE_START_M))
    rough_seed = int(rng.integers(2**31))
    if case.kind == "flat":
        return dict(seed=s, feature_start_m=None, rough_seed=None)
    return dict(seed=s, feature_start_m=start, rough_seed=rough_seed if case.kind == "rough" else None)


@dataclass
class Trial:
    seed: int
    feature_start_m: float | None  # where the step / incline / rough ground begins (None: flat)
    reached_m: float  # torso forward of its start, along the start heading, at the end (m)
    max_reached_m: float  # the furthest it got
    fell: bool
    sim_s: float  # sim seconds walked (to success, fall, stop or timeout)
    outcome: str  # reached | fell | stopped (the reference engine stood short of 1 m) | timeout
    wall_s: float
    rough_seed: int | None = None

    @property
    def success(self) -> bool:
        return self.outcome == "reached"


@dataclass
class Cell:
    """One gait on one ground."""

    gait: str
    terrain: str
    trials: list = field(default_factory=list)

    @property
    def successes(self) -> int:
        return sum(t.success for t in self.trials)

    @property
    def rate(self) -> float:
        return self.successes / len(self.trials) if self.trials else math.nan


@dataclass
class TerrainStudy:
    output: Path
    gaits: tuple
    terrains: tuple  # names, in table order
    trials: int
    seed: int
    timeout_s: float
    cpg_file: str | None
    cpg_joints: list | None
    cells: dict  # (gait, terrain) -> Cell
    wall_s: float
    simulated: int  # runs actually simulated (flat ground once per gait)
    walker_params: dict | None = None  # the walker_tuned gait's inputs and feedback

    def cell(self, gait: str, terrain: str) -> Cell:
        return self.cells[(gait, terrain)]

    def table_markdown(self) -> str:
        return success_table(self.to_dict())

    def to_dict(self) -> dict:
        results = {}
        for g in self.gaits:
            results[g] = {}
            for name in self.terrains:
                c = self.cell(g, name)
                results[g][name] = dict(trials=len(c.trials), successes=c.successes, rate=c.rate,
                                        runs=[dict(asdict(t), success=t.success) for t in c.trials])
        return dict(trials=self.trials, seed=self.seed, success_m=SUCCESS_M, timeout_s=self.timeout_s,
                    reference_goal_m=REFERENCE_GOAL_M, feature_start_m=list(FEATURE_START_M),
                    rough_amplitude_m=ROUGH_AMPLITUDE_M, cpg_file=self.cpg_file, cpg_joints=self.cpg_joints,
                    gaits=list(self.gaits), terrains=list(self.terrains), walker_params=self.walker_params,
                    thesis={t.name: t.thesis for t in TERRAINS if t.name in self.terrains and t.thesis},
                    wall_s=round(self.wall_s, 2), simulated_runs=self.simulated, results=results)

    def to_yaml(self) -> str:
        return ("# nao_cpg terrain study: success = torso 1 m ahead without a fall (see nao_cpg.stages.terrain)\n"
                + yaml.safe_dump(self.to_dict(), sort_keys=False))


def success_table(study: dict) -> str:
    """A study's success rates (``TerrainStudy.to_dict()``, or terrain.yaml as read back) as a
    markdown table: rows terrains, columns gaits, then the real NAO's result in the thesis."""
    thesis = {t.name: t.thesis for t in TERRAINS}
    gaits, results = study["gaits"], study["results"]
    rows = ["| terrain | " + " | ".join(gaits) + " | real NAO (thesis) |", "|" + "---|" * (len(gaits) + 2)]
    for name in study["terrains"]:
        cols = [f"{c['rate']:.0%} ({c['successes']}/{c['trials']})".replace("%", " %")
                for c in (results[g][name] for g in gaits)]
        rows.append(f"| {name} | " + " | ".join(cols) + f" | {thesis.get(name) or '-'} |")
    return "\n".join(rows) + "\n"


# ---------------------------------------------------------------- one trial (in a worker process)
def run_trial(gait: str, terrain, timeout_s: float = TIMEOUT_S, cpg_doc: dict | None = None,
              walker_params: dict | None = None) -> dict:
    """Walk ``gait`` on ``terrain`` (a ``Terrain``) until 1 m ahead, a fall, the reference engine
    standing again, or ``timeout_s``. ``cpg_doc`` is the CPG file's document (``cpg.state.to_dict``);
    ``walker_params``: the ``walker_tuned`` gait's inputs and feedback (``ga.episode.study_walker``)."""
    from nao_cpg.episode import run
    from nao_cpg.geometry import displacement
    from nao_cpg.sim import NaoSim

    wall0 = time.monotonic()
    sim = NaoSim(terrain=terrain)
    try:
        controller, stopped = _gait_controller(gait, sim, cpg_doc, walker_params)

        def reached_or_stopped(walked) -> str | None:
            if walked.moved.forward_m >= SUCCESS_M:
                return "reached"
            return "stopped" if stopped() else None

        walked = run(sim, controller, int(round(timeout_s * sim.control_hz)), until=reached_or_stopped)
        forward = [displacement(walked.start, pose).forward_m for pose in walked.torso]
        return dict(reached_m=forward[-1] if forward else 0.0, max_reached_m=max([0.0, *forward]),
                    fell=bool(sim.fallen), sim_s=sim.time, outcome=walked.terminated or "timeout",
                    wall_s=time.monotonic() - wall0)
    finally:
        sim.close()


def _gait_controller(gait: str, sim, cpg_doc: dict | None,
                     walker_params: dict | None = None) -> tuple[Any, Callable[[], bool]]:
    """The controller of ``gait`` on ``sim`` (started as the module doc says) and whether it has stopped
    walking (only the reference engine stops by itself)."""
    if gait == "reference":
        from nao_cpg.walk import WalkEngine, WalkParameters
        engine = WalkEngine(WalkParameters(arm_swing=True), control_hz=sim.control_hz)
        engine.move_to(REFERENCE_GOAL_M, 0.0, 0.0)
        return engine, lambda: not engine.walking
    if gait == "cpg":
        from nao_cpg.cpg.player import CpgPlayer
        from nao_cpg.cpg.state import from_dict
        from nao_cpg.episode import StepController
        net = from_dict(cpg_doc, "the CPG file")
        player = CpgPlayer.from_sim(net, sim)
        return StepController(list(net.joints), player.dt, player.step), lambda: False
    if gait in WALKER_GAITS:
        from nao_cpg.cpg.state import from_dict
        from nao_cpg.episode import walker_on
        from nao_cpg.ga.episode import study_walker
        feedback, drive = study_walker(walker_params if gait == "walker_tuned" else None)
        return walker_on(sim, from_dict(cpg_doc, "the CPG file"), feedback, start=drive)[0], lambda: False
    raise ValueError(f"unknown gait {gait!r}; choose from {', '.join(GAITS)}")


# ---------------------------------------------------------------- the study
def run_terrain_study(output: str | Path, trials: int = 3, gaits: Sequence[str] = DEFAULT_GAITS,
                      cpg_file: str | Path | None = None, seed: int = 0, workers: int | None = None,
                      timeout_s: float = TIMEOUT_S, terrains: Sequence[str] = TERRAIN_NAMES,
                      log: Callable[[str], Any] = print, walker_params: dict | None = None) -> TerrainStudy:
    """Walk every gait ``trials`` times on every terrain (see the module doc); writes
    ``<output>/terrain.yaml`` and returns the study. ``terrains``: names from ``TERRAIN_NAMES`` (all);
    ``walker_params``: the ``walker_tuned`` gait's inputs and feedback (a tuned walker's best.yaml parameters)."""
    wall0 = time.monotonic()
    out = output_folder(output)
    gaits, terrains, trials = _check_study_args(gaits, terrains, trials, timeout_s)
    walker_params = walker_params_of(gaits, walker_params)
    cpg_path, cpg_doc, cpg_joints = _study_cpg(out, cpg_file, log) if {"cpg", *WALKER_GAITS} & set(gaits) \
        else (None, None, None)
    plan, jobs = _plan(gaits, terrains, trials, seed)
    workers = max(1, min(int(workers or os.cpu_count() or 1), len(jobs)))
    log(f"[terrain] {len(plan)} trials ({len(jobs)} to simulate) of {', '.join(gaits)} on {', '.join(terrains)}, "
        f"{workers} processes, up to {timeout_s:g} s of sim time each")
    results = _simulate(jobs, workers, timeout_s, cpg_doc, log, walker_params)
    cells = {(g, name): Cell(g, name) for g in gaits for name in terrains}
    for g, name, setup, key in plan:
        cells[(g, name)].trials.append(Trial(seed=setup["seed"], feature_start_m=setup["feature_start_m"],
                                             rough_seed=setup["rough_seed"], **results[key]))
    study = TerrainStudy(output=out, gaits=gaits, terrains=terrains, trials=trials, seed=int(seed),
                         timeout_s=float(timeout_s), cpg_file=str(cpg_path) if cpg_path else None,
                         cpg_joints=cpg_joints, cells=cells, wall_s=time.monotonic() - wall0,
                         simulated=len(jobs), walker_params=walker_params)
    (out / "terrain.yaml").write_text(study.to_yaml())
    log(f"[terrain] {study.wall_s:.0f} s wall; {out / 'terrain.yaml'}\n" + study.table_markdown())
    return study


def _check_study_args(gaits: Sequence[str], terrains: Sequence[str], trials: int,
                      timeout_s: float) -> tuple[tuple, tuple, int]:
    """The gaits and terrains as tuples and ``trials`` as an int; StageError naming a bad argument."""
    gaits, terrains = tuple(gaits), tuple(terrains)
    if not gaits or any(g not in GAITS for g in gaits) or len(set(gaits)) != len(gaits):
        raise StageError(f"gaits must be distinct names from {', '.join(GAITS)}, got {list(gaits)}")
    unknown = [t for t in terrains if t not in TERRAIN_NAMES]
    if not terrains or unknown or len(set(terrains)) != len(terrains):
        raise StageError(f"terrains must be distinct names from {', '.join(TERRAIN_NAMES)}, got {list(terrains)}")
    if int(trials) != trials or trials < 1:
        raise StageError(f"trials must be a positive integer, got {trials}")
    if not timeout_s > 0:
        raise StageError(f"timeout_s must be > 0, got {timeout_s}")
    return gaits, terrains, int(trials)


def _study_cpg(out: Path, cpg_file: str | Path | None, log: Callable[[str], Any]) -> tuple[Path, dict, list]:
    """The CPG the ``cpg`` gait walks: its path, document (what the workers rebuild it from) and joints."""
    from nao_cpg.cpg.state import to_dict

    cpg_path, net = load_study_cpg(out, cpg_file)
    cpg_doc, cpg_joints = to_dict(net), list(net.joints)
    log(f"[terrain] cpg: {cpg_path} ({len(cpg_joints)} joints: {', '.join(cpg_joints)})")
    return cpg_path, cpg_doc, cpg_joints


def _plan(gaits: tuple, terrains: tuple, trials: int, seed: int) -> tuple[list, dict]:
    """Every (gait, terrain name, trial setup, job key) in table order, and the distinct jobs to
    simulate, keyed (gait, Terrain): identical runs (flat ground) are simulated once."""
    by_name = {t.name: t for t in TERRAINS}
    plan, jobs = [], {}
    for g in gaits:
        for name in terrains:
            case = by_name[name]
            for k in range(trials):
                setup = trial_setup(case, seed, k)
                ground = case.terrain(setup["feature_start_m"] or 0.0, setup["rough_seed"] or 0)
                key = (g, ground)
                jobs.setdefault(key, None)
                plan.append((g, name, setup, key))
    return plan, jobs


def _simulate(jobs: dict, workers: int, timeout_s: float, cpg_doc: dict | None,
              log: Callable[[str], Any], walker_params: dict | None = None) -> dict:
    """Run every job's trial in ``workers`` processes; (gait, Terrain) -> ``run_trial``'s result."""
    results = {}
    with process_pool(workers) as pool:
        futures = {pool.submit(run_trial, g, ground, timeout_s, None if g == "reference" else cpg_doc,
                               walker_params): (g, ground) for g, ground in jobs}
        for fut in tracked(concurrent.futures.as_completed(futures), len(futures), "terrain trials"):
            key = futures[fut]
            try:
                results[key] = fut.result()
            except Exception as exc:  # a worker's error: name the run
                raise StageError(f"terrain trial {key[0]} on {key[1]} failed: {exc!r}") from exc
            r = results[key]
            log(f"[terrain] {key[0]:9s} {key[1].kind:7s} {_describe(key[1])}: {r['outcome']} at "
                f"{r['reached_m']:.2f} m after {r['sim_s']:.1f} s ({r['wall_s']:.0f} s wall)")
    return results


def _describe(t) -> str:
    if t.kind == "flat":
        return ""
    what = {"incline": f"{t.incline_deg:+g} deg", "step": f"{t.step_height_m * 100:+g} cm",
            "rough": f"{t.rough_amplitude_m * 100:g} cm seed {t.seed}"}[t.kind]
    return f"{what} from {t.distance_m:.2f} m"
