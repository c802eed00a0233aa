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

from nao_cpg.stages import StageError, load_study_cpg, output_folder, process_pool

SAGITTAL = (0.3, 0.5, 0.7, 0.9, 1.1, 1.3, 1.5)
TURN = 0.3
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


def drive_walk(net, drive, seconds: float = SECONDS, body_tau: float = BODY_TAU, schedule=None,
               heading=None, wz: float = 0.0) -> DriveWalk:
    """Walk ``net`` (a learned HopfCpg, copied) for ``seconds`` from StandInit with the inputs ``drive``
    (ramped in as the gait starts). ``schedule``: [(sim s, Drive)] changes of the inputs during the walk;
    ``heading``: a ``HeadingHold`` steering the turn input so that the IMU yaw turns at ``wz`` (rad/s)."""
    from nao_cpg.cpg.drive import DriveFilter
    from nao_cpg.cpg.player import CpgPlayer
    from nao_cpg.episode import StepController, run
    from nao_cpg.geometry import yaw_of_quaternion
    from nao_cpg.sim import NaoSim

    walker = net.copy()
    walker.body_tau = body_tau
    changes = sorted(schedule or [], key=lambda c: c[0])
    with NaoSim() as sim:
        player = CpgPlayer.from_sim(walker, sim)
        filt = DriveFilter(1.0 / net.fundamental_hz)
        filt.target = drive

        def step():
            while changes and player.time >= changes[0][0]:
                filt.target = changes.pop(0)[1]
            if player.time >= player.move_s:
                correction = 0.0
                if heading is not None:
                    yaw = yaw_of_quaternion(*(float(v) for v in sim.imu().orientation))
                    correction = heading.update(yaw, wz, player.dt)
                filt.step(player.cpg, player.dt, correction)
            return player.step()
        walked = run(sim, StepController(walker.joints, player.dt, step), int(round(seconds * sim.control_hz)))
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
    """Walk every amplitude of ``sagittal`` straight and with ``turn``, fit the calibration and save it
    into the model file (``cpg_file``, default <output>/cpg_tuned.yaml, else cpg.yaml); returns it."""
    from nao_cpg import cpg
    from nao_cpg.cpg.calibration import fit

    output_folder(output)
    if not seconds > STEADY_S:
        raise StageError(f"--seconds must be > {STEADY_S:g} (the speeds are measured over the last {STEADY_S:g} s)")
    path, net = load_study_cpg(output, cpg_file)
    specs = [(float(s), t, float(seconds)) for s in sagittal for t in (0.0, float(turn))]
    workers = max(1, min(int(workers or os.cpu_count() or 1), len(specs)))
    amplitudes = ", ".join(f"{s:g}" for s in sagittal)
    log(f"[calibrate] {path}: {len(specs)} walks of {seconds:g} s (sagittal swing {amplitudes}; turn 0 and "
        f"{turn:g}) on {workers} worker(s)")
    wall0 = time.monotonic()
    with process_pool(workers, _init_worker, (cpg.to_dict(net),)) as pool:
        walks = list(pool.map(_walk_task, specs))
    straight, turning = walks[0::2], walks[1::2]
    for s, a, b in zip(sagittal, straight, turning):
        log(f"[calibrate] sagittal {s:4.2f}: straight {_speed(a)}, turn {turn:g}: {_speed(b)}")
    ok = [k for k, (a, b) in enumerate(zip(straight, turning)) if not (a.fell or b.fell)]
    if len(ok) < 2:
        raise StageError(f"the walker fell at all but {len(ok)} of the amplitudes: nothing to calibrate")
    calibration = fit([sagittal[k] for k in ok], [straight[k].vx for k in ok],
                      [turning[k].wz - straight[k].wz for k in ok], turn, seconds)
    net.calibration = calibration.as_dict()
    cpg.save(net, path)
    low, high = calibration.vx_range
    log(f"[calibrate] vx {low:.3f}-{high:.3f} m/s, |wz| up to {calibration.wz_max(0.5 * (low + high)):.3f} rad/s "
        f"at {0.5 * (low + high):.3f} m/s; saved into {path} ({time.monotonic() - wall0:.0f} s wall)")
    return calibration


def _speed(w: DriveWalk) -> str:
    return "fell" if w.fell else f"vx {w.vx:.3f} m/s, wz {w.wz:+.3f} rad/s"
