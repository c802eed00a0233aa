"""The thesis' Figs. 4.1.1-4.1.4 from a recorded walk: the joint trajectories of the steady walk with
their minimum/maximum, the whole gait cycles overlaid, the Matlab-``interp`` lowpass interpolation
(4 intermediate points) and the amplitude spectrum with its dominant frequencies.

    from nao_cpg.figures.gait import reference_gait_figures
    summary = reference_gait_figures("runs/walk1", "runs/walk1/figures")
    print(summary.format())            # period, cycles, min/max and dominant frequencies per joint

The numbers come from ``nao_cpg.bag.analysis``; this module only picks the steady window and draws.
Rendering uses ``matplotlib.figure.Figure`` on an Agg canvas: no display, no pyplot state.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from nao_cpg import bag

FIGURE_JOINTS = ("LShoulderPitch", "LElbowRoll", "LHipRoll", "LHipPitch")

FIGURE_FILES = ("fig_4_1_1_trajectories.png", "fig_4_1_2_cycles.png", "fig_4_1_3_interpolation.png",
                "fig_4_1_4_fft.png")


@dataclass
class GaitSummary:
    """What the four figures show, as numbers (angles in rad, times in s of bag time)."""
    period_s: float                    # the gait period (one stride) found in the steady window
    n_cycles: int                      # whole steady gait cycles used
    t_start: float                     # the steady window: n_cycles whole cycles from t_start to t_end
    t_end: float
    joints: tuple[str, ...]
    minimum: dict[str, float]          # per joint over the steady cycles
    maximum: dict[str, float]
    dominant_hz: dict[str, list[float]]         # the strongest spectral peaks per joint, strongest first
    dominant_amplitude: dict[str, list[float]]  # their amplitudes (a sine of amplitude A shows A)
    figures: list[Path]
    walking: tuple[float, float] | None = None  # the detected walking span (None if steady was given)

    def format(self) -> str:
        """A few lines for a terminal or a report."""
        lines = [f"gait period {self.period_s:.4f} s ({1.0 / self.period_s:.3f} Hz), {self.n_cycles} whole "
                 f"steady cycles in {self.t_start:.2f}-{self.t_end:.2f} s"]
        if self.walking is not None:
            lines[0] += f" (walking detected in {self.walking[0]:.2f}-{self.walking[1]:.2f} s)"
        width = max(len(j) for j in self.joints)
        for j in self.joints:
            peaks = ", ".join(f"{f:.3f} Hz ({a:.3g} rad)"
                              for f, a in zip(self.dominant_hz[j], self.dominant_amplitude[j]))
            lines.append(f"  {j:<{width}}  min {self.minimum[j]:+.4f}  max {self.maximum[j]:+.4f} rad   "
                         f"peaks {peaks}")
        lines += [f"  {p}" for p in self.figures]
        return "\n".join(lines)


# ------------------------------------------------------------------------------ the figures
def _figure(nrows: int, ncols: int, width: float, height: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig, np.atleast_1d(fig.subplots(nrows, ncols, squeeze=False)).reshape(-1)


def _legend_outside(ax) -> None:
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", frameon=False)


def _min_max_lines(ax, lo: float, hi: float, label: str = "") -> None:
    ax.axhline(hi, color="tab:red", ls="--", lw=1.0, label=f"max{label} {hi:+.4f} rad")
    ax.axhline(lo, color="tab:blue", ls="--", lw=1.0, label=f"min{label} {lo:+.4f} rad")


def _save(fig, path: Path, dpi: int) -> Path:
    fig.savefig(path, dpi=dpi)
    return path


def _label(ax, joint: str, ylabel: str) -> None:
    """One joint's axes: its name, the quantity, the legend beside it."""
    ax.set_title(joint, fontsize="medium", loc="left")
    ax.set_ylabel(ylabel)
    _legend_outside(ax)


def _save_column(fig, axes, xlabel: str, title: str, path: Path, dpi: int) -> Path:
    """A figure of one joint per row: the time or frequency axis under the last, the title on top."""
    axes[-1].set_xlabel(xlabel)
    fig.suptitle(title)
    return _save(fig, path, dpi)


def reference_gait_figures(bag_path, out_dir, joints=FIGURE_JOINTS, steady=None, *, rate_hz: float | None = None,
                           drop_cycles: int = 1, min_cycles: int = 2, smooth_s: float = 1.0,
                           activity_fraction: float = 0.2, fft_max_hz: float = 5.0, n_dominant: int = 3,
                           intermediate: int = 4, shown_cycles: float = 2.0, dpi: int = 110) -> GaitSummary:
    """Write the Fig. 4.1.1-4.1.4 analogues of the walk recorded in ``bag_path`` (its joint_states) to
    ``out_dir`` (created) and return their numbers.

    The steady window
        ``steady=None``: detected. The bag is a walk from standing (stand, accelerate, walk, stop,
        stand): the walking span is the longest stretch where the joints move (``bag.walking_span``: the
        summed moving standard deviation of the ``joints`` over ``smooth_s`` above
        ``activity_fraction`` x its maximum); the gait period is found in it (``bag.gait_period``);
        then ``smooth_s / 2`` (how far the moving window widens the span) plus ``drop_cycles``
        periods are dropped at each end (the start and stop transients), and the window is cut into
        whole cycles (``bag.cut_cycles``, starting where the reference joint — LHipPitch if shown,
        else the first — crosses its mean upwards); the period is re-estimated on the trimmed window
        when it is long enough.
        ``steady=(t0, t1)``: the whole cycles within that span of bag time.
        Fewer than ``min_cycles`` whole cycles raises ValueError saying how much walking there was.

    Keyword arguments
        rate_hz        resampling rate (default: the bag's median joint_states rate)
        fft_max_hz     the spectrum's band, plotted and searched for the ``n_dominant`` peaks
        intermediate   points added between samples by the interpolation (the thesis: 4)
        shown_cycles   how many cycles Fig. 4.1.3 shows (all of them would be unreadable)
        dpi            resolution of the PNGs

    The figures (``GaitSummary.figures``, in this order)
        fig_4_1_1_trajectories.png   angle vs time over the steady window, min/max in the legend
        fig_4_1_2_cycles.png         the whole cycles overlaid (angle vs time within the cycle), mean, min/max
        fig_4_1_3_interpolation.png  samples and the interpolated signal over ``shown_cycles`` cycles
        fig_4_1_4_fft.png            amplitude spectrum to ``fft_max_hz``, dominant peaks marked
    """
    walk = _steady_walk(bag_path, tuple(joints), steady, rate_hz, drop_cycles=drop_cycles, min_cycles=min_cycles,
                        smooth_s=smooth_s, activity_fraction=activity_fraction)
    ts, qs = walk.t, walk.q
    freqs, amp = bag.spectrum(ts, qs)
    peak_f, peak_a = bag.dominant_frequencies(ts, qs, n=n_dominant, fmax=fft_max_hz)
    ti, qi = bag.interp_lowpass(ts, qs, intermediate=intermediate)

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [_trajectories_figure(walk, out / FIGURE_FILES[0], dpi),
             _cycles_figure(walk, out / FIGURE_FILES[1], dpi),
             _interpolation_figure(walk, ti, qi, intermediate, shown_cycles, out / FIGURE_FILES[2], dpi),
             _spectrum_figure(walk, freqs, amp, (peak_f, peak_a), fft_max_hz, out / FIGURE_FILES[3], dpi)]

    def peaks(values, j):
        return [float(v) for v in values[j] if np.isfinite(v)]
    joints, cycles = walk.joints, walk.cycles
    lo, hi = cycles.minimum, cycles.maximum
    return GaitSummary(
        period_s=float(walk.period_s), n_cycles=int(cycles.count), t_start=walk.t_start, t_end=walk.t_end,
        joints=joints,
        minimum={n: float(lo[j]) for j, n in enumerate(joints)},
        maximum={n: float(hi[j]) for j, n in enumerate(joints)},
        dominant_hz={n: peaks(peak_f, j) for j, n in enumerate(joints)},
        dominant_amplitude={n: peaks(peak_a, j) for j, n in enumerate(joints)},
        figures=paths, walking=walk.walking)


@dataclass
class _SteadyWalk:
    """The steady window of a recorded walk, resampled: what every figure draws from."""
    joints: tuple[str, ...]
    rate_hz: float
    t: np.ndarray  # the samples in the steady window (s, bag time)
    q: np.ndarray  # their angles (rad), one column per joint
    cycles: Any  # bag.steady_cycles' whole cycles
    period_s: float
    t_start: float
    t_end: float
    walking: tuple[float, float] | None

    @property
    def title_tail(self) -> str:
        return f"{self.cycles.count} cycles of {self.period_s:.3f} s, {self.t_start:.2f}-{self.t_end:.2f} s"


def _steady_walk(bag_path, joints: tuple[str, ...], steady, rate_hz: float | None, **detect) -> _SteadyWalk:
    """The joint_states of ``joints`` in ``bag_path``, resampled at ``rate_hz`` (default: the bag's
    median rate), cut to their steady whole cycles (``detect``: bag.steady_cycles' keywords)."""
    if not joints:
        raise ValueError("no joints to show")
    js = bag.joint_states(bag_path)
    q_raw = js.select(joints)
    ok = np.isfinite(q_raw).all(axis=1)
    if ok.sum() < 4:
        raise ValueError(f"bag {bag_path}: fewer than 4 joint_states with positions of {list(joints)}")
    t_raw, q_raw = js.t[ok], q_raw[ok]
    if rate_hz is None:
        rate_hz = 1.0 / float(np.median(np.diff(np.unique(t_raw))))
    t, q = bag.resample(t_raw, q_raw, rate_hz)
    reference = joints.index("LHipPitch") if "LHipPitch" in joints else 0

    walk = bag.steady_cycles(t, q, reference=reference, steady=steady, **detect)
    steady_mask = (t >= walk.t_start - 1e-9) & (t <= walk.t_end + 1e-9)
    return _SteadyWalk(joints, rate_hz, t[steady_mask], q[steady_mask], walk.cycles, walk.period_s,
                       walk.t_start, walk.t_end, walk.walking)


def _trajectories_figure(walk: _SteadyWalk, path: Path, dpi: int) -> Path:
    """Fig. 4.1.1: the recorded trajectories."""
    ts, qs, cycles, joints = walk.t, walk.q, walk.cycles, walk.joints
    lo, hi = cycles.minimum, cycles.maximum
    J = len(joints)
    fig, axes = _figure(J, 1, 10.0, 1.9 * J + 0.8)
    for j, ax in enumerate(axes):
        ax.plot(ts, qs[:, j], color="k", lw=1.0, label="recorded")
        _min_max_lines(ax, lo[j], hi[j])
        for s in cycles.start_s:
            ax.axvline(s, color="0.8", lw=0.6, zorder=0)
        _label(ax, joints[j], "angle (rad)")
    return _save_column(fig, axes, "time (s, bag time)   [grey lines: cycle starts]",
                        f"Fig. 4.1.1 analogue — recorded joint trajectories (steady walk: {walk.title_tail})",
                        path, dpi)


def _cycles_figure(walk: _SteadyWalk, path: Path, dpi: int) -> Path:
    """Fig. 4.1.2: the cycles overlaid."""
    cycles, joints, period = walk.cycles, walk.joints, walk.period_s
    lo, hi = cycles.minimum, cycles.maximum
    J = len(joints)
    ncols = 2 if J > 1 else 1
    nrows = math.ceil(J / ncols)
    fig, axes = _figure(nrows, ncols, 12.0, 2.8 * nrows + 0.8)
    phase = np.append(cycles.phase_t, period)
    for j, ax in enumerate(axes[:J]):
        for k in range(cycles.count):
            y = cycles.samples[k, :, j]
            y = np.append(y, cycles.samples[k + 1, 0, j] if k + 1 < cycles.count else np.nan)
            ax.plot(phase, y, color="tab:gray", lw=0.7, alpha=0.6, label=f"{cycles.count} cycles" if k == 0 else None)
        mean = cycles.mean_cycle[:, j]
        ax.plot(phase, np.append(mean, mean[0]), color="k", lw=1.8, label="mean cycle")
        _min_max_lines(ax, lo[j], hi[j])
        ax.set_xlim(0.0, period)
        ax.set_xlabel("time within the cycle (s)")
        _label(ax, joints[j], "angle (rad)")
    for ax in axes[J:]:
        ax.set_visible(False)
    fig.suptitle(f"Fig. 4.1.2 analogue — whole gait cycles overlaid, no interpolation ({walk.title_tail})")
    return _save(fig, path, dpi)


def _interpolation_figure(walk: _SteadyWalk, ti: np.ndarray, qi: np.ndarray, intermediate: int,
                          shown_cycles: float, path: Path, dpi: int) -> Path:
    """Fig. 4.1.3: the samples and their lowpass interpolation ``ti``, ``qi``."""
    ts, qs, cycles, joints, rate_hz = walk.t, walk.q, walk.cycles, walk.joints, walk.rate_hz
    shown_end = walk.t_start + min(shown_cycles, cycles.count) * walk.period_s
    sel, seli = ts <= shown_end + 1e-9, ti <= shown_end + 1e-9
    lo_i, hi_i = qi.min(axis=0), qi.max(axis=0)
    J = len(joints)
    fig, axes = _figure(J, 1, 10.0, 1.9 * J + 0.8)
    for j, ax in enumerate(axes):
        ax.plot(ts[sel], qs[sel, j], "o", color="k", mfc="none", ms=4.5, mew=0.7, label=f"samples ({rate_hz:.0f} Hz)")
        # on top of the samples: between them is what the interpolation adds
        ax.plot(ti[seli], qi[seli, j], ".-", color="tab:orange", ms=2.0, lw=0.6,
                label=f"interpolated, {intermediate} intermediate points ({rate_hz * (intermediate + 1):.0f} Hz)")
        _min_max_lines(ax, lo_i[j], hi_i[j], " (interp.)")
        _label(ax, joints[j], "angle (rad)")
    return _save_column(fig, axes, "time (s, bag time)",
                        f"Fig. 4.1.3 analogue — lowpass interpolation, {intermediate} intermediate points "
                        f"(first {min(shown_cycles, cycles.count):g} cycles; min/max over all {cycles.count})",
                        path, dpi)


def _spectrum_figure(walk: _SteadyWalk, freqs: np.ndarray, amp: np.ndarray, peaks: tuple[np.ndarray, np.ndarray],
                     fft_max_hz: float, path: Path, dpi: int) -> Path:
    """Fig. 4.1.4: the amplitude spectrum ``freqs``, ``amp`` with its dominant ``peaks`` (frequencies, amplitudes)."""
    joints = walk.joints
    peak_f, peak_a = peaks
    band = freqs <= fft_max_hz
    J = len(joints)
    fig, axes = _figure(J, 1, 10.0, 1.9 * J + 0.8)
    for j, ax in enumerate(axes):
        ax.plot(freqs[band], amp[band, j], color="k", lw=1.0, label="amplitude spectrum")
        fj, aj = peak_f[j], peak_a[j]
        keep = np.isfinite(fj)
        ax.plot(fj[keep], aj[keep], "v", color="tab:red", ms=6, label=f"{int(keep.sum())} dominant peaks")
        for f, a in zip(fj[keep], aj[keep]):
            ax.annotate(f"{f:.2f} Hz, {a:.3g} rad", (f, a), xytext=(0, 7), textcoords="offset points",
                        fontsize="x-small", ha="center", va="bottom")
        top = float(amp[band, j].max()) if band.any() else 1.0
        ax.set_ylim(0.0, 1.35 * top if top > 0 else 1.0)  # room for the labels above the highest peak
        ax.set_xlim(0.0, fft_max_hz)
        _label(ax, joints[j], "amplitude (rad)")
    return _save_column(fig, axes, "frequency (Hz)", "Fig. 4.1.4 analogue — amplitude spectrum of the steady walk "
                        f"(Hann window; {walk.title_tail})", path, dpi)
