"""The GA's walking episode in one process (no ROS): the same steps ga_node's workers take over ROS
(reset, learn with the genes, start from the reset posture, walk until ``episode_s`` or a fall),
with NaoSim and the CPG library called directly; experiment 3's (``run_walker_episode``) walks a
network learned once with the CPG walker's inputs and feedback instead. For benchmarks (what ROS costs) and for tests.
One difference: over ROS a command answers the state of tick k and acts from tick k + 1 (lockstep);
here it acts at once, so the distances differ a little.
"""
from __future__ import annotations

import dataclasses
import time

from nao_cpg import cpg
from nao_cpg.cpg.drive import RANGES, Drive
from nao_cpg.cpg.player import CpgPlayer
from nao_cpg.cpg.teach import TeachingSignal
from nao_cpg.cpg.walker import Feedback
from nao_cpg.episode import StepController, run, torso_pose, walker_on
from nao_cpg.sim import NaoSim

from .conditions import PUSH_S, Condition
from .objectives import EpisodeResult


def run_episode(sim: NaoSim, signal: TeachingSignal, genes: dict, episode_s: float = 20.0,
                max_learning_s: float = 150.0, condition: Condition | None = None) -> EpisodeResult:
    """Learn ``signal`` with the CpgParameters ``genes`` (at most ``max_learning_s``), reset ``sim`` and
    walk the CPG from the reset posture until ``episode_s`` of sim time have passed (within 1e-9 s)
    or it falls; under ``condition`` (its terrain, its push), if given."""
    wall0 = time.monotonic()
    try:
        net, _ = cpg.learn(signal.t, signal.q, cpg.CpgParameters(**genes), fundamental_hz=signal.fundamental_hz,
                           joints=signal.joints, stop=cpg.StopRule(max_time_s=max_learning_s), source=signal.bag)
    except cpg.CpgDiverged as exc:
        return EpisodeResult(float("nan"), wall_s=time.monotonic() - wall0, extra={"failed": str(exc)[:300]})
    _reset(sim, condition)
    player = CpgPlayer.from_sim(net, sim)
    return _walk(sim, StepController(signal.joints, player.dt, player.step), episode_s, wall0, condition)


def walker_inputs(genes: dict, fixed: dict | None = None) -> tuple[Drive, Feedback]:
    """Experiment 3's ``genes`` with the episode's ``fixed`` cpg_node parameters, as the walker's
    inputs and its feedback (the parameters' names are the fields'; the others are not the walker's)."""
    values = {**(fixed or {}), **genes}
    feedback = {f.name for f in dataclasses.fields(Feedback)}
    return (Drive(**{k: float(v) for k, v in values.items() if k in RANGES}),
            Feedback(**{k: float(v) for k, v in values.items() if k in feedback}))


def study_walker(params: dict | None = None) -> tuple[Feedback, Drive | None]:
    """(feedback, inputs) the studies' ``walker`` gait walks with: ``STEERED`` at the learned gait, or the
    inputs and feedback of ``params`` (an experiment-3 best.yaml's cpg_node parameters), over STEERED's."""
    from nao_cpg.cpg.walker import STEERED
    if not params:
        return STEERED, None
    drive, feedback = walker_inputs({**dataclasses.asdict(STEERED), **params})
    return feedback, drive


def run_walker_episode(sim: NaoSim, net: cpg.HopfCpg, genes: dict, episode_s: float = 20.0,
                       fixed: dict | None = None, condition: Condition | None = None) -> EpisodeResult:
    """Experiment 3's episode: ``sim`` reset, the CPG walker of ``net`` (learned once for the run) from
    the reset posture with the inputs and feedback of ``genes`` and ``fixed`` (``walker_inputs``),
    until ``episode_s`` of sim time or a fall; under ``condition``, if given."""
    wall0 = time.monotonic()
    drive, feedback = walker_inputs(genes, fixed)
    _reset(sim, condition)
    controller, _ = walker_on(sim, net, feedback, start=drive)
    return _walk(sim, controller, episode_s, wall0, condition)


def _reset(sim: NaoSim, condition: Condition | None) -> None:
    terrain = condition.sim_terrain if condition is not None else sim.terrain
    if terrain != sim.terrain:
        sim.set_terrain(terrain)  # the world built afresh: a sim made with the terrain, bit for bit
    else:
        sim.reset()


def _walk(sim: NaoSim, controller, episode_s: float, wall0: float, condition: Condition | None = None) -> EpisodeResult:
    t0 = sim.time
    push_tick = round(condition.push_at_s * sim.control_hz) if condition is not None and condition.push_ns else None

    def time_is_up(_) -> str | None:
        return "time" if sim.time - t0 >= episode_s - 1e-9 else None

    def push(k: int) -> None:
        if k == push_tick:
            sim.push(condition.push_force(torso_pose(sim)[2]), PUSH_S)

    walked = run(sim, controller, None, until=time_is_up, support_margin=True, before_tick=push)
    moved = walked.moved
    return EpisodeResult(
        distance_m=moved.distance_m, forward_m=moved.forward_m, lateral_m=moved.lateral_m,
        heading_change_rad=moved.heading_change_rad, fell=walked.fell, duration_s=walked.duration_s,
        cop_margin_m=walked.min_support_margin_m, wall_s=time.monotonic() - wall0)
