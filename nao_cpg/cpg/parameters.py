"""The constants of a CPG network (``CpgParameters``, thesis symbols as names), the limits on its
integration step and the split of a control period into sub-steps. Why the defaults are what they
are, with the measurements: docs/cpg.md.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from ..fields import bounded, check, check_bounded, is_number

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
            reproduction the rate at which a phase returns, 1/s). Default 3 (τ = 2 against 3:
            docs/cpg.md).
        coupling : str
            ``"phase"`` (default): Cᵢ = sin(ψᵢ − θᵢ − φᵢ), the argument of eq. 3.25 (Righetti &
            Ijspeert); ``"printed"``: Cᵢ = sin(θᵢ − φᵢ), eq. 3.21 as printed in the thesis.
        phase_reference : str
            ψᵢ in eq. 3.25: ``"integral"`` (default) ψᵢ = ∫ Rᵢ dθ₀, or ``"product"`` ψᵢ = Rᵢθ₀ as
            printed (``nao_cpg.cpg.network`` says why).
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
            over with large excursions of ω.
        reproduction : str
            What holds the oscillators' phase relations once learning stops (F = 0).
            ``"thesis"``: eqs. 3.26-3.28 as printed, the learning dynamics without F: τCᵢ added to ẋᵢ
            and φᵢ still adapting (eq. 3.28). ``"locked"`` (default): φᵢ stays at its learned value and
            the coupling turns the phase itself, θ̇ᵢ = ωᵢ + τ sin(ψᵢ − θᵢ − φᵢ) (the same term, applied
            along the cycle: (ẋᵢ, ẏᵢ) += τCᵢ·(−yᵢ, xᵢ)). Why: in "thesis", τCᵢ on ẋᵢ changes θ̇ᵢ by
            τCᵢ·cos θᵢ/rᵢ, which averages out over a cycle, and eq. 3.28 moves φᵢ to whatever phase a
            disturbance left, so the relative phases are neutral: after a push the output keeps a
            changed shape, while "locked" returns to the learned gait (``nao_cpg.cpg.perturb``; the
            whole network's phase stays shifted in both: no autonomous oscillator knows the clock).
        offset_rate : float
            ≥ 0, learning rate of the joint's mean c, learned as a separate term Q = c + Σ αᵢxᵢ with
            ċ = offset_rate·F (the gradient of F²/2, like eq. 3.24), c started at the teaching
            signal's mean. Default 0.5. 0 gives the thesis' Q = Σ αᵢxᵢ exactly (c ≡ 0): the mean must
            then be caught by an oscillator drifting to ω ≈ 0, which costs one oscillator and
            converges slowly.
        integration_hz : float
            Sub-step rate (Hz), ≥ 10; every control period is split into ceil(dt·integration_hz)
            equal sub-steps. Default 1000. A network refuses ω with max |ωᵢ| / integration_hz above
            ``MAX_OMEGA_DT`` (ValueError naming integration_hz).

    ``phase_reference``, ``init_phase``, ``reproduction="locked"`` and ``offset_rate`` are ours; the
    measurements behind every default are in docs/cpg.md. The thesis' choices stay reachable:
    ``CpgParameters(epsilon=0.08, eta=0.02, **THESIS_FORM)``.
    """

    n_oscillators: int = bounded(9, 1, 64, integer=True)
    epsilon: float = bounded(0.9, 0.0, open_low=True)
    eta: float = bounded(0.5, 0.0, open_low=True)
    gamma: float = bounded(8.0, 0.0, open_low=True)
    mu: float = bounded(1.0, 0.0, open_low=True)
    tau: float = bounded(3.0, 0.0)
    coupling: str = "phase"
    phase_reference: str = "integral"
    init: str = "harmonics"
    init_phase: bool = True
    reproduction: str = "locked"
    offset_rate: float = bounded(0.5, 0.0)
    integration_hz: float = bounded(1000.0, 10.0, unit="Hz")

    def __post_init__(self):
        check_bounded(self)
        check(self.coupling in COUPLINGS, f"coupling must be one of {COUPLINGS}, got {self.coupling!r}")
        check(self.phase_reference in PHASE_REFERENCES,
              f"phase_reference must be one of {PHASE_REFERENCES}, got {self.phase_reference!r}")
        check(self.init in INITS, f"init must be one of {INITS}, got {self.init!r}")
        check(self.reproduction in REPRODUCTIONS,
              f"reproduction must be one of {REPRODUCTIONS}, got {self.reproduction!r}")
        check(isinstance(self.init_phase, (bool, np.bool_)),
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
    check(is_number(dt) and math.isfinite(dt) and dt > 0, f"dt must be a finite number > 0, got {dt!r}")
    m = max(int(math.ceil(dt * integration_hz - 1e-9)), 1)
    return m, dt / m
