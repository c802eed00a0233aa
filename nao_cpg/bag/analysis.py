"""What the thesis did with the recorded joint angles (ch. 4.1), in numpy: resample to a uniform
rate, Matlab-``interp``-style lowpass interpolation ("4 intermediate points", Fig. 4.1.3), the gait
period, whole gait cycles with their minimum/maximum per joint (the legends of Figs. 4.1.1-4.1.3),
and the FFT's dominant frequencies and amplitudes per joint (Fig. 4.1.4).

Signals are ``t`` (T,) in seconds and ``x`` (T,) or (T, J), one column per joint.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def _as_2d(x) -> tuple[np.ndarray, bool]:
    x = np.asarray(x, float)
    return (x[:, None], True) if x.ndim == 1 else (x, False)


def _clean(t, x) -> tuple[np.ndarray, np.ndarray]:
    """Sorted by time, repeated times dropped (keeping the first)."""
    t = np.asarray(t, float)
    if t.ndim != 1 or t.shape[0] != np.shape(x)[0]:
        raise ValueError(f"t has shape {t.shape}, x has {np.shape(x)}: one time per row of x")
    order = np.argsort(t, kind="stable")
    t, x = t[order], np.asarray(x, float)[order]
    keep = np.concatenate(([True], np.diff(t) > 0))
    if keep.sum() < 2:
        raise ValueError("need at least two samples at different times")
    return t[keep], x[keep]


def resample(t, x, rate_hz: float, t_start: float | None = None, t_end: float | None = None,
             kind: str = "linear") -> tuple[np.ndarray, np.ndarray]:
    """``x(t)`` on the uniform grid ``t_start, t_start + 1/rate_hz, ... <= t_end`` (default: the
    data's span), by linear interpolation (``kind="linear"``) or a cubic spline (``"cubic"``)."""
    if not rate_hz > 0:
        raise ValueError(f"rate_hz must be > 0, got {rate_hz}")
    t, x = _clean(t, x)
    x2, flat = _as_2d(x)
    a = t[0] if t_start is None else float(t_start)
    b = t[-1] if t_end is None else float(t_end)
    n = int(np.floor((b - a) * rate_hz + 1e-9)) + 1
    tu = a + np.arange(n) / rate_hz
    if kind == "linear":
        xu = np.column_stack([np.interp(tu, t, x2[:, j]) for j in range(x2.shape[1])])
    elif kind == "cubic":
        from scipy.interpolate import CubicSpline
        xu = CubicSpline(t, x2, axis=0, extrapolate=False)(tu)
    else:
        raise ValueError(f"kind must be linear or cubic, got {kind!r}")
    return tu, (xu[:, 0] if flat else xu)


def _interp_filters(r: int, half: int, alpha: float) -> np.ndarray:
    """(r, 2 half) taps: row k predicts x(n + k/r) from x(n-half+1) ... x(n+half), least-squares optimal
    for a signal band-limited to ``alpha`` x Nyquist (the design of Matlab's ``interp``)."""
    offsets = np.arange(-half + 1, half + 1, dtype=float)
    R = np.sinc(alpha * (offsets[:, None] - offsets[None, :]))  # autocorrelation of the band-limited signal
    taps = np.zeros((r, 2 * half))
    taps[0, half - 1] = 1.0  # the original samples are kept
    for k in range(1, r):
        taps[k] = np.linalg.solve(R, np.sinc(alpha * (k / r - offsets)))
    return taps


def interp_lowpass(t, x, intermediate: int = 4, half: int = 4,
                   alpha: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """Lowpass interpolation as Matlab's ``interp(x, r, l, alpha)`` with ``r = intermediate + 1``:
    ``intermediate`` new points between each pair of samples (the thesis: 4), each computed from the
    ``2 half`` nearest samples (``half`` is Matlab's ``l``) by the filter that is least-squares
    optimal for a signal band-limited to ``alpha`` x the Nyquist rate; the original samples are kept
    exactly; the ends are extended by point reflection (as Matlab does). ``t`` must be (close to)
    uniform. Returns the ``r (T-1) + 1`` points from ``t[0]`` to ``t[-1]`` (Matlab also returns
    ``r - 1`` points past the last sample)."""
    r = int(intermediate) + 1
    if r < 1 or half < 1 or not 0 < alpha <= 1:
        raise ValueError("intermediate >= 0, half >= 1 and 0 < alpha <= 1 are needed")
    t, x = _clean(t, x)
    dt = np.diff(t)
    if np.ptp(dt) > 0.05 * np.median(dt):
        raise ValueError("interp_lowpass needs uniformly sampled data: resample() it first")
    x2, flat = _as_2d(x)
    n = x2.shape[0]
    half = min(half, n - 1)
    taps = _interp_filters(r, half, alpha)
    left = 2 * x2[0] - x2[half - 1:0:-1] if half > 1 else np.zeros((0, x2.shape[1]))
    right = 2 * x2[-1] - x2[-2:-half - 1:-1]
    padded = np.vstack((left, x2, right))  # padded[i + half - 1] = x[i]
    windows = np.stack([padded[i:i + n - 1] for i in range(2 * half)], axis=1)  # (n-1, 2 half, J)
    y = np.einsum("kj,njc->nkc", taps, windows).reshape((n - 1) * r, x2.shape[1])
    y = np.vstack((y, x2[-1:]))
    tn = t[0] + np.arange((n - 1) * r + 1) * (t[-1] - t[0]) / ((n - 1) * r)
    return tn, (y[:, 0] if flat else y)


def _uniform(t, x) -> tuple[np.ndarray, np.ndarray, float]:
    t, x = _clean(t, x)
    dt = float(np.median(np.diff(t)))
    if np.ptp(np.diff(t)) > 0.05 * dt:
        t, x = resample(t, x, 1.0 / dt)
    return t, x, dt


def _parabolic(y: np.ndarray, k: int) -> tuple[float, float]:
    """Vertex (offset from k in bins, value) of the parabola through y[k-1], y[k], y[k+1]."""
    if k <= 0 or k >= len(y) - 1:
        return 0.0, float(y[k])
    a, b, c = y[k - 1], y[k], y[k + 1]
    den = a - 2 * b + c
    if den == 0:
        return 0.0, float(b)
    d = 0.5 * (a - c) / den
    return float(d), float(b - 0.25 * (a - c) * d)


def autocorrelation(x, unbiased: bool = True) -> np.ndarray:
    """Mean over the columns of their normalised autocorrelations, lags 0..T-1 (``unbiased``: each
    lag's sum divided by the number of its terms, so a periodic signal's peaks do not shrink with lag)."""
    x2, _ = _as_2d(x)
    x2 = x2 - x2.mean(axis=0)
    keep = x2.std(axis=0) > 1e-9
    if not keep.any():
        raise ValueError("the signal is constant: no period")
    x2 = x2[:, keep]
    n = x2.shape[0]
    spec = np.fft.rfft(x2, 2 * n, axis=0)
    ac = np.fft.irfft(np.abs(spec) ** 2, axis=0)[:n]
    if unbiased:
        ac = ac / (n - np.arange(n))[:, None]
    return (ac / ac[0]).mean(axis=1)


def gait_period(t, x, min_period_s: float = 0.2, max_period_s: float = 5.0, method: str = "autocorr",
                peak_fraction: float = 0.8) -> float:
    """The period [s] of the (multi-joint) signal: with ``autocorr`` the first lag in
    [min_period_s, max_period_s] whose autocorrelation peak is at least ``peak_fraction`` of the
    highest one there (so a multiple of the period is not taken for it), refined between samples;
    with ``fft`` 1 / the strongest frequency of the summed power spectrum in that band.
    Use the leg joints of a walk: their fundamental is the stride (two steps)."""
    t, x, dt = _uniform(t, x)
    if t[-1] - t[0] < 1.5 * min_period_s:
        raise ValueError(f"{t[-1] - t[0]:.3f} s of data is too short to find a period >= {min_period_s} s")
    if method == "autocorr":
        ac = autocorrelation(x)
        half = len(ac) // 2  # lags up to half the data: beyond, too few terms for a stable estimate
        lo = max(int(np.ceil(min_period_s / dt)), 1)
        hi = min(int(np.floor(max_period_s / dt)), half - 1)
        peaks = [k for k in range(lo, hi + 1) if ac[k] > ac[k - 1] and ac[k] >= ac[k + 1] and ac[k] > 0]
        if not peaks:
            raise ValueError(f"no periodicity between {min_period_s} and {max_period_s} s in the signal")
        best = max(ac[k] for k in peaks)
        k = next(k for k in peaks if ac[k] >= peak_fraction * best)
        lag = k + _parabolic(ac, k)[0]
        # refine on the m-th multiple of the period, the farthest one within half the data: m x finer
        m = int((half - 1) // lag)
        if m > 1:
            w = max(int(lag / 4), 1)
            c = int(round(m * lag))
            km = c - w + int(np.argmax(ac[c - w:c + w + 1]))
            if 0 < km < half - 1:
                lag = (km + _parabolic(ac, km)[0]) / m
        return lag * dt
    if method == "fft":
        freqs, amp = spectrum(t, x)
        power = (amp ** 2).sum(axis=1)
        band = (freqs >= 1.0 / max_period_s) & (freqs <= 1.0 / min_period_s)
        if not band.any() or power[band].max() <= 0:
            raise ValueError(f"no spectral peak between {min_period_s} and {max_period_s} s")
        k = int(np.flatnonzero(band)[np.argmax(power[band])])
        d, _ = _parabolic(power, k)
        return 1.0 / (freqs[k] + d * (freqs[1] - freqs[0]))
    raise ValueError(f"method must be autocorr or fft, got {method!r}")


@dataclass
class Cycles:
    """Whole gait cycles cut from a signal: cycle k spans [start_s[k], start_s[k] + period_s];
    ``samples`` (K, S, J) holds each cycle on ``phase_t`` (S,) = 0, P/S, ... (P - P/S)."""
    period_s: float
    start_s: np.ndarray
    phase_t: np.ndarray
    samples: np.ndarray

    @property
    def count(self) -> int:
        return self.samples.shape[0]

    @property
    def minimum(self) -> np.ndarray:
        """(J,) the lowest angle of each joint over all cycles (the thesis' figure legends)."""
        return self.samples.min(axis=(0, 1))

    @property
    def maximum(self) -> np.ndarray:
        return self.samples.max(axis=(0, 1))

    @property
    def mean_cycle(self) -> np.ndarray:
        """(S, J) the average cycle."""
        return self.samples.mean(axis=0)

    def series(self) -> tuple[np.ndarray, np.ndarray]:
        """The cycles back to back as one signal (t from start_s[0], K*S samples)."""
        t = (np.arange(self.count)[:, None] * self.period_s + self.phase_t[None, :]).reshape(-1) + self.start_s[0]
        return t, self.samples.reshape(-1, self.samples.shape[2])


def cut_cycles(t, x, period_s: float | None = None, reference: int = 0, samples_per_cycle: int | None = None,
               max_cycles: int | None = None, **period_kw) -> Cycles:
    """Cut the signal into whole cycles of ``period_s`` (default: ``gait_period(t, x)``), the first
    starting where column ``reference`` first crosses its mean upwards; every cycle resampled to
    ``samples_per_cycle`` points (default: period / the sampling interval)."""
    t, x = _clean(t, x)
    x2, _ = _as_2d(x)
    if period_s is None:
        period_s = gait_period(t, x2, **period_kw)
    dt = float(np.median(np.diff(t)))
    ref = x2[:, reference] - x2[:, reference].mean()
    up = np.flatnonzero((ref[:-1] < 0) & (ref[1:] >= 0))
    if up.size:
        i = up[0]
        t_start = t[i] + (0 - ref[i]) * (t[i + 1] - t[i]) / (ref[i + 1] - ref[i])
    else:
        t_start = t[0]
    k_max = int(np.floor((t[-1] - t_start) / period_s + 1e-9))
    if max_cycles is not None:
        k_max = min(k_max, max_cycles)
    if k_max < 1:
        raise ValueError(f"{t[-1] - t[0]:.3f} s of data holds no whole cycle of {period_s:.3f} s")
    s = samples_per_cycle or max(int(round(period_s / dt)), 2)
    phase_t = np.arange(s) * period_s / s
    starts = t_start + np.arange(k_max) * period_s
    grid = (starts[:, None] + phase_t[None, :]).reshape(-1)
    samples = np.column_stack([np.interp(grid, t, x2[:, j]) for j in range(x2.shape[1])])
    return Cycles(float(period_s), starts, phase_t, samples.reshape(k_max, s, x2.shape[1]))


def spectrum(t, x, window: str = "hann", pad: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """(freqs (F,) [Hz], amplitude (F, J)): the single-sided amplitude spectrum of each column, mean
    removed, windowed (``hann`` or ``rect``) and zero-padded ``pad`` times, scaled so that a sine of
    amplitude A shows a peak of height A."""
    t, x, dt = _uniform(t, x)
    x2, _ = _as_2d(x)
    x2 = x2 - x2.mean(axis=0)
    n = x2.shape[0]
    w = np.hanning(n) if window == "hann" else np.ones(n) if window == "rect" else None
    if w is None:
        raise ValueError(f"window must be hann or rect, got {window!r}")
    nfft = int(2 ** np.ceil(np.log2(n * max(pad, 1))))
    amp = np.abs(np.fft.rfft(x2 * w[:, None], nfft, axis=0)) * 2.0 / w.sum()
    return np.fft.rfftfreq(nfft, dt), amp


def dominant_frequencies(t, x, n: int = 10, fmin: float = 0.0, fmax: float | None = None,
                         min_relative: float = 0.01, **spectrum_kw) -> tuple[np.ndarray, np.ndarray]:
    """(freqs (J, n) [Hz], amplitudes (J, n)): the ``n`` strongest spectral peaks of each column in
    [fmin, fmax], strongest first, peaks below ``min_relative`` x the strongest and the window's side
    lobes next to a stronger peak left out (NaN-padded).
    Frequencies are refined between FFT bins. The thesis found 8-10 per joint, in 0-40 Hz (Fig. 4.1.4)."""
    freqs, amp = spectrum(t, x, **spectrum_kw)
    df = freqs[1] - freqs[0]
    t_span = len(np.asarray(t)) * float(np.median(np.diff(np.asarray(t, float))))
    lobe_hz = 6.0 / t_span  # Hann side lobes beyond 6 bins of a peak are below 0.1 % of it
    side_lobe = 0.035 if spectrum_kw.get("window", "hann") == "hann" else 0.25
    band = (freqs >= fmin) & (freqs <= (fmax if fmax is not None else freqs[-1]))
    J = amp.shape[1]
    out_f, out_a = np.full((J, n), np.nan), np.full((J, n), np.nan)
    for j in range(J):
        a = amp[:, j]
        k = np.flatnonzero(band[1:-1] & (a[1:-1] > a[:-2]) & (a[1:-1] >= a[2:])) + 1
        if not k.size:
            continue
        k = k[np.argsort(a[k])[::-1]]
        k = k[a[k] >= min_relative * a[k[0]]]
        kept: list[int] = []
        for kk in k:  # a window side lobe: near a stronger peak and below the window's side-lobe level
            if any(abs(kk - kp) * df < lobe_hz and a[kk] < side_lobe * a[kp] for kp in kept):
                continue
            kept.append(int(kk))
            if len(kept) == n:
                break
        for m, kk in enumerate(kept):
            d, peak = _parabolic(a, kk)
            out_f[j, m], out_a[j, m] = freqs[kk] + d * df, peak
    return out_f, out_a


def _moving_std(x: np.ndarray, n: int) -> np.ndarray:
    """(T, J) standard deviation of each column over a centred window of n samples (shrunk at the ends)."""
    kernel = np.ones(n)
    count = np.convolve(np.ones(x.shape[0]), kernel, mode="same")[:, None]
    x = x - x.mean(axis=0)  # keeps the variance below from cancelling catastrophically
    s1 = np.column_stack([np.convolve(x[:, j], kernel, mode="same") for j in range(x.shape[1])]) / count
    s2 = np.column_stack([np.convolve(x[:, j] ** 2, kernel, mode="same") for j in range(x.shape[1])]) / count
    return np.sqrt(np.maximum(s2 - s1 ** 2, 0.0))


def walking_span(t: np.ndarray, q: np.ndarray, smooth_s: float = 1.0,
                 activity_fraction: float = 0.2) -> tuple[float, float]:
    """(t0, t1): the longest span where the joints move. Activity is the sum over the joints of each
    angle's standard deviation over a centred ``smooth_s`` window (insensitive to a constant posture
    and to sample noise); the span is where it exceeds ``activity_fraction`` x its maximum, gaps
    shorter than ``smooth_s`` bridged. ``t`` uniform, ``q`` (T, J)."""
    dt = float(np.median(np.diff(t)))
    n = max(int(round(smooth_s / dt)), 3)
    activity = _moving_std(q, n).sum(axis=1)
    peak = float(activity.max())
    if not peak > 1e-6:
        raise ValueError("the joints do not move: no walking in the recording")
    on = np.flatnonzero(activity > activity_fraction * peak)
    breaks = np.flatnonzero(np.diff(on) * dt > smooth_s)
    runs = np.split(on, breaks + 1)
    best = max(runs, key=lambda r: t[r[-1]] - t[r[0]])
    return float(t[best[0]]), float(t[best[-1]])


def _too_little(what: str, min_cycles: int) -> ValueError:
    return ValueError(f"too little walking for {min_cycles} whole steady gait cycles: {what}")

@dataclass
class SteadyWalk:
    """The steady part of a recorded walk: ``cycles`` (whole gait cycles of ``period_s``) spanning
    ``t_start``..``t_end``; ``walking`` the detected walking span (None when the window was given)."""
    cycles: Cycles
    period_s: float
    t_start: float
    t_end: float
    walking: tuple[float, float] | None


def steady_cycles(t, q, reference: int = 0, steady: tuple[float, float] | None = None, drop_cycles: int = 1,
                  min_cycles: int = 2, smooth_s: float = 1.0, activity_fraction: float = 0.2) -> SteadyWalk:
    """The whole steady gait cycles of a walk from standing (stand, accelerate, walk, stop, stand);
    ``t`` uniform (s), ``q`` (T, J), cycles start where column ``reference`` crosses its mean upwards.

    ``steady=None``: detected. The walking span is the longest stretch where the joints move
    (``walking_span``); the gait period is found in it (``gait_period``); ``smooth_s / 2`` (how far
    the moving window widens the span) plus ``drop_cycles`` periods are dropped at each end (the
    start and stop transients); the period is re-estimated on the trimmed window when it holds at
    least three periods; the window is cut into whole cycles (``cut_cycles``).
    ``steady=(t0, t1)``: the whole cycles within that span.
    Fewer than ``min_cycles`` whole cycles: ValueError saying how much walking there was."""
    t, q = np.asarray(t, float), _as_2d(q)[0]
    walking = None
    if steady is None:
        w0, w1 = walking = walking_span(t, q, smooth_s, activity_fraction)
        inside = (t >= w0) & (t <= w1)
        try:
            period0 = gait_period(t[inside], q[inside])
        except ValueError as e:
            raise _too_little(f"{w1 - w0:.2f} s of motion ({w0:.2f}-{w1:.2f} s) show no gait period ({e})",
                              min_cycles) from e
        a = w0 + smooth_s / 2 + drop_cycles * period0
        b = w1 - smooth_s / 2 - drop_cycles * period0
        if b - a < min_cycles * period0:
            raise _too_little(f"{w1 - w0:.2f} s of motion ({w0:.2f}-{w1:.2f} s) with a period of {period0:.3f} s "
                              f"leave {max(b - a, 0.0):.2f} s after dropping {drop_cycles} start/stop cycle(s) "
                              f"at each end", min_cycles)
    else:
        a, b = (float(v) for v in steady)
        if not b > a:
            raise ValueError(f"steady=({a}, {b}) is not a time span")
        period0 = None
    window = (t >= a) & (t <= b)
    if window.sum() < 4:
        raise _too_little(f"the steady window {a:.2f}-{b:.2f} s holds {window.sum()} samples", min_cycles)
    tw, qw = t[window], q[window]
    period = period0
    # the trimmed window's own period: its lags up to half the window must hold one whole period
    if period0 is None or tw[-1] - tw[0] >= 3 * period0:
        kw = {} if period0 is None else {"min_period_s": 0.5 * period0, "max_period_s": 1.5 * period0}
        try:
            period = gait_period(tw, qw, **kw)
        except ValueError as e:
            if period0 is None:
                raise _too_little(f"the steady window {a:.2f}-{b:.2f} s shows no gait period ({e})", min_cycles) from e
    try:
        cycles = cut_cycles(tw, qw, period, reference=reference)
    except ValueError as e:
        raise _too_little(str(e), min_cycles) from e
    if cycles.count < min_cycles:
        raise _too_little(f"the steady window {a:.2f}-{b:.2f} s holds {cycles.count} whole cycle(s) of "
                          f"{period:.3f} s", min_cycles)
    t_start, t_end = float(cycles.start_s[0]), float(cycles.start_s[-1] + period)
    return SteadyWalk(cycles, float(period), t_start, t_end, walking)
