"""The teaching signal Pteach of each joint (thesis ch. 4.1-4.2): the steady gait cycles of a
recorded walk, read from its bag.

Two sources, both in the bag the ``record`` stage writes:

- ``joint_trajectory`` (default): the commands the reference walk sent, each at the sim time of the
  state it answered. A CPG that reproduces them and answers the sim's states the same way sends what
  the walk sent.
- ``joint_states``: the measured angles, as the thesis taught its CPG. They lag the commands
  (servo lag, sag under load), so replayed as commands they walk less far than the walk did.

Only whole steady cycles are kept (``nao_cpg.bag.steady_cycles``: the start and stop of the walk
dropped), so the signal can be looped periodically for as long as learning runs.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from nao_cpg import bag
from nao_cpg.model import WALK_JOINTS

from .network import HopfCpg, reproduce

SOURCES = ("joint_trajectory", "joint_states")


@dataclass(frozen=True)
class TeachingSignal:
    """``q`` (T, J) on the uniform grid ``t`` (T,), whole steady cycles of ``period_s`` from ``t[0]``
    to ``t[0] + cycles * period_s`` (exclusive), for ``joints``. ``t`` counts seconds from the first
    sample the bag holds of the source, at bag time ``t0`` [s]: the same walk recorded at another sim
    time gives the same signal, bit for bit."""
    t: np.ndarray
    q: np.ndarray
    joints: tuple[str, ...]
    period_s: float
    cycles: int
    source: str
    bag: str
    t0: float = 0.0

    @property
    def dt(self) -> float:
        return float(self.t[1] - self.t[0])

    @property
    def fundamental_hz(self) -> float:
        return 1.0 / self.period_s

    def reproduction_rms(self, net: HopfCpg, cycles: float = 10.0) -> np.ndarray:
        """(J,) RMS (rad) of ``net``'s reproduction (F = 0, run on a copy) against this signal looped from
        q[0], over ``cycles`` gait periods; straight after ``learn`` the network is at the phase of q[0]."""
        t, Q = reproduce(net.copy(), cycles * self.period_s, self.dt)
        return np.sqrt(np.mean((Q - self.q[np.arange(len(t)) % len(self.q)]) ** 2, axis=0))


def _commanded(path: Path, joints: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """(t, q): every recorded non-empty command's first point for ``joints``, at its sim time."""
    rows, times = [], []
    for c in bag.commands(path):
        if not c.points:
            continue
        index = {n: k for k, n in enumerate(c.names)}
        if not all(j in index for j in joints):
            continue
        rows.append([c.points[0][1][index[j]] for j in joints])
        times.append(c.t)
    if len(rows) < 2:
        names = sorted({n for c in bag.commands(path) for n in c.names})
        missing = [j for j in joints if j not in names]
        why = f"none names {missing}" if missing else "fewer than two"
        raise bag.BagError(f"bag {path}: no joint_trajectory commands to teach from ({why})")
    return np.array(times), np.array(rows)


def teaching_signal(bag_path: str | Path, joints=WALK_JOINTS, source: str = "joint_trajectory",
                    rate_hz: float = 100.0, min_cycles: int = 4, reference: str = "LHipPitch") -> TeachingSignal:
    """Pteach for ``joints`` from the walk recorded in ``bag_path`` (see the module doc); BagError
    (a ValueError) naming the problem for a bag that is missing, foreign, lacks a joint or holds fewer
    than ``min_cycles`` whole steady cycles."""
    if source not in SOURCES:
        raise ValueError(f"source must be one of {', '.join(SOURCES)}, got {source!r}")
    joints = tuple(joints)
    if not joints:
        raise ValueError("no joints to teach")
    path = Path(bag_path)
    if source == "joint_states":
        states = bag.joint_states(path)
        missing = [j for j in joints if j not in states.names]
        if missing:
            raise bag.BagError(f"bag {path}: joint_states has no joint(s) {missing}")
        t_raw, q_raw = states.t, states.select(joints)
    else:
        t_raw, q_raw = _commanded(path, joints)
    t0 = float(t_raw[0])
    # whole nanoseconds from the first sample: the stamps are integer ns, so this undoes the rounding
    # of sec + nanosec * 1e-9 at a large sim time
    t_rel = np.round((t_raw - t0) * 1e9) * 1e-9
    t, q = bag.resample(t_rel, q_raw, rate_hz)
    ref = joints.index(reference) if reference in joints else 0
    try:
        walk = bag.steady_cycles(t, q, reference=ref, min_cycles=min_cycles)
    except ValueError as exc:
        raise bag.BagError(f"bag {path}: {exc}") from None
    n = int(round(walk.cycles.count * walk.period_s * rate_hz))
    t_grid = walk.t_start + np.arange(n) / rate_hz
    q_grid = np.column_stack([np.interp(t_grid, t, q[:, j]) for j in range(len(joints))])
    return TeachingSignal(t_grid, q_grid, joints, walk.period_s, walk.cycles.count, source, str(path), t0)
