"""``nao-cpg calibrate``: the CPG walker measures how fast it walks and turns at each key of a line
through its inputs (walks in parallel processes, the library directly, no ROS), fits the map from
cmd_vel to its inputs (``nao_cpg.cpg.calibration``) and stores it in the model file, where cpg_node
reads it. The line (``line``): the learned gait with its sagittal swing shortened, then from the
learned gait towards ``FAST``. The walks run with the steered walker's body rhythm and balance reflex
(``STEERED``; its heading hold, which would fight the turn input, off).

Also what a scripted walk of the walker uses: ``drive_walk`` walks a network with given inputs from
StandInit in an in-process sim.
"""
from __future__ import annotations

import math
import os
import time
from dataclasses import astuple, dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Sequence

import numpy as np

from nao_cpg.progress import tracked
from nao_cpg.stages import StageError, load_study_cpg, output_folder, process_pool

if TYPE_CHECKING:  # the CLI builds its parser from this module: no CPG (numba) at import
    from nao_cpg.cpg.drive import Drive

SAGITTAL = (0.3, 0.5, 0.7, 0.9)  # the slow part of the line: the learned gait's swing shortened
TOWARDS_FAST = (0.0, 0.25, 0.5, 0.75, 1.0)  # the fast part: fractions of the way to FAST
#: the fastest walk of a robust CMA-ES search over the inputs and the ankle reflex's gain, on the
#: network learned from the shipped walk: ~0.15 m/s for a minute where the learned gait walks 0.09
#: (docs/cpg.md, "The fast gait"); balance 0.32 is balance_pitch 0.016 of STEERED's 0.05
FAST = {"cadence": 1.344, "sagittal": 1.166, "lateral": 1.137, "lean_rad": -0.026, "width_rad": 0.055, "balance": 0.32}
TURN = 0.3  # rad of LHipYawPitch: ~0.3-0.45 rad/s, where the turn rate still grows with it (docs/cpg.md)
SECONDS = 30.0
STEADY_S = 8.0    # a walk's speeds are measured over its last STEADY_S (a calibration walk's: see steady_s)
SETTLE_S = 10.0   # a calibration walk's speeds leave out its first SETTLE_S (a fast gait settles slowly)
BODY_TAU = 4.0    # 1/s, the body rhythm's pull the walker runs with


def calibration_feedback():
    """The feedback the calibration walks with: the steered walker's, its heading hold off."""
    from nao_cpg.cpg.walker import STEERED, Feedback
    return Feedback(body_tau=STEERED.body_tau, balance_pitch=STEERED.balance_pitch)


def line(sagittal: Sequence[float] = SAGITTAL, towards_fast: Sequence[float] = TOWARDS_FAST,
         fast: dict | None = None) -> tuple[Drive, ...]:
    """The keys of the calibration's line: the learned gait at each ``sagittal`` swing, then the
    inputs ``t`` of the way from the learned gait (``Drive()``) to ``fast`` (inputs by name, default
    ``FAST``), for each ``t`` of ``towards_fast``."""
    from nao_cpg.cpg.drive import Drive
    a, b = np.array(astuple(Drive())), np.array(astuple(Drive(**(FAST if fast is None else fast))))
    return tuple(Drive(sagittal=float(s)) for s in sagittal) + tuple(Drive(*((1 - float(t)) * a + float(t) * b))
                                                                      for t in towards_fast)


@dataclass(frozen=True)
class DriveWalk:
    """One walk with fixed inputs: ``vx`` the forward speed (m/s) and ``wz`` the turn rate (rad/s) over
    its last ``STEADY_S`` (NaN if it fell before), ``fell``, and the torso path (x, y, yaw) per tick."""
    vx: float
    wz: float
    fell: bool
    path: np.ndarray


def drive_walk(net, drive, seconds: float = SECONDS, feedback=None, schedule=None, wz: float = 0.0,
               before_tick=None, steady_s: float = STEADY_S) -> DriveWalk:
    """Walk ``net`` (a learned HopfCpg, copied) for ``seconds`` from StandInit with the inputs ``drive``
    (ramped in as the gait starts) and ``feedback`` (a ``Feedback``; default: the body rhythm alone).
    ``schedule``: [(sim s, Drive)] changes of the inputs during the walk; ``wz``: the turn rate the
    heading hold tracks (rad/s); ``before_tick(sim, k)`` runs before each tick (a push)."""
    from nao_cpg.cpg.walker import Feedback
    from nao_cpg.episode import StepController, run, walker_on
    from nao_cpg.sim import NaoSim

    changes = sorted(schedule or [], key=lambda c: c[0])
    with NaoSim() as sim:
        controller, walker = walker_on(sim, net, Feedback(body_tau=BODY_TAU) if feedback is None else feedback)
        walker.target, walker.wz = drive, wz

        def step():
            while changes and walker.player.time >= changes[0][0]:
                walker.target = changes.pop(0)[1]
            return controller.step()
        walked = run(sim, StepController(walker.names, walker.dt, step), int(round(seconds * sim.control_hz)),
                     before_tick=None if before_tick is None else (lambda k: before_tick(sim, k)))
    t, pose, _ = walked.arrays()
    k = int(np.searchsorted(t - t[0], seconds - steady_s))
    if walked.fell or k >= len(t) - 1:
        return DriveWalk(math.nan, math.nan, walked.fell, pose)
    dt = t[-1] - t[k]
    yaw = np.unwrap(pose[:, 2])
    heading = math.atan2(pose[-1, 1] - pose[k, 1], pose[-1, 0] - pose[k, 0])
    along = math.hypot(*(pose[-1, :2] - pose[k, :2])) * math.cos(heading - 0.5 * (yaw[-1] + yaw[k]))
    return DriveWalk(along / dt, float(yaw[-1] - yaw[k]) / dt, False, pose)


_NET: dict = {}


def _init_worker(doc: dict) -> None:
    from nao_cpg import cpg
    _NET["net"] = cpg.from_dict(doc)


def steady_s(seconds: float) -> float:
    """Over how much of its end a calibration walk of ``seconds`` is measured."""
    return max(STEADY_S, seconds - SETTLE_S)


def _walk_task(spec: tuple[Drive, float, float]) -> DriveWalk:
    key, turn, seconds = spec
    return drive_walk(_NET["net"], replace(key, turn=turn), seconds, calibration_feedback(), steady_s=steady_s(seconds))


def run_calibration(output: str | Path, cpg_file: str | Path | None = None, keys: Sequence[Drive] | None = None,
                    turn: float = TURN, seconds: float = SECONDS, workers: int | None = None,
                    log: Callable[[str], Any] = print):
    """Walk every key of ``keys`` (default ``line()``) straight and turning either way (the turn input
    ±``turn``; where a turning walk falls, both again at half of it, then at a quarter), fit the
    calibration and save it
    into the model file (``cpg_file``, default <output>/cpg_tuned.yaml, else cpg.yaml); returns it."""
    from nao_cpg import cpg
    from nao_cpg.cpg.calibration import fit

    output_folder(output)
    if not seconds > STEADY_S:
        raise StageError(f"--seconds must be > {STEADY_S:g} (the speeds are measured over the last {STEADY_S:g} s)")
    keys = line() if keys is None else tuple(keys)
    path, net = load_study_cpg(output, cpg_file)
    specs = [(key, t, float(seconds)) for key in keys for t in (0.0, float(turn), -float(turn))]
    workers = max(1, min(int(workers or os.cpu_count() or 1), len(specs)))
    log(f"[calibrate] {path}: {len(specs)} walks of {seconds:g} s ({len(keys)} keys; turn 0 and ±{turn:g}) "
        f"on {workers} worker(s)")
    wall0 = time.monotonic()
    turns = [float(turn)] * len(keys)
    with process_pool(workers, _init_worker, (cpg.to_dict(net),)) as pool:
        walks = list(tracked(pool.map(_walk_task, specs), len(specs), "calibration walks"))
        straight, left, right = walks[0::3], walks[1::3], walks[2::3]
        for smaller in (turn / 2, turn / 4):
            again = [k for k in range(len(keys)) if not straight[k].fell and (left[k].fell or right[k].fell)]
            if not again:
                break
            log(f"[calibrate] {len(again)} key(s) fell turning: turning again at ±{smaller:g}")
            specs = [(keys[k], t, float(seconds)) for k in again for t in (smaller, -smaller)]
            walks = list(tracked(pool.map(_walk_task, specs), len(specs), "calibration walks"))
            for k, a, b in zip(again, walks[0::2], walks[1::2]):
                left[k], right[k], turns[k] = a, b, smaller
    for key, a, b, c, t in zip(keys, straight, left, right, turns):
        log(f"[calibrate] {_key(key)}: straight {_speed(a)}; turn {t:g}: {_speed(b)}; turn {-t:g}: {_speed(c)}")
    if any(w.fell for w in (straight[0], left[0], right[0])):
        raise StageError(f"the walker fell at the line's first key ({_key(keys[0])}): nothing to calibrate")
    try:
        calibration = fit(keys, [w.vx for w in straight], [a.wz - s.wz for a, s in zip(left, straight)],
                          [b.wz - s.wz for b, s in zip(right, straight)], turns, seconds)
    except ValueError as exc:  # fewer than two keys before a fall or a slower walk
        raise StageError(f"no line to calibrate along: {exc}") from None
    if len(calibration.keys) < len(keys):
        log(f"[calibrate] the line ends at {_key(calibration.keys[-1])}: the next key fell or walked no faster")
    net.calibration = calibration.as_dict()
    cpg.save(net, path)
    low, high = calibration.vx_range
    log(f"[calibrate] vx {low:.3f}-{high:.3f} m/s, |wz| up to {calibration.wz_max(0.5 * (low + high)):.3f} rad/s "
        f"at {0.5 * (low + high):.3f} m/s; saved into {path} ({time.monotonic() - wall0:.0f} s wall)")
    return calibration


def _key(key: Drive) -> str:
    neutral = type(key)()
    return ", ".join(f"{n} {getattr(key, n):g}" for n in ("cadence", "sagittal", "lateral", "lean_rad", "width_rad",
                                                          "balance") if getattr(key, n) != getattr(neutral, n)) \
        or "the learned gait"


def _speed(w: DriveWalk) -> str:
    return "fell" if w.fell else f"vx {w.vx:.3f} m/s, wz {w.wz:+.3f} rad/s"
