"""The integration loop of the network, compiled by numba: n sub-steps of h for every joint.

A sub-step is a Lie splitting: first an explicit Euler step of the forcing and learning terms
(ε F, τ Cᵢ, eqs. 3.23-3.25, ċ, evaluated at the state at the start of the sub-step), then the exact
flow of the plain Hopf oscillator (eqs. 3.9-3.10: rotation by ωᵢh and the closed-form radial solution
r² ← μr²/(r² + (μ − r²)e^{−2γμh})). The Hopf part is exact at any h, so the integrator adds no
amplitude or frequency error of its own and the learned ω is the signal's. The loops are scalar
(joints x oscillators) because as numpy calls on (J, N) arrays of ~100 elements they were nearly all
per-call overhead; the cost per sub-step is in docs/cpg.md.

The state is passed as arrays updated in place: w (J, N) complex = −y + i·x (so θ = angle(w) and the
Hopf flow rotates w by e^{iωh}), S = (ω, α, φ) stacked (3, J, N), c (J,), θ₀ unwrapped (J,), ψ (J, N).
"""
from __future__ import annotations

import math

from numba import njit

from .parameters import TWO_PI

#: Modes of ``substeps_kernel``: learning (F from the teaching signal) or one of the two
#: reproductions (F = 0).
LEARN, REPRODUCE_THESIS, REPRODUCE_LOCKED = 0, 1, 2


@njit(cache=True, error_model="numpy")  # error_model: x/0 gives inf/NaN as in numpy instead of raising
def _output(w, al, c, j):
    """Q = c + Σ αᵢ xᵢ of joint j."""
    Q = 0.0
    for i in range(w.shape[1]):
        Q += al[j, i] * w[j, i].imag
    Q += c[j]
    return Q


@njit(cache=True, error_model="numpy")
def _continue_theta0(w, om, th0u, psi, j, th_0, integral):
    """θ₀ of joint j continued by the wrapped change of oscillator 0's phase since ``th_0`` (its phase
    at the start of the sub-step), ψᵢ with it when ``integral`` (ψᵢ = ∫ Rᵢ dθ₀); returns the new phase."""
    th_1 = math.atan2(w[j, 0].imag, w[j, 0].real)
    d = (th_1 - th_0 + math.pi) % TWO_PI - math.pi
    th0u[j] += d
    if integral:
        for i in range(w.shape[1]):
            psi[j, i] += om[j, i] / om[j, 0] * d
    return th_1


@njit(cache=True, error_model="numpy")
def substeps_kernel(w, S, c, th0u, psi, teach, n, h, gamma, mu, epsilon, eta, tau, offset_rate, printed,
                    integral, mode, record_every, record, cadence, body_tau, body_phase, body_omega, lag):
    """n sub-steps of h, updating the state (w, S, c, θ₀, ψ: the module docstring) in place.
    ``printed``/``integral`` select the coupling and the reference phase, ``mode`` one of LEARN,
    REPRODUCE_THESIS, REPRODUCE_LOCKED. teach (n, J) is read only when learning; record
    ((n // record_every, J), or (0, J): nothing recorded) gets Q at every record_every-th sub-step
    start. Reproducing, every ω turns ``cadence`` times as fast, and with ``body_tau`` > 0 each
    joint's oscillator 0 is pulled to the body rhythm: θ̇₀ += body_tau·sin(Θ + lagⱼ − θ₀), Θ starting
    at ``body_phase`` and turning at cadence·``body_omega``."""
    J, N = w.shape
    om, al, ph = S[0], S[1], S[2]
    E = math.exp(-2.0 * gamma * mu * h)
    one_E_mu = (1.0 - E) / mu
    h_tau = h * tau
    h_eps, h_eta, h_off = h * epsilon, h * eta, h * offset_rate
    learning = mode == LEARN
    locked = mode == REPRODUCE_LOCKED
    recording = learning and record.shape[0] > 0
    body = not learning and body_tau > 0.0
    h_body, hb_tau = h * cadence * body_omega, h * body_tau
    for j in range(J):  # the joints are independent: each one's sub-steps in turn
        th_0 = math.atan2(w[j, 0].imag, w[j, 0].real)
        for k in range(n):
            if learning:
                Q = _output(w, al, c, j)                          # Q = c + Σ αᵢ xᵢ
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
                turn = s * h_tau + h * om[j, i] * cadence if locked else h * om[j, i] * cadence
                if body and i == 0:                               # Righetti & Ijspeert 2006: one rhythm
                    turn += hb_tau * math.sin(body_phase + k * h_body + lag[j] - th0u[j])
                cr, ci = math.cos(turn) * scale, math.sin(turn) * scale
                w[j, i] = complex(wr * cr - wi * ci, wr * ci + wi * cr)
            if learning:
                c[j] += h_off * F                                 # ċ = offset_rate·F
            th_0 = _continue_theta0(w, om, th0u, psi, j, th_0, integral)
