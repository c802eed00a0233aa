"""A network of adaptive Hopf oscillators: J joints x N oscillators, learning (thesis eqs. 3.21-3.25)
and reproduction (eqs. 3.26-3.28), all joints in one network integrated by a numba kernel (no ROS).

The equations, per joint, oscillators i = 0..N-1 (the thesis counts 1..N; oscillator 0 is the phase
reference), with the teaching signal Pteach(t) (the recorded joint angle):

    ẋᵢ = −ωᵢ yᵢ + γ(μ − rᵢ²) xᵢ + ε F + τ Cᵢ                         eq. 3.21
    ẏᵢ =  ωᵢ xᵢ + γ(μ − rᵢ²) yᵢ                                      eq. 3.22
    ω̇ᵢ = −ε F yᵢ / rᵢ                                                eq. 3.23
    α̇ᵢ =  η xᵢ F                                                     eq. 3.24
    φ̇ᵢ =  sin(ψᵢ − θᵢ − φᵢ),   ψᵢ = Rᵢθ₀,  Rᵢ = ωᵢ / ω₀               eq. 3.25
    ċ  =  offset_rate · F                  (our addition: the joint's mean, see ``CpgParameters``)
    Q  =  c + Σᵢ αᵢ xᵢ,   F = Pteach − Q,  rᵢ² = xᵢ² + yᵢ²

with the coupling term Cᵢ = sin(ψᵢ − θᵢ − φᵢ) (``coupling="phase"``, the argument of eq. 3.25, as in
Righetti & Ijspeert 2006) or Cᵢ = sin(θᵢ − φᵢ) (``coupling="printed"``, eq. 3.21 as printed).
Reproduction is the same system with F = 0 (so ω, α and c stay fixed): eqs. 3.26-3.28
(``reproduction="thesis"``), or by default with the learned φᵢ held and the coupling turning the
phases (``"locked"``, see ``CpgParameters.reproduction``: the thesis' form does not restore the
phase relations after a perturbation).

Phases. θᵢ = atan2(xᵢ, −yᵢ), which is exactly Righetti & Ijspeert's θᵢ = sgn(xᵢ)·arccos(−yᵢ/rᵢ)
(write x = r sin θ, y = −r cos θ: then −y/r = cos θ and sgn(x) = sgn(sin θ)); it grows at θ̇ = ω on
the limit cycle. (The thesis' eqs. 3.13-3.14, x = √μ sin, y = √μ cos, flip y's sign with respect to
3.9-3.10.) θᵢ is wrapped to (−π, π]; θ₀ enters eq. 3.25 multiplied by a non-integer Rᵢ, so the
network keeps θ₀ *unwrapped* (``HopfCpg.theta0``, continued across the ±π cut at every sub-step);
otherwise Rᵢθ₀ would jump by 2π(Rᵢ − 1) whenever θ₀ wraps.

The reference phase ψᵢ (``CpgParameters.phase_reference``). Literally ψᵢ = Rᵢθ₀ (``"product"``). But
θ₀ grows without bound (≈ 750 rad after 100 s of a 1.2 Hz gait), so while learning every change of
Rᵢ is multiplied by it: a 0.1 % wobble of ω₀ moves Rᵢθ₀ by radians, faster than φᵢ (|φ̇| ≤ 1 rad/s)
can follow, and the coupling τCᵢ then shakes the oscillators at their own frequency. ``"integral"``
(the default) integrates ψ̇ᵢ = Rᵢθ̇₀ instead, ψᵢ = ∫ Rᵢ dθ₀: the same as Rᵢθ₀ plus a constant
whenever Rᵢ is constant (so reproduction, where ω is fixed, is eq. 3.28 with that constant absorbed
by φ), without the Ṙᵢθ₀ kicks while learning.

Measured (with τ = 2, then the default, and the defaults otherwise unless said; "walk" = the 18 joints of data/reference_walk, 11
steady cycles of 0.84 s at 100 Hz, reproduction RMS over 10 periods against the mean cycle, worst
joint; "test signal" = ENVIRONMENT.md's one joint 0.2 + 0.3 sin Ωt + 0.1 sin(2Ωt+0.5) + 0.05
sin(3Ωt+1), Ω = 2π·1.6, 4 periods at 100 Hz, reproduction RMS over 10 periods):

    setting                                  walk, 100 s learned    test signal, to the stop rule
    defaults                                 0.0027                 0.0012 (40 s)
    phase_reference="product"                0.0070                 0.0012 (60 s)
    init_phase=False                         0.0459                 0.0029 (185 s)
    product and init_phase=False             0.1000
    epsilon=3, eta=2 (integral / product)    0.0071 / 0.0503
    coupling="printed"                       0.0908                 0.0860 (300 s, not converged)
    epsilon=0.08, eta=0.02 (the thesis)      0.0496                 0.0117 (300 s, not converged)
    init="uniform"                                                  0.0034 (33 s)

With the defaults (τ = 3), learning the walk's 18 joints stops after 129 s.

Integration. Every control period ``dt`` is split into m = ceil(dt·integration_hz) equal sub-steps
h = dt/m. A sub-step is a Lie splitting: first an explicit Euler step of the forcing and learning
terms (ε F, τ Cᵢ, eqs. 3.23-3.25, ċ, evaluated at the state at the start of the sub-step), then the
exact flow of the plain Hopf oscillator (eqs. 3.9-3.10: rotation by ωᵢh and the closed-form radial
solution r² ← μr²/(r² + (μ − r²)e^{−2γμh})). The Hopf part is exact at any h: no amplitude or
frequency error from the integrator, so the learned ω is the signal's own (explicit Euler at 1 kHz
runs a 90 rad/s Hopf oscillator (γ = 8) 0.14 % fast and settles it at r² = 1.51 instead of 1; at 100 Hz
it learns wrong frequencies, ENVIRONMENT.md). Measured, reproduction RMS at 100 / 200 / 300 / 500 / 1000 /
2000 Hz: test signal 0.00118 / 0.00122 / 0.00123 / 0.00123 / 0.00124 / 0.00124 (max ω·h 0.91 ... 0.05),
walk 0.0041 / 0.0042 / 0.0042 / 0.0042 / 0.0042 / 0.0042 — the rate hardly matters; the cost is
linear in it. The sub-steps run in a numba kernel (``_substeps``, scalar loops over the joints and
oscillators) because as ~40 numpy calls on (J, N) arrays of 90-162 elements they were almost all
per-call overhead (25 µs per sub-step for 10 x 9, 29 µs for 18 x 9); compiled, 4.4 µs and 7.6 µs,
nearly all of it the three libm calls per oscillator (atan2, sin, sincos). The default 1000 Hz keeps
ω·h ≪ 1 with a wide margin and learns the walk (129 s of learning) in 1.0 s wall (3.7 s as numpy).
A process pays ~0.4 s once: importing numba (0.15 s) and loading the compiled kernel from its
on-disk cache on the first call (0.25 s; 0.9 s to compile it when there is no cache yet). The
teaching signal is linearly interpolated between the previous and the current sample at the sub-step
start times; a zero-order hold would delay it by dt/2 (5 ms at 100 Hz, 0.19 rad of phase on a 6 Hz
harmonic).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, fields

import numpy as np
from numba import njit

from nao_cpg.bag import analysis

TWO_PI = 2.0 * math.pi
#: Largest |ωᵢ|·h accepted when a network is built (the forcing terms are Euler steps sampled every
#: h: keep ω·h ≪ 1). 0.3 is 9 harmonics of 5.3 Hz at 1 kHz.
MAX_OMEGA_DT = 0.3
#: An oscillator whose |ωᵢ|·h passes this while learning has run away: ``CpgDiverged``.
DIVERGED_OMEGA_DT = 1.0
COUPLINGS = ("phase", "printed")
INITS = ("harmonics", "uniform")
PHASE_REFERENCES = ("integral", "product")
REPRODUCTIONS = ("locked", "thesis")


class CpgDiverged(RuntimeError):
    """The network's state became NaN/inf or a frequency ran away; ``joint`` names the first joint
    affected, ``time_s`` is the network time at which it was detected."""

    def __init__(self, message: str, joint: str, time_s: float):
        super().__init__(message)
        self.joint = joint
        self.time_s = time_s


def _check(cond: bool, message: str) -> None:
    if not cond:
        raise ValueError(message)


def _is_number(v) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))


@dataclass(frozen=True)
class CpgParameters:
    """The network's constants (thesis symbols as names). Every field is validated (ValueError).

    Parameters
        n_oscillators : int
            N, oscillators per joint, 1..64. Default 9 (the thesis).
        epsilon : float
            ε > 0, the coupling of the error F into ẋ and the frequency learning rate (eqs. 3.21,
            3.23). Default 0.9.
        eta : float
            η > 0, the amplitude learning rate (eq. 3.24). Default 0.5.
        gamma : float
            γ > 0, how fast an oscillator returns to its limit cycle (1/s; radial rate 2γμ). Default 8.
        mu : float
            μ > 0, the squared radius of the limit cycle. Default 1.
        tau : float
            τ ≥ 0, the strength of the coupling to oscillator 0 (eqs. 3.21, 3.26; in the "locked"
            reproduction the rate at which a phase returns, 1/s). Default 3 (2 learned the walk in half
            the time, 65 vs 129 s of learning, but reproduced it with 0.0035 vs 0.0025 rad and brought
            the pushed walk back more slowly: 2.24 vs ≤ 1.84 s after the largest push below).
        coupling : str
            ``"phase"`` (default): Cᵢ = sin(ψᵢ − θᵢ − φᵢ), the argument of eq. 3.25 (Righetti &
            Ijspeert); ``"printed"``: Cᵢ = sin(θᵢ − φᵢ), eq. 3.21 as printed in the thesis.
        phase_reference : str
            ψᵢ in eq. 3.25: ``"integral"`` (default) ψᵢ = ∫ Rᵢ dθ₀, or ``"product"`` ψᵢ = Rᵢθ₀ as
            printed (see the module docstring for why and the numbers).
        init : str
            Initial frequencies. ``"harmonics"`` (default): ωᵢ = (i+1)·Ω, Ω = 2π × the gait's
            fundamental (from the FFT of the teaching signal, or given); ``"uniform"`` (the thesis):
            spread uniformly over the band of each joint's dominant FFT components.
        init_phase : bool
            True (default): every oscillator starts on its limit cycle at the phase of the teaching
            signal's component at its initial frequency (the Fourier coefficient over the loop of
            whole cycles), so that xᵢ starts in phase with what it is to learn. False: all start at
            x = √μ, y = 0, as the thesis. Why: an adaptive oscillator locked in antiphase to its
            component (αᵢ < 0) sits on the unstable equilibrium of eqs. 3.23/3.25 (averaged: ψ̇ =
            δω − (εa/2r) sin ψ, δω̇ = −(εa/2) sin ψ, stable at ψ = 0 only); started at a random phase,
            half the oscillators first grab their component with the wrong sign and then slide
            over with large excursions of ω (numbers in the module docstring: 0.0027 vs 0.046 rad
            on the recorded walk).
        reproduction : str
            What holds the oscillators' phase relations once learning stops (F = 0).
            ``"thesis"``: eqs. 3.26-3.28 as printed, the learning dynamics without F: τCᵢ added to ẋᵢ
            and φᵢ still adapting (eq. 3.28). ``"locked"`` (default): φᵢ stays at its learned value and
            the coupling turns the phase itself, θ̇ᵢ = ωᵢ + τ sin(ψᵢ − θᵢ − φᵢ) (the same term, applied
            along the cycle: (ẋᵢ, ẏᵢ) += τCᵢ·(−yᵢ, xᵢ)). Why: in "thesis", τCᵢ on ẋᵢ changes θ̇ᵢ by
            τCᵢ·cos θᵢ/rᵢ, which averages out over a cycle, and eq. 3.28 moves φᵢ to whatever phase a
            disturbance left, so the relative phases are neutral: pushed for 0.5 s (``perturb``,
            ẋ += 1 rad/s), the learned walk's output keeps a changed shape, 0.026-0.20 rad off the
            learned gait 2.5 s after the push (pushes of 1 to 5 rad/s); "locked" returns to it within
            0.02 rad 0.24-1.81 s after release (``nao_cpg.cpg.perturb``; the whole network's phase
            stays shifted in both: no autonomous oscillator knows the clock). Unperturbed both
            reproduce alike (the learned ψᵢ − θᵢ − φᵢ is ≈ 0.004 rad). Using the phase-turning coupling
            while learning too was worse (walk: 0.026 rad, not converged in 300 s).
        offset_rate : float
            ≥ 0, learning rate of the joint's mean c, learned as a separate term Q = c + Σ αᵢxᵢ with
            ċ = offset_rate·F (the gradient of F²/2, like eq. 3.24), c started at the teaching
            signal's mean. Default 0.5 (= η of the best measured row). 0 gives the thesis' Q = Σ αᵢxᵢ
            exactly (c ≡ 0): the mean must then be caught by an oscillator drifting to ω ≈ 0, which
            costs one oscillator and converges slowly.
        integration_hz : float
            Sub-step rate (Hz), ≥ 10; every control period is split into ceil(dt·integration_hz)
            equal sub-steps. Default 1000. A network refuses ω with max |ωᵢ| / integration_hz above
            ``MAX_OMEGA_DT`` (ValueError naming integration_hz).

    Why these defaults. ε, η, γ, μ, τ, the phase coupling, harmonic initial ω and the separately
    learned mean are the best row measured in ENVIRONMENT.md on the thesis' kind of test signal
    (one joint, 9 oscillators, 200 s of learning: reproduction RMS 0.0012 rad; the thesis' ε=0.08,
    η=0.02: 0.087; the printed coupling: 0.21-0.33; uniform initial ω: 0.073 after 2,000 s). On the
    recorded reference walk, with the phase initialisation and the integral reference, a grid of
    ε ∈ {0.3, 0.9, 2} x η ∈ {0.25, 0.5, 1} (60 s of learning) confirmed ε = 0.9, η = 0.5 as the best
    (worst-joint reproduction RMS 0.0041 rad; the others 0.0046-0.0089). ``phase_reference`` and
    ``init_phase`` are ours; the module docstring has the measurements. The thesis' choices stay
    reachable: ``CpgParameters(epsilon=0.08, eta=0.02, **THESIS_FORM)``.
    """

    n_oscillators: int = 9
    epsilon: float = 0.9
    eta: float = 0.5
    gamma: float = 8.0
    mu: float = 1.0
    tau: float = 3.0
    coupling: str = "phase"
    phase_reference: str = "integral"
    init: str = "harmonics"
    init_phase: bool = True
    reproduction: str = "locked"
    offset_rate: float = 0.5
    integration_hz: float = 1000.0

    def __post_init__(self):
        n = self.n_oscillators
        _check(isinstance(n, (int, np.integer)) and not isinstance(n, (bool, np.bool_)) and 1 <= n <= 64,
               f"n_oscillators must be an integer in 1..64, got {n!r}")
        object.__setattr__(self, "n_oscillators", int(n))
        for name in ("epsilon", "eta", "gamma", "mu", "tau", "offset_rate", "integration_hz"):
            v = getattr(self, name)
            _check(_is_number(v) and math.isfinite(float(v)), f"{name} must be a finite number, got {v!r}")
            object.__setattr__(self, name, float(v))
        for name in ("epsilon", "eta", "gamma", "mu"):
            _check(getattr(self, name) > 0, f"{name} must be > 0, got {getattr(self, name)}")
        _check(self.tau >= 0, f"tau must be >= 0, got {self.tau}")
        _check(self.offset_rate >= 0, f"offset_rate must be >= 0, got {self.offset_rate}")
        _check(self.integration_hz >= 10, f"integration_hz must be >= 10 Hz, got {self.integration_hz}")
        _check(self.coupling in COUPLINGS, f"coupling must be one of {COUPLINGS}, got {self.coupling!r}")
        _check(self.phase_reference in PHASE_REFERENCES,
               f"phase_reference must be one of {PHASE_REFERENCES}, got {self.phase_reference!r}")
        _check(self.init in INITS, f"init must be one of {INITS}, got {self.init!r}")
        _check(self.reproduction in REPRODUCTIONS,
               f"reproduction must be one of {REPRODUCTIONS}, got {self.reproduction!r}")
        _check(isinstance(self.init_phase, (bool, np.bool_)),
               f"init_phase must be True or False, got {self.init_phase!r}")
        object.__setattr__(self, "init_phase", bool(self.init_phase))

    def as_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}


#: The network as the thesis wrote it (with ``CpgParameters(**THESIS_FORM)``): eq. 3.21's coupling as
#: printed, ψᵢ = Rᵢθ₀, uniform initial ω, every oscillator started at x = √μ, y = 0, no separate mean
#: (Q = Σ αᵢxᵢ) and eqs. 3.26-3.28 for the reproduction.
THESIS_FORM = dict(coupling="printed", phase_reference="product", init="uniform", init_phase=False,
                   offset_rate=0.0, reproduction="thesis")


def substeps(dt: float, integration_hz: float) -> tuple[int, float]:
    """(m, h): a control period ``dt`` split into m = ceil(dt·integration_hz) sub-steps of h = dt/m."""
    _check(_is_number(dt) and math.isfinite(dt) and dt > 0, f"dt must be a finite number > 0, got {dt!r}")
    m = max(int(math.ceil(dt * integration_hz - 1e-9)), 1)
    return m, dt / m


# ------------------------------------------------------------------------------ integration kernel
# Modes of ``_substeps``: learning (F from the teaching signal) or one of the two reproductions (F = 0).
_LEARN, _REPRODUCE_THESIS, _REPRODUCE_LOCKED = 0, 1, 2


@njit(cache=True, error_model="numpy")  # error_model: x/0 gives inf/NaN as in numpy instead of raising
def _substeps(w, S, c, th0u, psi, teach, n, h, gamma, mu, epsilon, eta, tau, offset_rate, printed, integral,
              mode, record_every, record):
    """n sub-steps of h, updating the state w (J, N) complex, S = (ω, α, φ) (3, J, N), c (J,), θ₀ (J,)
    and ψ (J, N) in place; ``HopfCpg._run`` documents the rest. teach (n, J) is read only when
    learning; record ((n // record_every, J), or (0, J): nothing recorded) gets Q at every
    record_every-th sub-step start."""
    J, N = w.shape
    om, al, ph = S[0], S[1], S[2]
    E = math.exp(-2.0 * gamma * mu * h)
    one_E_mu = (1.0 - E) / mu
    h_tau = h * tau
    h_eps, h_eta, h_off = h * epsilon, h * eta, h * offset_rate
    learning = mode == _LEARN
    locked = mode == _REPRODUCE_LOCKED
    recording = learning and record.shape[0] > 0
    pi, two_pi = math.pi, TWO_PI
    for j in range(J):  # the joints are independent: each one's sub-steps in turn
        th_0 = math.atan2(w[j, 0].imag, w[j, 0].real)
        for k in range(n):
            if learning:
                Q = 0.0
                for i in range(N):
                    Q += al[j, i] * w[j, i].imag
                Q += c[j]                                         # Q = c + Σ αᵢ xᵢ
                if recording and k % record_every == 0:
                    record[k // record_every, j] = Q
                F = teach[k, j] - Q                               # F = Pteach − Q
                eF, hF = h_eps * F, h_eta * F
                q0 = th0u[j] / om[j, 0]
            for i in range(N):
                wr, wi = w[j, i].real, w[j, i].imag               # −yᵢ, xᵢ
                th = th_0 if i == 0 else math.atan2(wi, wr)       # θᵢ = atan2(xᵢ, −yᵢ) = sgn(xᵢ)·arccos(−yᵢ/rᵢ)
                if not integral:                                  # ψᵢ = Rᵢθ₀, Rᵢ = ωᵢ/ω₀ (θ₀ unwrapped)
                    psi[j, i] = om[j, i] * q0 if learning else om[j, i] / om[j, 0] * th0u[j]
                s = math.sin(psi[j, i] - th - ph[j, i])           # sin(ψᵢ − θᵢ − φᵢ)   eqs. 3.25/3.28, 3.21 "phase"
                coupling = math.sin(th - ph[j, i]) if printed else s  # "printed": sin(θᵢ − φᵢ), eq. 3.21 as printed
                if learning:
                    om[j, i] += wr * eF / math.sqrt(wr * wr + wi * wi)  # ω̇ᵢ = −ε F yᵢ/rᵢ   eq. 3.23 (wr = −y)
                    al[j, i] += wi * hF                           # α̇ᵢ = η xᵢ F   eq. 3.24
                    ph[j, i] += s * h                             # φ̇ᵢ = sin(ψᵢ − θᵢ − φᵢ)   eq. 3.25
                    wi += coupling * h_tau + eF                   # ẋᵢ: + ε F + τ Cᵢ   eq. 3.21
                elif not locked:
                    ph[j, i] += s * h                             # φ̇ᵢ = sin(ψᵢ − θᵢ − φᵢ)   eq. 3.28
                    wi += coupling * h_tau                        # ẋᵢ: + τ Cᵢ   eq. 3.26
                # exact flow of the Hopf oscillator over h, eqs. 3.9-3.10 (= 3.21-3.22 / 3.26-3.27 without
                # the terms above): radial r² ← μr²/(r² + (μ − r²)e^{−2γμh}), i.e. r scaled by
                # 1/sqrt(r²(1 − e^{−2γμh})/μ + e^{−2γμh}); rotation by ωᵢh (+ τ sin(ψᵢ − θᵢ − φᵢ)h if locked)
                scale = 1.0 / math.sqrt((wr * wr + wi * wi) * one_E_mu + E)
                turn = s * h_tau + h * om[j, i] if locked else h * om[j, i]
                cr, ci = math.cos(turn) * scale, math.sin(turn) * scale
                w[j, i] = complex(wr * cr - wi * ci, wr * ci + wi * cr)
            if learning:
                c[j] += h_off * F                                 # ċ = offset_rate·F
            # θ₀ unwrapped: continued by the wrapped change of oscillator 0's phase over the sub-step
            th_1 = math.atan2(w[j, 0].imag, w[j, 0].real)
            d = (th_1 - th_0 + pi) % two_pi - pi
            th0u[j] += d
            th_0 = th_1
            if integral:                                          # ψᵢ = ∫ Rᵢ dθ₀
                for i in range(N):
                    psi[j, i] += om[j, i] / om[j, 0] * d


class HopfCpg:
    """J joints x N adaptive Hopf oscillators, one vectorised network.

    State (numpy arrays, one row per joint)
        x, y : (J, N)   oscillator states: properties returning read-only copies; change them by
                        assigning (``cpg.x = ...``, ``cpg.y = ...``) or with ``perturb``
        omega : (J, N)  ωᵢ, rad/s       } views into one array: modify in place or assign
        alpha : (J, N)  αᵢ               }
        phi : (J, N)    φᵢ, rad          } (φ₀ stays 0)
        offset : (J,)   c, rad
        theta0 : (J,)   θ₀, oscillator 0's phase, unwrapped (rad)
        psi : (J, N)    ψᵢ, the reference phase of eq. 3.25 (rad; ψ₀ = θ₀). With
                        ``phase_reference="product"`` it is recomputed as Rᵢθ₀ at every sub-step.
        time_s : float  seconds integrated so far (learning + reproduction)
    Output: ``output()`` = Q = c + Σᵢ αᵢ xᵢ (J,), the joint angles (rad).

    Other attributes: ``params`` (CpgParameters), ``joints`` (names), ``fundamental_hz`` (Ω/2π the
    network was initialised with, or None), ``source`` (where the teaching signal came from, e.g. a
    bag path, or None).

    Arrays given to the constructor are copied. Defaults: x = √μ, y = 0 (θ = π/2), α = φ = 0, c = 0,
    θ₀ = oscillator 0's phase, ψᵢ = Rᵢθ₀. ValueError if a shape is wrong, a value NaN/inf, or
    max |ωᵢ| / integration_hz > ``MAX_OMEGA_DT``.
    """

    def __init__(self, params: CpgParameters, omega, *, alpha=None, phi=None, x=None, y=None, offset=None,
                 theta0=None, psi=None, joints=None, fundamental_hz: float | None = None, source: str | None = None,
                 time_s: float = 0.0):
        if not isinstance(params, CpgParameters):
            raise TypeError(f"params must be a CpgParameters, got {type(params).__name__}")
        self.params = params
        omega = np.array(omega, dtype=float, ndmin=2)
        _check(omega.ndim == 2 and omega.shape[1] == params.n_oscillators and omega.shape[0] >= 1,
               f"omega must be (J, n_oscillators={params.n_oscillators}), got shape {omega.shape}")
        _check(bool(np.isfinite(omega).all()), "omega holds NaN/inf")
        _check(bool((omega[:, 0] != 0).all()), "omega[:, 0] (oscillator 0, the phase reference) must not be 0")
        J, N = omega.shape

        def arr(v, shape, default, name):
            a = np.full(shape, default, dtype=float) if v is None else np.array(v, dtype=float)
            _check(a.shape == shape, f"{name} must have shape {shape}, got {a.shape}")
            _check(bool(np.isfinite(a).all()), f"{name} holds NaN/inf")
            return a

        self._S = np.empty((3, J, N))  # ω, α, φ stacked (one kernel argument; the properties are views)
        self._S[0] = omega
        self._S[1] = arr(alpha, (J, N), 0.0, "alpha")
        self._S[2] = arr(phi, (J, N), 0.0, "phi")
        x = arr(x, (J, N), math.sqrt(params.mu), "x")
        y = arr(y, (J, N), 0.0, "y")
        self._c = arr(offset, (J,), 0.0, "offset")
        self._w = np.empty((J, N), complex)  # w = −y + i·x: θ = angle(w); the Hopf flow rotates w by e^{iωh}
        self._w.real = -y
        self._w.imag = x
        self._th0 = np.arctan2(x[:, 0], -y[:, 0]) if theta0 is None else arr(theta0, (J,), 0.0, "theta0")
        self._psi = (omega / omega[:, :1]) * self._th0[:, None] if psi is None else arr(psi, (J, N), 0.0, "psi")
        self.joints = tuple(joints) if joints is not None else tuple(f"joint{j}" for j in range(J))
        _check(len(self.joints) == J and all(isinstance(n, str) and n for n in self.joints)
               and len(set(self.joints)) == J, f"joints must be {J} distinct non-empty names, got {joints!r}")
        self.fundamental_hz = None if fundamental_hz is None else float(fundamental_hz)
        self.source = None if source is None else str(source)
        self.time_s = float(time_s)
        self._last_teach: np.ndarray | None = None
        top = float(np.abs(omega).max()) / params.integration_hz
        _check(top <= MAX_OMEGA_DT,
               f"integration_hz={params.integration_hz:g} is too low for omega up to {np.abs(omega).max():.4g} "
               f"rad/s: |omega|*dt = {top:.3g} must stay <= {MAX_OMEGA_DT} "
               f"(use integration_hz >= {math.ceil(np.abs(omega).max() / MAX_OMEGA_DT)})")

    # ------------------------------------------------------------------ state access
    # the arrays are fixed (the integration updates them in place): modify them in place or assign
    # to the properties, which copy the values in. omega, alpha, phi are views into one array.
    @property
    def omega(self) -> np.ndarray:
        return self._S[0]

    @omega.setter
    def omega(self, value) -> None:
        self._S[0] = value

    @property
    def alpha(self) -> np.ndarray:
        return self._S[1]

    @alpha.setter
    def alpha(self, value) -> None:
        self._S[1] = value

    @property
    def phi(self) -> np.ndarray:
        return self._S[2]

    @phi.setter
    def phi(self, value) -> None:
        self._S[2] = value

    @property
    def offset(self) -> np.ndarray:
        return self._c

    @offset.setter
    def offset(self, value) -> None:
        self._c[:] = value

    @property
    def theta0(self) -> np.ndarray:
        return self._th0

    @theta0.setter
    def theta0(self, value) -> None:
        self._th0[:] = value

    @property
    def psi(self) -> np.ndarray:
        return self._psi

    @psi.setter
    def psi(self, value) -> None:
        self._psi[:] = value

    @property
    def n_joints(self) -> int:
        return self._w.shape[0]

    @property
    def n_oscillators(self) -> int:
        return self._w.shape[1]

    @property
    def x(self) -> np.ndarray:
        v = self._w.imag.copy()
        v.flags.writeable = False
        return v

    @x.setter
    def x(self, value) -> None:
        self._set_state(np.broadcast_to(np.asarray(value, float), self._w.shape), -self._w.real)

    @property
    def y(self) -> np.ndarray:
        v = -self._w.real
        v.flags.writeable = False
        return v

    @y.setter
    def y(self, value) -> None:
        self._set_state(self._w.imag.copy(), np.broadcast_to(np.asarray(value, float), self._w.shape))

    def perturb(self, dx=0.0, dy=0.0) -> None:
        """Add ``dx`` to x and ``dy`` to y (scalars or arrays broadcasting to (J, N))."""
        shape = self._w.shape
        self._set_state(self._w.imag + np.broadcast_to(np.asarray(dx, float), shape),
                        -self._w.real + np.broadcast_to(np.asarray(dy, float), shape))

    def advanced(self, dtheta0) -> "HopfCpg":
        """A copy with every joint's phase advanced by ``dtheta0`` (scalar or (J,), rad of θ₀): each
        oscillator turned by Rᵢ·dθ₀, θ₀ and ψᵢ moved with it. On the limit cycle this is the network
        dθ₀/ω₀ seconds later (in reproduction: its output then)."""
        d = np.broadcast_to(np.asarray(dtheta0, float), (self.n_joints,))
        R = self.omega / self.omega[:, :1]
        c = self.copy()
        c._w *= np.exp(1j * R * d[:, None])
        c.theta0 = self.theta0 + d
        c.psi = self.psi + R * d[:, None]
        return c

    def _set_state(self, x: np.ndarray, y: np.ndarray) -> None:
        """New x, y; θ₀ (and ψ) continue by the wrapped change of oscillator 0's phase (a jump of
        less than π is followed; set ``theta0``/``psi`` yourself after larger ones)."""
        before = np.arctan2(self._w.imag[:, 0], self._w.real[:, 0])
        xy = np.array(x, float), np.array(y, float)
        self._w.imag = xy[0]
        self._w.real = -xy[1]
        after = np.arctan2(self._w.imag[:, 0], self._w.real[:, 0])
        d = np.remainder(after - before + math.pi, TWO_PI) - math.pi
        self.theta0 += d
        self.psi += (self.omega / self.omega[:, :1]) * d[:, None]

    def phase(self) -> np.ndarray:
        """(J, N) θᵢ = atan2(xᵢ, −yᵢ) ∈ (−π, π] (Righetti's sgn(x)·arccos(−y/r))."""
        return np.arctan2(self._w.imag, self._w.real)

    def reference_phase(self) -> np.ndarray:
        """(J, N) ψᵢ of the current state: Rᵢθ₀ (``product``) or ∫ Rᵢ dθ₀ (``integral``)."""
        if self.params.phase_reference == "product":
            return (self.omega / self.omega[:, :1]) * self.theta0[:, None]
        return self.psi.copy()

    def output(self) -> np.ndarray:
        """Q (J,) = c + Σᵢ αᵢ xᵢ, rad."""
        return self.offset + (self.alpha * self._w.imag).sum(axis=1)

    def copy(self) -> "HopfCpg":
        """An independent network in the same state."""
        c = HopfCpg(self.params, self.omega, alpha=self.alpha, phi=self.phi, x=self._w.imag, y=-self._w.real,
                    offset=self.offset, theta0=self.theta0, psi=self.psi, joints=self.joints,
                    fundamental_hz=self.fundamental_hz, source=self.source, time_s=self.time_s)
        c._last_teach = None if self._last_teach is None else self._last_teach.copy()
        return c

    # ------------------------------------------------------------------ divergence
    def check_finite(self, h: float | None = None) -> None:
        """Raise ``CpgDiverged`` naming the first joint whose state is NaN/inf (or, given the sub-step
        ``h``, one of whose |ωᵢ|·h passed ``DIVERGED_OMEGA_DT``: the frequency ran away)."""
        parts = {"x": self._w.imag, "y": self._w.real, "omega": self.omega, "alpha": self.alpha,
                 "phi": self.phi, "psi": self.psi, "offset": self.offset[:, None], "theta0": self.theta0[:, None]}
        bad = np.zeros(self.n_joints, bool)
        for a in parts.values():
            bad |= ~np.isfinite(a).all(axis=1)
        if h is not None:
            with np.errstate(invalid="ignore"):
                bad |= (np.abs(self.omega) * h > DIVERGED_OMEGA_DT).any(axis=1)
        if not bad.any():
            return
        j = int(np.flatnonzero(bad)[0])
        what = [n for n, a in parts.items() if not np.isfinite(a[j]).all()]
        if what:
            detail = f"{', '.join(what)} became NaN/inf"
        else:
            i = int(np.argmax(np.abs(self.omega[j])))
            detail = (f"omega[{i}] ran away to {self.omega[j, i]:.4g} rad/s "
                      f"(|omega|*dt = {abs(self.omega[j, i]) * h:.3g} > {DIVERGED_OMEGA_DT})")
        others = f" (and {int(bad.sum()) - 1} more joints)" if bad.sum() > 1 else ""
        p = self.params
        raise CpgDiverged(f"CPG of joint {self.joints[j]!r} diverged at t={self.time_s:.3f} s: {detail}{others}; "
                          f"lower epsilon={p.epsilon:g} / eta={p.eta:g} (gamma={p.gamma:g}, mu={p.mu:g}, "
                          f"tau={p.tau:g}, integration_hz={p.integration_hz:g})", self.joints[j], self.time_s)

    # ------------------------------------------------------------------ integration
    def _run(self, teach: np.ndarray | None, h: float, record_every: int = 0, record=None) -> None:
        """Integrate len(teach) sub-steps of h (``teach`` (M, J): Pteach at the sub-step starts; None:
        reproduction, F = 0, with ``record_every`` giving the number of sub-steps). While learning,
        with ``record`` ((M // record_every, J) array), Q at every ``record_every``-th sub-step start
        is stored in it. No checks here: the callers check the state for divergence (NaN/inf
        propagate)."""
        p = self.params
        empty = np.empty((0, self.n_joints))  # for teach/record: one type signature, one compilation
        if teach is None:
            mode = _REPRODUCE_LOCKED if p.reproduction == "locked" else _REPRODUCE_THESIS
            teach, n = empty, record_every
        else:
            mode, teach = _LEARN, np.require(teach, np.float64, "CW")
            n = len(teach)
        rec = empty if record is None else np.require(record, np.float64, "CW")
        _substeps(self._w, self._S, self._c, self._th0, self._psi, teach, n, h, p.gamma, p.mu, p.epsilon, p.eta,
                  p.tau, p.offset_rate, p.coupling == "printed", p.phase_reference == "integral", mode,
                  record_every, rec)
        if record is not None and rec is not record:
            record[...] = rec

    def learn_step(self, teach, dt: float, previous=None) -> None:
        """Learn over one control period ``dt`` (s) ending at the teaching sample ``teach`` (J,):
        eqs. 3.21-3.25 (+ ċ) in sub-steps at ``params.integration_hz``, the teaching signal linearly
        interpolated from ``previous`` (J,) (default: the last ``learn_step``'s sample; on the first
        call, or after ``reproduce_step``, ``teach`` itself: held) to ``teach``. Raises
        ``CpgDiverged`` if the state blew up."""
        teach = np.array(teach, float).reshape(-1)
        _check(teach.shape == (self.n_joints,), f"teach must have {self.n_joints} values, got {teach.shape}")
        _check(bool(np.isfinite(teach).all()), "teach holds NaN/inf")
        m, h = substeps(dt, self.params.integration_hz)
        if previous is not None:
            prev = np.array(previous, float).reshape(-1)
            _check(prev.shape == teach.shape and bool(np.isfinite(prev).all()),
                   f"previous must be {self.n_joints} finite values")
        else:
            prev = teach if self._last_teach is None else self._last_teach
        frac = np.arange(m)[:, None] / m
        self._run(prev + (teach - prev) * frac, h)
        self._last_teach = teach.copy()
        self.time_s += dt
        self.check_finite(h)

    def reproduce_step(self, dt: float) -> None:
        """Run the learned network for one control period ``dt`` (s) with F = 0 (eqs. 3.26-3.28; ω, α
        and c fixed); read the angles with ``output()``."""
        m, h = substeps(dt, self.params.integration_hz)
        self._run(None, h, record_every=m)
        self._last_teach = None
        self.time_s += dt
        self.check_finite()


# ------------------------------------------------------------------------------ initial state
def _as_signal(t, teach) -> tuple[np.ndarray, np.ndarray, float]:
    t = np.asarray(t, float)
    teach = np.array(teach, float)
    if teach.ndim == 1:
        teach = teach[:, None]
    _check(teach.ndim == 2 and teach.shape[0] >= 4 and teach.shape[1] >= 1,
           f"teach must be (T, J) with T >= 4, got shape {teach.shape}")
    _check(t.shape == (teach.shape[0],), f"t has shape {t.shape}, teach {teach.shape}: one time per row")
    _check(bool(np.isfinite(teach).all()) and bool(np.isfinite(t).all()), "t or teach holds NaN/inf")
    dts = np.diff(t)
    dt = float(np.median(dts))
    _check(dt > 0 and float(np.ptp(dts)) <= 1e-3 * dt,
           "teach must be uniformly sampled (t evenly spaced, increasing; see nao_cpg.bag.resample)")
    return t, teach, dt


def _tiled(teach: np.ndarray, dt: float, min_span_s: float = 20.0) -> tuple[np.ndarray, np.ndarray]:
    """The periodic teaching signal repeated to at least ``min_span_s`` (finer FFT bins)."""
    reps = max(int(math.ceil(min_span_s / (teach.shape[0] * dt))), 1)
    q = np.tile(teach, (reps, 1))
    return np.arange(q.shape[0]) * dt, q


def fundamental_frequency(t, teach, min_period_s: float = 0.2, max_period_s: float = 5.0) -> float:
    """The gait's fundamental (Hz): the strongest peak of the summed FFT power of all joints
    (``nao_cpg.bag.analysis.gait_period(method="fft")``) of the teaching signal, repeated
    periodically to >= 20 s for finer bins. A single joint whose second harmonic is its strongest
    component would give twice the gait's frequency: pass ``fundamental_hz`` to ``learn`` when you
    know the gait period (e.g. ``1 / cut_cycles(...).period_s``)."""
    t, teach, dt = _as_signal(t, teach)
    tt, qq = _tiled(teach, dt)
    return 1.0 / analysis.gait_period(tt, qq, min_period_s=min_period_s, max_period_s=max_period_s, method="fft")


def initial_omega(t, teach, params: CpgParameters, fundamental_hz: float | None = None) -> tuple[np.ndarray, float]:
    """(ω (J, N) rad/s, fundamental_hz): the initial frequencies of ``params.init``.
    ``harmonics``: ωᵢ = (i+1)·2π·fundamental_hz for every joint. ``uniform`` (the thesis): per joint,
    N values evenly spread over [lowest, highest] of its N dominant FFT peaks
    (``analysis.dominant_frequencies``) between fundamental/2 and 40 Hz (the thesis' band, Fig.
    4.1.4); a joint with fewer than two peaks gets the band [f, N·f] of its peak (or of the
    fundamental)."""
    t, teach, dt = _as_signal(t, teach)
    f0 = fundamental_frequency(t, teach) if fundamental_hz is None else fundamental_hz
    _check(_is_number(f0) and math.isfinite(f0) and f0 > 0, f"fundamental_hz must be a number > 0, got {f0!r}")
    f0 = float(f0)
    N, J = params.n_oscillators, teach.shape[1]
    if params.init == "harmonics":
        return np.tile(TWO_PI * f0 * np.arange(1, N + 1), (J, 1)), f0
    tt, qq = _tiled(teach, dt)
    freqs, _ = analysis.dominant_frequencies(tt, qq, n=N, fmin=0.5 * f0, fmax=min(40.0, 0.5 / dt))
    out = np.empty((J, N))
    for j in range(J):
        f = freqs[j][np.isfinite(freqs[j])]
        lo, hi = (float(f.min()), float(f.max())) if f.size else (f0, f0)
        if hi <= lo:
            hi = N * lo
        out[j] = TWO_PI * np.linspace(lo, hi, N)
    return out, f0


def component_phases(t, teach, omega) -> np.ndarray:
    """(J, N) ϕ such that teach's component at ωᵢ is |cᵢ| cos(ωᵢ(t − t₀) + ϕᵢ): the angle of the Fourier
    coefficient cᵢ = 2·mean(Pteach·e^{−iωᵢ(t − t₀)}) over the samples (exact for harmonics of a loop of
    whole cycles). Where there is no such component (|cᵢ| below 1e-9 rad or 1e-8 of the joint's
    largest) ϕᵢ = 0 rather than the angle of rounding noise."""
    t, teach, _ = _as_signal(t, teach)
    omega = np.asarray(omega, float)
    tau = t - t[0]
    wave = np.exp(-1j * omega[None, :, :] * tau[:, None, None])
    coef = 2.0 * np.einsum("tj,tjn->jn", teach - teach.mean(axis=0), wave) / len(t)
    amp = np.abs(coef)
    absent = (amp < 1e-9) | (amp < 1e-8 * amp.max(axis=1, keepdims=True))
    return np.where(absent, 0.0, np.angle(coef))


# ------------------------------------------------------------------------------ learning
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
    from stopping learning when it happens to come back to the same value.

    Defaults, measured: on the test signal of ENVIRONMENT.md (one joint) the rule stops after 40 s with
    a reproduction RMS of 0.0012 rad; on the recorded walk (18 joints, 11 cycles) after 55 s, when every
    joint's error is at the floor set by the cycle-to-cycle differences (0.0097 rad for the worst);
    on a synthetic 5-harmonic 18-joint walk after 102 s (the slowest part: the frequencies of the
    weaker harmonics, whose ω-phase dynamics are lightly damped, ringing at ±0.02 rad/s).
    """

    window_s: float = 10.0
    error_tol: float = 1e-3
    omega_tol: float = 0.02
    min_time_s: float = 20.0
    max_time_s: float = 300.0

    def __post_init__(self):
        for f in fields(self):
            v = getattr(self, f.name)
            _check(_is_number(v) and math.isfinite(v) and v >= 0,
                   f"StopRule.{f.name} must be a finite number >= 0, got {v!r}")
            object.__setattr__(self, f.name, float(v))
        _check(self.max_time_s > 0, "StopRule.max_time_s must be > 0")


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


def initial_network(t, teach, params: CpgParameters | None = None, fundamental_hz: float | None = None,
                    joints=None, source: str | None = None) -> HopfCpg:
    """The network ``learn`` starts from: ω from ``initial_omega``; with ``params.init_phase`` every
    oscillator on its limit cycle at the phase of its component (``component_phases``), else at
    x = √μ, y = 0; α = φ = 0; c = the signal's mean (0 if ``offset_rate`` is 0)."""
    params = CpgParameters() if params is None else params
    t, teach, _ = _as_signal(t, teach)
    omega0, f0 = initial_omega(t, teach, params, fundamental_hz)
    x0 = y0 = None
    if params.init_phase:
        # component |c| cos(ωt + ϕ); x = √μ cos(ωt + ϕ), y = √μ sin(ωt + ϕ) solve eqs. 3.9-3.10 on the cycle
        ph0 = component_phases(t, teach, omega0)
        x0, y0 = math.sqrt(params.mu) * np.cos(ph0), math.sqrt(params.mu) * np.sin(ph0)
    return HopfCpg(params, omega0, x=x0, y=y0, offset=teach.mean(axis=0) if params.offset_rate > 0 else None,
                   joints=joints, fundamental_hz=f0, source=source)


_SNAPSHOT_LOOPS = frozenset(2 ** k for k in range(20))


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
    t, teach, dt = _as_signal(t, teach)
    T, J = teach.shape
    cpg = initial_network(t, teach, params, fundamental_hz, joints, source)
    omega0 = cpg.omega.copy()
    m, h = substeps(dt, params.integration_hz)
    loop_s = T * dt
    # Pteach at every sub-step start of one loop, linear between sample k and k+1 (T ≡ 0); the same
    # arithmetic as learn_step's
    nxt = np.roll(teach, -1, axis=0)
    frac = (np.arange(m) / m)[None, :, None]
    teach_sub = (teach[:, None, :] + (nxt - teach)[:, None, :] * frac).reshape(T * m, J)
    n_max = max(int(math.ceil(stop.max_time_s / loop_s - 1e-9)), 1)
    back = max(int(math.ceil(stop.window_s / loop_s - 1e-9)), 1)
    N = params.n_oscillators
    rms = np.empty((n_max, J))
    om_log, al_log = np.empty((n_max, J, N)), np.empty((n_max, J, N))
    c_log = np.empty((n_max, J))
    q_loop = np.empty((T, J))
    snaps: list[Snapshot] = []
    chunk = max(min(T, int(round(1.0 / (cpg.fundamental_hz * dt)))), 1)  # one gait period of samples
    p_t, p_err, p_om = [], [], []
    stopped = "max_time"
    wall0 = time.perf_counter()
    k = 0
    for k in range(n_max):
        t_loop = k * loop_s
        for a in range(0, T, chunk):
            b = min(a + chunk, T)
            cpg._run(teach_sub[a * m:b * m], h, record_every=m, record=q_loop[a:b])
            cpg.time_s = t_loop + b * dt
            cpg.check_finite(h)  # divergence: checked every period
            p_t.append(cpg.time_s)
            p_err.append(np.sqrt(np.mean((teach[a:b] - q_loop[a:b]) ** 2, axis=0)))
            p_om.append(cpg.omega.copy())
        cpg.time_s = (k + 1) * loop_s
        rms[k] = np.sqrt(np.mean((teach - q_loop) ** 2, axis=0))
        om_log[k], al_log[k], c_log[k] = cpg.omega, cpg.alpha, cpg.offset
        if k + 1 in _SNAPSHOT_LOOPS:
            snaps.append(Snapshot(k + 1, t_loop + np.arange(T) * dt, teach.copy(), q_loop.copy()))
        if k >= back and cpg.time_s >= stop.min_time_s - 1e-9:
            d_err = float(np.ptp(rms[k - back:k + 1], axis=0).max())
            d_om = float(np.ptp(om_log[k - back:k + 1], axis=0).max())
            if d_err < stop.error_tol and d_om < stop.omega_tol:
                stopped = "converged"
                break
    wall = time.perf_counter() - wall0
    K = k + 1
    if snaps[-1].loop != K:
        snaps.append(Snapshot(K, (K - 1) * loop_s + np.arange(T) * dt, teach.copy(), q_loop.copy()))
    cpg._last_teach = teach[0].copy()  # learning ended at sample 0 of the next loop
    log = LearningLog(cpg.joints, loop_s, dt, float(cpg.fundamental_hz), omega0, (np.arange(K) + 1) * loop_s,
                      rms[:K].copy(), om_log[:K].copy(), al_log[:K].copy(), c_log[:K].copy(), np.array(p_t),
                      np.array(p_err), np.array(p_om), snaps, stopped, wall)
    return cpg, log


def reproduce(cpg: HopfCpg, seconds: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(t (T,), Q (T, J)): the network run with F = 0 (eqs. 3.26-3.28) for ``seconds``, its output every
    ``dt`` (T = round(seconds/dt) + 1 rows); t[0] = 0 is the network's current state (straight after
    ``learn``: the phase of ``teach[0]``). Advances ``cpg`` in place (``cpg.copy()`` keeps it)."""
    _check(_is_number(seconds) and math.isfinite(seconds) and seconds >= 0, f"seconds must be >= 0, got {seconds!r}")
    substeps(dt, cpg.params.integration_hz)  # validates dt
    n = int(round(seconds / dt)) + 1
    out = np.empty((n, cpg.n_joints))
    for k in range(n):
        out[k] = cpg.output()
        if k + 1 < n:
            cpg.reproduce_step(dt)
    return np.arange(n) * dt, out
