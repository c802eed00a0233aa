"""Learning a whole periodic teaching signal (eqs. 3.21-3.25): ``learn`` loops the signal through the
network until ``StopRule`` says it has converged, and keeps what happened in a ``LearningLog``.
How long the defaults take on the recorded walk and what they reach: docs/cpg.md.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .initial import as_signal, initial_network
from .network import HopfCpg
from ..fields import bounded, check_bounded
from .parameters import CpgParameters, substeps


@dataclass(frozen=True)
class StopRule:
    """When ``learn`` stops. Checked at the end of every loop of the teaching signal (so learning always
    ends at the phase of ``teach[0]``). The thesis stopped when the error and every ωᵢ had stopped
    changing; here, over the loop ends of the last ``window_s`` (rounded up to whole loops, at least
    one loop back):

        every joint's RMS error per loop stayed within a band narrower than ``error_tol`` (rad), and
        every ωᵢ (taken at the loop ends) stayed within a band narrower than ``omega_tol`` (rad/s),
        and at least ``min_time_s`` have been learned;
    or, failing that, after ``max_time_s`` (rounded up to whole loops) of learning time. The band (max −
    min over the window, not the change between two instants) keeps a slowly oscillating ω or error
    from stopping learning when it happens to come back to the same value. When the defaults stop on
    the recorded walk and on the test signal: docs/cpg.md.
    """

    window_s: float = bounded(10.0, 0.0)
    error_tol: float = bounded(1e-3, 0.0)
    omega_tol: float = bounded(0.02, 0.0)
    min_time_s: float = bounded(20.0, 0.0)
    max_time_s: float = bounded(300.0, 0.0, open_low=True)

    def __post_init__(self):
        check_bounded(self, "StopRule.")

    def loops(self, loop_s: float) -> tuple[int, int]:
        """(most loops of ``loop_s`` to learn, loops back the window reaches), both at least 1."""
        return (max(int(math.ceil(self.max_time_s / loop_s - 1e-9)), 1),
                max(int(math.ceil(self.window_s / loop_s - 1e-9)), 1))

    def converged(self, rms_error: np.ndarray, omega: np.ndarray, learned_s: float) -> bool:
        """Whether learning may stop, given ``rms_error`` (K, J) and ``omega`` (K, J, N) at the loop ends
        of the window and the learning time so far."""
        if learned_s < self.min_time_s - 1e-9:
            return False
        d_err = float(np.ptp(rms_error, axis=0).max())
        d_om = float(np.ptp(omega, axis=0).max())
        return d_err < self.error_tol and d_om < self.omega_tol


@dataclass
class Snapshot:
    """One loop of the teaching signal during learning: ``t_s`` (T,) learning time of its samples,
    ``teach`` and ``output`` (T, J): Pteach and Q there."""
    loop: int
    t_s: np.ndarray
    teach: np.ndarray
    output: np.ndarray


@dataclass
class LearningLog:
    """What ``learn`` did, for figures. Per loop of the teaching signal (k = 0..K-1; the stop rule's
    unit):

        loop_end_s (K,)        learning time at the end of loop k (s)
        rms_error (K, J)       RMS of F = Pteach − Q over the samples of loop k (rad)
        omega, alpha (K, J, N) at the end of loop k
        offset (K, J)          c at the end of loop k
    per gait period (the loop cut into windows of round(1 / (fundamental_hz·dt)) samples, the last
    window of a loop shorter if the loop is not a whole number of them):
        period_end_s (P,), period_rms_error (P, J), period_omega (P, J, N)
    and
        snapshots              Pteach vs Q over loops 1, 2, 4, 8, ... and the last one
        omega0 (J, N)          the initial frequencies; fundamental_hz the Ω/2π they came from
        loop_s, sample_dt      the teaching loop's length and sampling interval (s)
        stopped                "converged" (the StopRule) or "max_time"
        wall_s                 wall time of the learning loop (s)
    """
    joints: tuple[str, ...]
    loop_s: float
    sample_dt: float
    fundamental_hz: float
    omega0: np.ndarray
    loop_end_s: np.ndarray
    rms_error: np.ndarray
    omega: np.ndarray
    alpha: np.ndarray
    offset: np.ndarray
    period_end_s: np.ndarray
    period_rms_error: np.ndarray
    period_omega: np.ndarray
    snapshots: list[Snapshot] = field(default_factory=list)
    stopped: str = ""
    wall_s: float = 0.0

    @property
    def learning_s(self) -> float:
        """Learning time (s)."""
        return float(self.loop_end_s[-1]) if len(self.loop_end_s) else 0.0


_SNAPSHOT_LOOPS = frozenset(2 ** k for k in range(20))


class _Recorder:
    """The LearningLog's arrays while ``learn`` runs: room for ``n_max`` loops of ``teach`` (T, J) by
    N oscillators; ``q_loop`` (T, J) holds Q over the current loop."""

    def __init__(self, n_max: int, teach: np.ndarray, N: int, dt: float):
        T, J = teach.shape
        self.teach, self.dt = teach, dt
        self.rms = np.empty((n_max, J))
        self.omega, self.alpha = np.empty((n_max, J, N)), np.empty((n_max, J, N))
        self.offset = np.empty((n_max, J))
        self.q_loop = np.empty((T, J))
        self.snapshots: list[Snapshot] = []
        self.period_t, self.period_err, self.period_omega = [], [], []

    def period(self, cpg: HopfCpg, a: int, b: int) -> None:
        """The gait period of samples a..b of the loop has been learned."""
        self.period_t.append(cpg.time_s)
        self.period_err.append(np.sqrt(np.mean((self.teach[a:b] - self.q_loop[a:b]) ** 2, axis=0)))
        self.period_omega.append(cpg.omega.copy())

    def loop_end(self, k: int, cpg: HopfCpg, t_loop: float) -> None:
        """Loop k, started at learning time ``t_loop``, has been learned."""
        self.rms[k] = np.sqrt(np.mean((self.teach - self.q_loop) ** 2, axis=0))
        self.omega[k], self.alpha[k], self.offset[k] = cpg.omega, cpg.alpha, cpg.offset
        if k + 1 in _SNAPSHOT_LOOPS:
            self.snapshot(k + 1, t_loop)

    def snapshot(self, loop: int, t_loop: float) -> None:
        T = self.teach.shape[0]
        self.snapshots.append(Snapshot(loop, t_loop + np.arange(T) * self.dt, self.teach.copy(), self.q_loop.copy()))

    def log(self, cpg: HopfCpg, loop_s: float, omega0: np.ndarray, K: int, stopped: str, wall: float) -> LearningLog:
        """The log of the K loops learned (the last one snapshotted too)."""
        if self.snapshots[-1].loop != K:
            self.snapshot(K, (K - 1) * loop_s)
        return LearningLog(cpg.joints, loop_s, self.dt, float(cpg.fundamental_hz), omega0,
                           (np.arange(K) + 1) * loop_s, self.rms[:K].copy(), self.omega[:K].copy(),
                           self.alpha[:K].copy(), self.offset[:K].copy(), np.array(self.period_t),
                           np.array(self.period_err), np.array(self.period_omega), self.snapshots, stopped, wall)


def _teach_substeps(teach: np.ndarray, m: int) -> np.ndarray:
    """(T·m, J) Pteach at every sub-step start of one loop, linear between sample k and k+1 (T ≡ 0);
    the same arithmetic as ``HopfCpg.learn_step``'s."""
    T, J = teach.shape
    nxt = np.roll(teach, -1, axis=0)
    frac = (np.arange(m) / m)[None, :, None]
    return (teach[:, None, :] + (nxt - teach)[:, None, :] * frac).reshape(T * m, J)


def _learn_loop(cpg: HopfCpg, teach_sub: np.ndarray, m: int, h: float, t_loop: float, dt: float, chunk: int,
                rec: _Recorder) -> None:
    """One loop of the teaching signal from learning time ``t_loop``, ``chunk`` samples (a gait
    period) at a time, the state checked for divergence after each."""
    T = rec.q_loop.shape[0]
    for a in range(0, T, chunk):
        b = min(a + chunk, T)
        cpg._run(teach_sub[a * m:b * m], h, record_every=m, record=rec.q_loop[a:b])
        cpg.time_s = t_loop + b * dt
        cpg.check_finite(h)
        rec.period(cpg, a, b)


def learn(t, teach, params: CpgParameters | None = None, fundamental_hz: float | None = None,
          stop: StopRule | None = None, joints=None, source: str | None = None) -> tuple[HopfCpg, LearningLog]:
    """Learn a periodic teaching signal: ``t`` (T,) uniformly spaced, ``teach`` (T, J) (or (T,)) rad,
    holding whole steady gait cycles (e.g. ``nao_cpg.bag.cut_cycles(...).series()``). The signal is
    looped periodically (sample T ≡ sample 0: do not repeat the first sample at the end) for as long
    as learning runs. The start: ``initial_network`` (``fundamental_hz`` overrides the FFT's
    fundamental; ``joints`` names the columns, ``source`` is stored with the network).

    Each sample interval is integrated as ``HopfCpg.learn_step`` does (sub-steps at
    ``params.integration_hz``, the teaching signal linearly interpolated between samples). Learning
    ends at the end of a loop (``StopRule``), so the returned network continues from the phase of
    ``teach[0]``: ``reproduce(cpg, s, dt)`` compares with the teaching signal looped from ``teach[0]``.
    Returns (network, LearningLog). Raises ``CpgDiverged`` if the state blows up, ValueError on bad
    input.
    """
    params = CpgParameters() if params is None else params
    stop = StopRule() if stop is None else stop
    if not isinstance(stop, StopRule):
        raise TypeError(f"stop must be a StopRule, got {type(stop).__name__}")
    t, teach, dt = as_signal(t, teach)
    cpg = initial_network(t, teach, params, fundamental_hz, joints, source)
    omega0 = cpg.omega.copy()
    m, h = substeps(dt, params.integration_hz)
    loop_s = teach.shape[0] * dt
    teach_sub = _teach_substeps(teach, m)
    n_max, back = stop.loops(loop_s)
    rec = _Recorder(n_max, teach, params.n_oscillators, dt)
    chunk = max(min(teach.shape[0], int(round(1.0 / (cpg.fundamental_hz * dt)))), 1)  # one gait period of samples
    stopped = "max_time"
    wall0 = time.perf_counter()
    k = 0
    for k in range(n_max):
        t_loop = k * loop_s
        _learn_loop(cpg, teach_sub, m, h, t_loop, dt, chunk, rec)
        cpg.time_s = (k + 1) * loop_s
        rec.loop_end(k, cpg, t_loop)
        if k >= back and stop.converged(rec.rms[k - back:k + 1], rec.omega[k - back:k + 1], cpg.time_s):
            stopped = "converged"
            break
    wall = time.perf_counter() - wall0
    cpg._last_teach = teach[0].copy()  # learning ended at sample 0 of the next loop
    return cpg, rec.log(cpg, loop_s, omega0, k + 1, stopped, wall)
