"""Where learning starts: the teaching signal checked and its gait's fundamental found, the initial
frequencies (``CpgParameters.init``) and phases (``CpgParameters.init_phase``) of the oscillators, and
the network built from them (``initial_network``)."""
from __future__ import annotations

import math

import numpy as np

from nao_cpg.bag import analysis

from .network import HopfCpg
from ..fields import check, is_number
from .parameters import TWO_PI, CpgParameters


def as_signal(t, teach) -> tuple[np.ndarray, np.ndarray, float]:
    """(t (T,), teach (T, J), dt): a teaching signal checked (ValueError naming the problem): at least
    4 finite samples, one time per row, uniformly spaced; a (T,) signal becomes one joint."""
    t = np.asarray(t, float)
    teach = np.array(teach, float)
    if teach.ndim == 1:
        teach = teach[:, None]
    check(teach.ndim == 2 and teach.shape[0] >= 4 and teach.shape[1] >= 1,
          f"teach must be (T, J) with T >= 4, got shape {teach.shape}")
    check(t.shape == (teach.shape[0],), f"t has shape {t.shape}, teach {teach.shape}: one time per row")
    check(bool(np.isfinite(teach).all()) and bool(np.isfinite(t).all()), "t or teach holds NaN/inf")
    dts = np.diff(t)
    dt = float(np.median(dts))
    check(dt > 0 and float(np.ptp(dts)) <= 1e-3 * dt,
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
    t, teach, dt = as_signal(t, teach)
    tt, qq = _tiled(teach, dt)
    return 1.0 / analysis.gait_period(tt, qq, min_period_s=min_period_s, max_period_s=max_period_s, method="fft")


def initial_omega(t, teach, params: CpgParameters, fundamental_hz: float | None = None) -> tuple[np.ndarray, float]:
    """(ω (J, N) rad/s, fundamental_hz): the initial frequencies of ``params.init``.
    ``harmonics``: ωᵢ = (i+1)·2π·fundamental_hz for every joint. ``uniform`` (the thesis): per joint,
    N values evenly spread over [lowest, highest] of its N dominant FFT peaks
    (``analysis.dominant_frequencies``) between fundamental/2 and 40 Hz (the thesis' band, Fig.
    4.1.4); a joint with fewer than two peaks gets the band [f, N·f] of its peak (or of the
    fundamental)."""
    t, teach, dt = as_signal(t, teach)
    f0 = fundamental_frequency(t, teach) if fundamental_hz is None else fundamental_hz
    check(is_number(f0) and math.isfinite(f0) and f0 > 0, f"fundamental_hz must be a number > 0, got {f0!r}")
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
    t, teach, _ = as_signal(t, teach)
    omega = np.asarray(omega, float)
    tau = t - t[0]
    wave = np.exp(-1j * omega[None, :, :] * tau[:, None, None])
    coef = 2.0 * np.einsum("tj,tjn->jn", teach - teach.mean(axis=0), wave) / len(t)
    amp = np.abs(coef)
    absent = (amp < 1e-9) | (amp < 1e-8 * amp.max(axis=1, keepdims=True))
    return np.where(absent, 0.0, np.angle(coef))


def initial_network(t, teach, params: CpgParameters | None = None, fundamental_hz: float | None = None,
                    joints=None, source: str | None = None) -> HopfCpg:
    """The network ``learn`` starts from: ω from ``initial_omega``; with ``params.init_phase`` every
    oscillator on its limit cycle at the phase of its component (``component_phases``), else at
    x = √μ, y = 0; α = φ = 0; c = the signal's mean (0 if ``offset_rate`` is 0)."""
    params = CpgParameters() if params is None else params
    t, teach, _ = as_signal(t, teach)
    omega0, f0 = initial_omega(t, teach, params, fundamental_hz)
    x0 = y0 = None
    if params.init_phase:
        # component |c| cos(ωt + ϕ); x = √μ cos(ωt + ϕ), y = √μ sin(ωt + ϕ) solve eqs. 3.9-3.10 on the cycle
        ph0 = component_phases(t, teach, omega0)
        x0, y0 = math.sqrt(params.mu) * np.cos(ph0), math.sqrt(params.mu) * np.sin(ph0)
    return HopfCpg(params, omega0, x=x0, y=y0, offset=teach.mean(axis=0) if params.offset_rate > 0 else None,
                   joints=joints, fundamental_hz=f0, source=source)
