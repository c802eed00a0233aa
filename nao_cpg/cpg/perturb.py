"""Recovery after a perturbation (thesis Fig. 3.1.6/3.1.7): push a reproducing network off its limit
cycle for a while, release it, and measure how it comes back.

An autonomous oscillator's phase is neutral: a push that moves the phase leaves the whole network
shifted in time for good (nothing in eqs. 3.26-3.28 knows the clock). Recovery therefore means that
the output returns to the learned limit cycle, i.e. to the unperturbed network advanced by the phase
the push left (``PerturbationResponse.on_cycle``), with every oscillator back in its learned phase
relation to oscillator 0. A purely radial push leaves no phase shift: then ``on_cycle`` is the
unperturbed output itself.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .network import HopfCpg


@dataclass
class PerturbationResponse:
    """Outputs (n, J) every ``dt`` from t = 0: ``unperturbed`` (the network left alone), ``perturbed``
    (pushed from ``start_s`` to ``end_s``), ``on_cycle`` (the unperturbed network advanced by
    ``phase_shift`` (J,) rad of θ₀: where the perturbed one returns to)."""
    t: np.ndarray
    unperturbed: np.ndarray
    perturbed: np.ndarray
    on_cycle: np.ndarray
    phase_shift: np.ndarray
    start_s: float
    end_s: float
    joints: tuple[str, ...]

    def error(self) -> np.ndarray:
        """(n,) max over joints of |perturbed − on_cycle| (rad)."""
        return np.abs(self.perturbed - self.on_cycle).max(axis=1)

    def recovered_s(self, tol: float = 0.02) -> float:
        """Seconds after the release from which ``error()`` stays ≤ ``tol`` to the end of the window
        (inf if it is above ``tol`` at the end)."""
        e = self.error()
        above = np.flatnonzero((e > tol) & (self.t >= self.end_s - 1e-9))
        if above.size == 0:
            return 0.0
        if above[-1] == len(e) - 1:
            return math.inf
        return float(self.t[above[-1] + 1] - self.end_s)


def perturbation_response(net: HopfCpg, dx=0.0, dy=0.0, radius: float | None = None, start_s: float = 2.0,
                          duration_s: float = 0.5, total_s: float = 5.0, dt: float = 0.01,
                          settle_s: float = 20.0) -> PerturbationResponse:
    """Run copies of ``net`` in reproduction (F = 0) for ``total_s``; from ``start_s`` for ``duration_s``
    the perturbed copy gets, every ``dt``, ẋ += ``dx``, ẏ += ``dy`` (rad/s, scalars or (J, N)) and, if
    ``radius`` is given, every oscillator's radius held at ``radius``·√μ. The phase shift is read
    ``settle_s`` after the release (the perturbed copy run on), so ``on_cycle`` is the point of the
    limit cycle it settles on. ``net`` itself is not changed."""
    if not (0 <= start_s and duration_s > 0 and start_s + duration_s <= total_s and dt > 0 and settle_s > 0):
        raise ValueError(f"need 0 <= start_s, duration_s > 0, start_s + duration_s <= total_s, dt > 0, settle_s > 0; "
                         f"got {start_s}, {duration_s}, {total_s}, {dt}, {settle_s}")
    n = int(round(total_s / dt)) + 1
    k0, k1 = int(round(start_s / dt)), int(round((start_s + duration_s) / dt))
    ref, pert = net.copy(), net.copy()
    unperturbed, perturbed = np.empty((n, net.n_joints)), np.empty((n, net.n_joints))
    sqrt_mu = math.sqrt(net.params.mu)
    release = None
    for k in range(n):
        if k == k1:
            release = pert.copy(), ref.copy()
        if k0 <= k < k1:
            pert.perturb(dx=np.asarray(dx, float) * dt, dy=np.asarray(dy, float) * dt)
            if radius is not None:
                r = np.hypot(pert.x, pert.y)
                pert.x, pert.y = radius * sqrt_mu * pert.x / r, radius * sqrt_mu * pert.y / r
        unperturbed[k], perturbed[k] = ref.output(), pert.output()
        if k + 1 < n:
            ref.reproduce_step(dt)
            pert.reproduce_step(dt)
    p, r = release if release is not None else (pert.copy(), ref.copy())
    for _ in range(int(round(settle_s / dt))):
        p.reproduce_step(dt)
        r.reproduce_step(dt)
    shift = p.theta0 - r.theta0
    cyc = net.advanced(shift)
    on_cycle = np.empty_like(unperturbed)
    for k in range(n):
        on_cycle[k] = cyc.output()
        if k + 1 < n:
            cyc.reproduce_step(dt)
    return PerturbationResponse(np.arange(n) * dt, unperturbed, perturbed, on_cycle, shift, k0 * dt, k1 * dt,
                                tuple(net.joints))
