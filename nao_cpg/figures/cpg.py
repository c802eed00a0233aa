"""The thesis' CPG figures: learning (Figs. 5.1.1-5.1.8) and recovery after a perturbation (Figs.
3.1.6-3.1.7), from a learned network, its ``LearningLog`` and a ``PerturbationResponse``.

    from nao_cpg import cpg
    from nao_cpg.figures import cpg as cpg_figures
    net, log = cpg.learn(sig.t, sig.q, cpg.CpgParameters(epsilon=0.08, eta=0.02),
                         fundamental_hz=sig.fundamental_hz, joints=sig.joints)
    cpg_figures.learning_figures(net, log, "out", "low_rates", first_number=1)    # fig_5_1_1_... to 5_1_4
    r = cpg.perturbation_response(net, dx=-3.0, dy=3.0)
    cpg_figures.perturbation_figures(r, "LShoulderPitch", "out")                  # fig_3_1_6, fig_3_1_7

Every figure has a ``build_*`` function returning the ``matplotlib.figure.Figure`` (for tests and
notebooks) and a function writing it as a PNG. Rendering uses ``Figure`` on an Agg canvas: no
display, no pyplot state; matplotlib is imported only when a figure is drawn. Angles in rad, times
in s.
"""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import TYPE_CHECKING, Sequence

import numpy as np

from nao_cpg.cpg import HopfCpg, LearningLog, Snapshot, reproduce
from nao_cpg.cpg.perturb import PerturbationResponse

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

#: The joints of the thesis' Figs. 5.1.1-5.1.4 (and 5.1.5-5.1.8), in its order.
LEARNING_JOINTS = ("LShoulderPitch", "LElbowRoll", "LHipPitch", "LHipRoll")
#: ``str.format`` template of a learning figure's file name (number: 1-4 low rates, 5-8 high rates).
LEARNING_FILE = "fig_5_1_{number}_{joint}_{rates}.png"
PERTURBATION_FILE = "fig_3_1_6_perturbation.png"
PHASE_PORTRAIT_FILE = "fig_3_1_7_phase_portrait.png"
#: What ``perturbation_figures`` writes, in this order.
FIGURE_FILES = (PERTURBATION_FILE, PHASE_PORTRAIT_FILE)
#: Distance from the limit cycle (rad) counted as "recovered" in the perturbation figure's title.
RECOVERY_TOL = 0.02

TEACH_COLOR, LEARNED_COLOR = "tab:blue", "tab:green"
PHASE_COLORS = ("tab:blue", "tab:red", "tab:green")  # before / during / after the push (the thesis')


# ------------------------------------------------------------------------------ helpers
def _new_figure(width: float, height: float) -> Figure:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig: Figure, path, dpi: int) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    return path


def _column(joints: Sequence[str], joint: str, what: str) -> int:
    if joint not in joints:
        raise ValueError(f"joint {joint!r} is not in the {what}'s joints ({', '.join(joints)})")
    return list(joints).index(joint)


def _stages(snapshots: list[Snapshot], n_loops: int) -> list[Snapshot]:
    """The first, the second, the one nearest the middle of learning (by loop, not by list position:
    snapshots are taken at loops 1, 2, 4, 8, ... so the middle of the list is early) and the last;
    fewer when there are fewer snapshots."""
    if len(snapshots) <= 4:
        return list(snapshots)
    inner = snapshots[2:-1]
    middle = min(inner, key=lambda s: abs(s.loop - n_loops / 2))
    return [snapshots[0], snapshots[1], middle, snapshots[-1]]


def _rms(e: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(e))))


def _recovery_text(seconds: float) -> str:
    if math.isinf(seconds):
        return f"not back within {RECOVERY_TOL:g} rad of the limit cycle by the end of the window"
    return f"back within {RECOVERY_TOL:g} rad of the limit cycle {seconds:.2f} s after release"


def _velocity(q: np.ndarray, t: np.ndarray) -> np.ndarray:
    if len(q) < 2:
        return np.zeros_like(q)
    return np.gradient(q, t, edge_order=2 if len(q) >= 3 else 1)


def _joint_response(response: PerturbationResponse, j: int) -> PerturbationResponse:
    """The response restricted to column ``j``, so that its ``recovered_s`` is that joint's."""
    keep = [j]
    return dataclasses.replace(response, unperturbed=response.unperturbed[:, keep],
                               perturbed=response.perturbed[:, keep], on_cycle=response.on_cycle[:, keep],
                               phase_shift=response.phase_shift[keep], joints=(response.joints[j],))


# ------------------------------------------------------------------------------ Figs. 5.1.1-5.1.8
def build_learning_figure(net: HopfCpg, log: LearningLog, joint: str, title: str, *, shown_periods: float = 3.0,
                          rms_periods: float = 10.0) -> Figure:
    """The Fig. 5.1.x analogue of ``joint`` as a Figure; see ``learning_figure``."""
    j = _column(log.joints, joint, "learning log")
    if tuple(net.joints) != tuple(log.joints):
        raise ValueError(f"the network's joints {list(net.joints)} are not the learning log's {list(log.joints)}")
    if not log.snapshots:
        raise ValueError("the learning log holds no snapshots")
    if not (shown_periods > 0 and rms_periods > 0):
        raise ValueError(f"shown_periods and rms_periods must be > 0, got {shown_periods}, {rms_periods}")
    dt = log.sample_dt
    # reproduce() starts from the network's state: only straight after learn() is that the phase of teach[0]
    if abs(net.time_s - log.learning_s) > 0.5 * dt:
        raise ValueError(f"the network is at t = {net.time_s:.3f} s but learning ended at {log.learning_s:.3f} s: "
                         "pass the network learn() returned, before it reproduces")
    period = 1.0 / log.fundamental_hz
    stages = _stages(log.snapshots, len(log.loop_end_s))
    teach_loop = log.snapshots[-1].teach[:, j]
    T = len(teach_loop)
    n_shown = max(min(int(round(shown_periods * period / dt)), T), 2)

    n_rms = int(round(rms_periods * period / dt))
    t_rep, q_rep = reproduce(net.copy(), max(n_rms, n_shown) * dt, dt)
    q_rep = q_rep[:, j]
    teach_rep = teach_loop[np.arange(len(t_rep)) % T]
    err_rep = np.abs(teach_rep - q_rep)
    rms_rep = _rms(err_rep[:max(n_rms, 1)])  # n_rms samples: whole periods, the endpoint not counted twice

    rows = len(stages) + 1
    fig = _new_figure(12.0, 2.0 * rows + 1.0)
    axes = fig.subplots(rows, 2, squeeze=False)
    # one angle scale for every row; the error column is scaled per row (its titles give the RMS)
    for ax in axes[1:, 0]:
        ax.sharey(axes[0, 0])
    for row, snap in enumerate(stages):
        left, right = axes[row]
        ts = snap.t_s[:n_shown]
        teach, out = snap.teach[:n_shown, j], snap.output[:n_shown, j]
        left.plot(ts, teach, color=TEACH_COLOR, lw=1.2, label="Pteach (recorded)")
        left.plot(ts, out, color=LEARNED_COLOR, lw=1.2, label="Qlearned (CPG output)")
        right.plot(ts, np.abs(teach - out), color="k", lw=1.0)
        loop_rms = float(log.rms_error[snap.loop - 1, j])
        left.set_title(f"learning, t = {ts[0]:.1f}-{ts[-1]:.1f} s (loop {snap.loop})", fontsize="medium", loc="left")
        right.set_title(f"|Pteach − Q|, RMS over loop {snap.loop}: {loop_rms:.4f} rad", fontsize="medium",
                        loc="left")
    left, right = axes[-1]
    # the reproduction's clock continues the learning time
    ts = log.learning_s + t_rep[:n_shown]
    left.plot(ts, teach_rep[:n_shown], color=TEACH_COLOR, lw=1.2)
    left.plot(ts, q_rep[:n_shown], color=LEARNED_COLOR, lw=1.2)
    right.plot(ts, err_rep[:n_shown], color="k", lw=1.0)
    left.set_title(f"reproduction after learning (F = 0), t = {ts[0]:.1f}-{ts[-1]:.1f} s", fontsize="medium",
                   loc="left")
    right.set_title(f"|Pteach − Q|, RMS over {rms_periods:g} periods: {rms_rep:.4f} rad", fontsize="medium",
                    loc="left")
    for left, right in axes:
        left.set_ylabel("angle (rad)")
        right.set_ylabel("error (rad)")
        right.set_ylim(bottom=0.0)
        for ax in (left, right):
            ax.margins(x=0.0)
            ax.grid(True, color="0.9", lw=0.6)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    fig.legend(*axes[0, 0].get_legend_handles_labels(), loc="outside lower center", ncols=2, fontsize="small",
               frameon=False)
    fig.suptitle(title)
    return fig


def learning_figure(net: HopfCpg, log: LearningLog, joint: str, path, title: str, *, shown_periods: float = 3.0,
                    rms_periods: float = 10.0, dpi: int = 110) -> Path:
    """Write the thesis' Fig. 5.1.x analogue of ``joint`` to ``path`` (PNG) and return the path.

    Rows 1-4: four stages of learning from ``log.snapshots`` (the first loop, the second, the one
    nearest the middle of learning and the last; fewer rows if there are fewer snapshots): left
    Pteach (blue) and Qlearned (green) against learning time over the first ``shown_periods`` gait
    periods (1 / ``log.fundamental_hz``; at most the loop) of that loop, right |Pteach − Q| there,
    titled with the loop's RMS error. Last row: reproduction after learning (F = 0, ``reproduce`` on
    a copy of ``net``: ``net`` is not changed) against the teaching loop repeated from its first
    sample (where ``learn`` leaves the network), over the same span, titled with the RMS over
    ``rms_periods`` periods. ``net`` must be the network ``learn`` returned with ``log``, not run on
    since. ``title`` is the suptitle. ValueError for a joint that is not in the log (naming it), or a
    network that does not belong to the log.
    """
    return _save(build_learning_figure(net, log, joint, title, shown_periods=shown_periods,
                                       rms_periods=rms_periods), path, dpi)


def learning_figures(net: HopfCpg, log: LearningLog, outdir, rates_label: str, first_number: int,
                     joints: Sequence[str] = LEARNING_JOINTS, *, dpi: int = 110) -> list[Path]:
    """One ``learning_figure`` per joint in ``outdir`` (created), named ``LEARNING_FILE`` with
    number = ``first_number``, ``first_number`` + 1, ... (the thesis: 1-4 with low rates, 5-8 with
    high rates) and ``rates_label`` (e.g. ``"low_rates"``); each titled with the joint and the
    network's ε and η. Every joint is checked before anything is drawn."""
    joints = tuple(joints)
    if not joints:
        raise ValueError("no joints to draw")
    for joint in joints:
        _column(log.joints, joint, "learning log")
    if not rates_label or any(c in rates_label for c in "/\\"):
        raise ValueError(f"rates_label must be a non-empty file name part, got {rates_label!r}")
    out = Path(outdir)
    eps, eta = net.params.epsilon, net.params.eta
    stopped = {"converged": "converged", "max_time": "stopped at max_time_s, not converged"}.get(
        log.stopped, f"stopped: {log.stopped}")
    paths = []
    for k, joint in enumerate(joints):
        number = first_number + k
        title = (f"Fig. 5.1.{number} analogue — {joint}, ε = {eps:g}, η = {eta:g} "
                 f"({log.learning_s:.0f} s of learning, {stopped})")
        name = LEARNING_FILE.format(number=number, joint=joint, rates=rates_label)
        paths.append(learning_figure(net, log, joint, out / name, title, dpi=dpi))
    return paths


# ------------------------------------------------------------------------------ Figs. 3.1.6-3.1.7
def _shade_push(ax: Axes, response: PerturbationResponse) -> None:
    ax.axvspan(response.start_s, response.end_s, color="tab:red", alpha=0.12, lw=0,
               label=f"push {response.start_s:g}-{response.end_s:g} s")


def build_perturbation_figure(response: PerturbationResponse, joint: str) -> Figure:
    """The Fig. 3.1.6 analogue of ``joint`` as a Figure; see ``perturbation_figure``."""
    j = _column(response.joints, joint, "perturbation response")
    t = response.t
    fig = _new_figure(10.0, 4.2)
    ax = fig.subplots()
    _shade_push(ax, response)
    ax.plot(t, response.unperturbed[:, j], color="0.5", ls="--", lw=1.2, label="unperturbed")
    ax.plot(t, response.on_cycle[:, j], color="k", ls=":", lw=1.4, label="limit cycle returned to")
    ax.plot(t, response.perturbed[:, j], color="tab:blue", lw=1.4, label="perturbed")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("angle (rad)")
    ax.margins(x=0.0)
    ax.grid(True, color="0.9", lw=0.6)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", frameon=False)
    recovered = _recovery_text(_joint_response(response, j).recovered_s(RECOVERY_TOL))
    if len(response.joints) > 1:
        every = response.recovered_s(RECOVERY_TOL)
        recovered += (f" (all {len(response.joints)} joints: "
                      + ("not within the window)" if math.isinf(every) else f"{every:.2f} s)"))
    ax.set_title(f"phase shift left: {response.phase_shift[j]:+.3f} rad of θ₀; {recovered}", fontsize="medium")
    fig.suptitle(f"Fig. 3.1.6 analogue — {joint} CPG output, perturbed {response.start_s:g}-{response.end_s:g} s")
    return fig


def perturbation_figure(response: PerturbationResponse, joint: str, path, *, dpi: int = 110) -> Path:
    """Write the thesis' Fig. 3.1.6 analogue to ``path`` (PNG): ``joint``'s CPG output over time,
    unperturbed (grey dashed), perturbed (solid), the limit cycle it returns to (``on_cycle``,
    dotted), the push window shaded; the title gives the phase shift the push left and when the
    joint was back within ``RECOVERY_TOL`` of the limit cycle (and, with several joints, when all
    were: ``response.recovered_s()``). ValueError for a joint not in the response, naming it."""
    return _save(build_perturbation_figure(response, joint), path, dpi)


def build_phase_portrait_figure(response: PerturbationResponse, joint: str) -> Figure:
    """The Fig. 3.1.7 analogue of ``joint`` as a Figure (three Axes); see ``phase_portrait_figure``."""
    j = _column(response.joints, joint, "perturbation response")
    t = response.t
    q, cyc = response.perturbed[:, j], response.on_cycle[:, j]
    eps = 1e-9
    during = np.flatnonzero((t >= response.start_s - eps) & (t <= response.end_s + eps))
    k0, k1 = int(during[0]), int(during[-1])
    # Each piece is differentiated on its own: a central difference across the push's start would put
    # the first kick into the last "before" sample. "During" takes one sample either side so that
    # the three pieces join up.
    pieces = (
        ("before the push", slice(0, k0), f"t = 0-{response.start_s:g} s"),
        ("during the push", slice(max(k0 - 1, 0), k1 + 1), f"t = {response.start_s:g}-{response.end_s:g} s"),
        ("after the push", slice(k1, len(t)), f"t = {response.end_s:g}-{t[-1]:g} s"),
    )
    curves = [(q[s], _velocity(q[s], t[s])) for _, s, _ in pieces]
    dcyc = _velocity(cyc, t)
    x_all = np.concatenate([cyc] + [c[0] for c in curves])
    y_all = np.concatenate([dcyc] + [c[1] for c in curves])
    pad_x = 0.05 * max(float(np.ptp(x_all)), 1e-6)
    pad_y = 0.05 * max(float(np.ptp(y_all)), 1e-6)
    xlim = (float(x_all.min()) - pad_x, float(x_all.max()) + pad_x)
    ylim = (float(y_all.min()) - pad_y, float(y_all.max()) + pad_y)

    fig = _new_figure(13.0, 4.6)
    axes = fig.subplots(1, 3, squeeze=False)[0]
    for ax, (name, _, when), (qp, dqp), color in zip(axes, pieces, curves, PHASE_COLORS):
        ax.plot(cyc, dcyc, color="0.8", lw=2.5, label="learned limit cycle", zorder=1)
        ax.plot(qp, dqp, color=color, lw=1.2, label=f"CPG, {when}", zorder=2)
        ax.set_xlim(xlim)
        ax.set_ylim(ylim)
        ax.set_title(name, fontsize="medium")
        ax.set_xlabel("angle Q (rad)")
        ax.grid(True, color="0.93", lw=0.6)
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), fontsize="small", frameon=False)
    axes[0].set_ylabel("angular velocity dQ/dt (rad/s)")
    fig.suptitle(f"Fig. 3.1.7 analogue — phase portrait of the {joint} CPG, perturbed "
                 f"{response.start_s:g}-{response.end_s:g} s")
    return fig


def phase_portrait_figure(response: PerturbationResponse, joint: str, path, *, dpi: int = 110) -> Path:
    """Write the thesis' Fig. 3.1.7 analogue to ``path`` (PNG): three panels of angle Q (rad) vs
    angular velocity dQ/dt (rad/s, ``np.gradient`` of each piece on its own, so that the push does not
    leak into its neighbours) of ``joint``'s perturbed output, before the push (blue), during it
    (red) and after the release (green), each over the learned limit cycle
    (``on_cycle`` over the whole window, light grey), all with the same axis limits. ValueError for a
    joint not in the response, naming it."""
    return _save(build_phase_portrait_figure(response, joint), path, dpi)


def perturbation_figures(response: PerturbationResponse, joint: str, outdir, *, dpi: int = 110) -> list[Path]:
    """Both perturbation figures of ``joint`` in ``outdir`` (created), named ``FIGURE_FILES``."""
    _column(response.joints, joint, "perturbation response")
    out = Path(outdir)
    return [perturbation_figure(response, joint, out / PERTURBATION_FILE, dpi=dpi),
            phase_portrait_figure(response, joint, out / PHASE_PORTRAIT_FILE, dpi=dpi)]
