"""``nao-cpg calibrate``: the CPG walker measures how fast it walks and turns for each swing amplitude
(walks in parallel processes, the library directly, no ROS), fits the map from cmd_vel to its
inputs (``nao_cpg.cpg.calibration``) and stores it in the model file, where cpg_node reads it.

Also what a scripted walk of the walker uses: ``drive_walk`` walks a network with given inputs from
StandInit in an in-process sim.
"""
from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from nao_cpg.progress import tracked
from nao_cpg.stages import StageError, load_study_cpg, output_folder, process_pool

SAGITTAL = (0.3, 0.5, 0.7, 0.9, 1.1, 1.3, 1.5)
TURN = 0.25  # rad of LHipYawPitch: ~0.35 rad/s, where the turn rate still grows with it (docs/cpg.md)
SECONDS = 16.0
STEADY_S = 8.0    # the speeds are measured over the last STEADY_S of each walk
BODY_TAU = 4.0    # 1/s, the body rhythm's pull the walker runs with


@dataclass(frozen=True)
class DriveWalk:
    """One walk with fixed inputs: ``vx`` the forward speed (m/s) and ``wz`` the turn rate (rad/s) over
    its last ``STEADY_S`` (NaN if it fell before), ``fell``, and the torso path (x, y, yaw) per tick."""
    vx: float
    wz: float
    fell: bool
    path: np.ndarray


def senses(sim):
    """What the walker reads from an in-process sim this tick (``nao_cpg.cpg.walker.Senses``)."""
    from nao_cpg.cpg.walker import Senses
    from nao_cpg.geometry import yaw_of_quaternion
    imu = sim.imu()
    return Senses(yaw_of_quaternion(*(float(v) for v in imu.orientation)), imu.angular_velocity, sim.fsr())


def walker_on(sim, net, feedback):
    """(controller, walker): the CPG walker of ``net`` (copied) with ``feedback`` (a ``Feedback``) on an
    in-process ``sim``, from its measured posture, fed the sim's senses each tick."""
    from nao_cpg.cpg.walker import Walker
    from nao_cpg.episode import StepController
    q = dict(zip(sim.joint_names, sim.joint_state()[0]))
    walker = Walker(net, [q[j] for j in net.joints], 1.0 / sim.control_hz,
                    feedback, hip_yaw_pitch=q["LHipYawPitch"])
    return StepController(walker.names, walker.dt, lambda: walker.step(senses(sim))), walker


def drive_walk(net, drive, seconds: float = SECONDS, feedback=None, schedule=None, wz: float = 0.0,
               before_tick=None) -> DriveWalk:
    """Walk ``net`` (a learned HopfCpg, copied) for ``seconds`` from StandInit with the inputs ``drive``
    (ramped in as the gait starts) and ``feedback`` (a ``Feedback``; default: the body rhythm alone).
    ``schedule``: [(sim s, Drive)] changes of the inputs during the walk; ``wz``: the turn rate the
    heading hold tracks (rad/s); ``before_tick(sim, k)`` runs before each tick (a push)."""
    from nao_cpg.cpg.walker import Feedback
    from nao_cpg.episode import StepController, run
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
    k = int(np.searchsorted(t - t[0], seconds - STEADY_S))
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


def _walk_task(spec: tuple[float, float, float]) -> DriveWalk:
    from nao_cpg.cpg.drive import Drive
    sagittal, turn, seconds = spec
    return drive_walk(_NET["net"], Drive(sagittal=sagittal, turn=turn), seconds)


def run_calibration(output: str | Path, cpg_file: str | Path | None = None, sagittal: Sequence[float] = SAGITTAL,
                    turn: float = TURN, seconds: float = SECONDS, workers: int | None = None,
                    log: Callable[[str], Any] = print):
    """Walk every amplitude of ``sagittal`` straight and turning either way (the turn input ±``turn``),
    fit the calibration and save it
    into the model file (``cpg_file``, default <output>/cpg_tuned.yaml, else cpg.yaml); returns it."""
    from nao_cpg import cpg
    from nao_cpg.cpg.calibration import fit

    output_folder(output)
    if not seconds > STEADY_S:
        raise StageError(f"--seconds must be > {STEADY_S:g} (the speeds are measured over the last {STEADY_S:g} s)")
    path, net = load_study_cpg(output, cpg_file)
    specs = [(float(s), t, float(seconds)) for s in sagittal for t in (0.0, float(turn), -float(turn))]
    workers = max(1, min(int(workers or os.cpu_count() or 1), len(specs)))
    amplitudes = ", ".join(f"{s:g}" for s in sagittal)
    log(f"[calibrate] {path}: {len(specs)} walks of {seconds:g} s (sagittal swing {amplitudes}; turn 0 and "
        f"±{turn:g}) on {workers} worker(s)")
    wall0 = time.monotonic()
    with process_pool(workers, _init_worker, (cpg.to_dict(net),)) as pool:
        walks = list(tracked(pool.map(_walk_task, specs), len(specs), "calibration walks"))
    straight, left, right = walks[0::3], walks[1::3], walks[2::3]
    for s, a, b, c in zip(sagittal, straight, left, right):
        log(f"[calibrate] sagittal {s:4.2f}: straight {_speed(a)}; turn {turn:g}: {_speed(b)}; "
            f"turn {-turn:g}: {_speed(c)}")
    ok = [k for k, walked in enumerate(zip(straight, left, right)) if not any(w.fell for w in walked)]
    if len(ok) < 2:
        raise StageError(f"the walker fell at all but {len(ok)} of the amplitudes: nothing to calibrate")
    calibration = fit([sagittal[k] for k in ok], [straight[k].vx for k in ok],
                      [left[k].wz - straight[k].wz for k in ok], [right[k].wz - straight[k].wz for k in ok],
                      turn, seconds)
    net.calibration = calibration.as_dict()
    cpg.save(net, path)
    low, high = calibration.vx_range
    log(f"[calibrate] vx {low:.3f}-{high:.3f} m/s, |wz| up to {calibration.wz_max(0.5 * (low + high)):.3f} rad/s "
        f"at {0.5 * (low + high):.3f} m/s; saved into {path} ({time.monotonic() - wall0:.0f} s wall)")
    return calibration


def _speed(w: DriveWalk) -> str:
    return "fell" if w.fell else f"vx {w.vx:.3f} m/s, wz {w.wz:+.3f} rad/s"
