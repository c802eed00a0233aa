"""The thesis' Fig. 4.1.1-4.1.4 analogues (nao_cpg.figures.gait) from a synthetic walk bag: stand,
ramp up, walk with a known period and harmonics, ramp down, stand; and the CPG figures 5.1.x and
3.1.6-3.1.7 (nao_cpg.figures.cpg) from a small network learned on the same kind of signal. Pure: no
rclpy, no processes."""
from __future__ import annotations

import ast
import math
import subprocess
import sys

import numpy as np
import pytest
from matplotlib.image import imread

from nao_cpg import bag, cdr, cpg
from nao_cpg.figures import cpg as cpg_figures
from nao_cpg.figures.gait import FIGURE_FILES, FIGURE_JOINTS, reference_gait_figures

RATE_HZ = 100.0
PERIOD_S = 0.84
STAND_S, RAMP_S = 2.0, 1.0
# per joint: DC offset (standing posture), fundamental amplitude and phase, 2nd and 3rd harmonic
SHAPE = {
    "LShoulderPitch": (1.40, 0.20, 0.0, 0.05, 0.3, 0.00),
    "LElbowRoll": (-0.40, 0.10, 1.0, 0.03, 0.0, 0.02),
    "LHipRoll": (0.05, 0.08, 2.0, 0.00, 0.0, 0.02),
    "LHipPitch": (-0.45, 0.30, 0.5, 0.10, 1.2, 0.00),
}
OTHER = ("RKneePitch", "HeadYaw")  # more joints in the bag than shown


def wave(name: str, phase: np.ndarray) -> np.ndarray:
    """The joint's periodic part (no DC) at ``phase`` = omega t."""
    _, a1, p1, a2, p2, a3 = SHAPE[name]
    return a1 * np.sin(phase + p1) + a2 * np.sin(2 * phase + p2) + a3 * np.cos(3 * phase)


def envelope(t: np.ndarray, walk_s: float) -> np.ndarray:
    """0 standing, a linear ramp up over RAMP_S, 1 walking, a ramp down, 0 standing."""
    t0, t1 = STAND_S, STAND_S + walk_s
    return np.clip(np.minimum(t - t0, t1 - t) / RAMP_S, 0.0, 1.0)


def write_walk_bag(path, walk_s: float, noise_rad: float = 0.001):
    t = np.arange(int(round((2 * STAND_S + walk_s) * RATE_HZ)) + 1) / RATE_HZ + 100.0  # bag time from 100 s
    env = envelope(t - 100.0, walk_s)
    w = 2 * math.pi / PERIOD_S
    rng = np.random.default_rng(1)
    names = FIGURE_JOINTS + OTHER
    q = np.column_stack([SHAPE[n][0] + env * wave(n, w * t) for n in FIGURE_JOINTS]
                        + [0.3 + 0.1 * env * np.sin(w * t), np.zeros_like(t)])
    q += rng.normal(0.0, noise_rad, q.shape)
    records = [("/joint_states", "sensor_msgs/msg/JointState", int(round(tk * 1e9)),
                cdr.joint_state(tk, names, qk)) for tk, qk in zip(t, q)]
    return bag.write_bag(path, records)


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    root = tmp_path_factory.mktemp("figures")
    path = write_walk_bag(root / "walk", walk_s=12.0)
    return reference_gait_figures(path, root / "out"), 100.0 + STAND_S, 100.0 + STAND_S + 12.0, path


def test_period_cycles_and_steady_window(walk):
    s, walk_start, walk_end, _ = walk
    assert s.period_s == pytest.approx(PERIOD_S, rel=0.01)
    assert s.n_cycles >= 8
    assert walk_start <= s.walking[0] and s.walking[1] <= walk_end + 0.6  # smoothing may widen it a little
    # inside the walking span, and clear of the ramps (the start/stop transients)
    assert walk_start + RAMP_S <= s.t_start < s.t_end <= walk_end - RAMP_S
    assert s.t_end - s.t_start == pytest.approx(s.n_cycles * s.period_s, rel=1e-9)
    assert s.joints == FIGURE_JOINTS


def test_min_max_match_the_signal(walk):
    s, *_ = walk
    phase = np.linspace(0.0, 2 * math.pi, 20001)
    for name in FIGURE_JOINTS:
        dc = SHAPE[name][0]
        y = dc + wave(name, phase)
        assert s.minimum[name] == pytest.approx(y.min(), abs=0.006), name
        assert s.maximum[name] == pytest.approx(y.max(), abs=0.006), name


def test_dominant_frequency_is_the_fundamental(walk):
    s, *_ = walk
    bin_hz = 1.0 / (s.t_end - s.t_start)  # the unpadded FFT bin of the steady window
    for name in FIGURE_JOINTS:
        assert 1 <= len(s.dominant_hz[name]) <= 3
        assert len(s.dominant_amplitude[name]) == len(s.dominant_hz[name])
        assert s.dominant_hz[name][0] == pytest.approx(1.0 / PERIOD_S, abs=bin_hz), name
        assert s.dominant_amplitude[name][0] == pytest.approx(SHAPE[name][1], rel=0.1), name
    # a harmonic that is there is found as the second peak
    assert s.dominant_hz["LHipPitch"][1] == pytest.approx(2.0 / PERIOD_S, abs=bin_hz)


def test_four_pngs_decode(walk):
    s, *_ = walk
    assert [p.name for p in s.figures] == list(FIGURE_FILES)
    for p in s.figures:
        assert p.is_file()
        img = imread(p)
        h, w = img.shape[:2]
        assert 400 <= h <= 3000 and 600 <= w <= 3000, (p.name, img.shape)
        assert img[..., :3].std() > 0.05, p.name  # not a blank canvas
    assert "period" in s.format()


def test_explicit_steady_window(walk, tmp_path):
    *_, path = walk
    given = reference_gait_figures(path, tmp_path, joints=("LHipPitch",),
                                   steady=(105.0, 111.0))
    assert given.walking is None
    assert 105.0 <= given.t_start < given.t_end <= 111.0
    assert given.period_s == pytest.approx(PERIOD_S, rel=0.01)
    assert given.n_cycles == int(6.0 // PERIOD_S) or given.n_cycles == int(6.0 // PERIOD_S) - 1
    assert len(given.figures) == 4


def test_too_little_walking_raises(tmp_path):
    path = write_walk_bag(tmp_path / "short", walk_s=1.0)
    with pytest.raises(ValueError, match="too little walking"):
        reference_gait_figures(path, tmp_path / "out")
    assert not (tmp_path / "out").exists()  # nothing written


def test_standing_only_raises(tmp_path):
    path = write_walk_bag(tmp_path / "stand", walk_s=0.0, noise_rad=0.0)
    with pytest.raises(ValueError, match="do not move"):
        reference_gait_figures(path, tmp_path / "out")


def loaded_by_import(module: str, watched: tuple[str, ...]) -> list[str]:
    """Which of the ``watched`` modules a fresh Python has loaded once it imported ``module``."""
    code = f"import sys, {module}; print([m for m in {watched!r} if m in sys.modules])"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    return ast.literal_eval(out.stdout.strip())


def test_module_imports_neither_rclpy_nor_pyplot():
    assert loaded_by_import("nao_cpg.figures.gait", ("rclpy", "matplotlib.pyplot")) == []


# ------------------------------------------------------------------------------ nao_cpg.figures.cpg
# The thesis' Figs. 5.1.x (learning) and 3.1.6-3.1.7 (perturbation) from a small network: two joints
# named like the real ones, four cycles of a synthetic gait, 20 s of learning.

CPG_JOINTS = ("LShoulderPitch", "LHipPitch")


def cpg_signal(cycles: int = 4):
    t = np.arange(int(round(cycles * PERIOD_S * RATE_HZ))) / RATE_HZ
    w = 2 * math.pi / PERIOD_S
    return t, np.column_stack([SHAPE[n][0] + wave(n, w * t) for n in CPG_JOINTS])


@pytest.fixture(scope="module")
def learned():
    t, q = cpg_signal()
    return cpg.learn(t, q, fundamental_hz=1.0 / PERIOD_S, joints=CPG_JOINTS, stop=cpg.StopRule(max_time_s=20))


@pytest.fixture(scope="module")
def pushed(learned):
    net, _ = learned
    return cpg.perturbation_response(net, dx=-3.0, dy=3.0)


def assert_png(path, min_h: int = 300, min_w: int = 600):
    assert path.is_file(), path
    img = imread(path)
    h, w = img.shape[:2]
    assert min_h <= h <= 3000 and min_w <= w <= 3000, (path.name, img.shape)
    assert img[..., :3].std() > 0.05, path.name  # not a blank canvas


def test_learning_figure_has_four_stages_and_the_reproduction(learned):
    net, log = learned
    assert len(log.snapshots) >= 4  # loops 1, 2, 4, ... and the last
    fig = cpg_figures.build_learning_figure(net, log, "LHipPitch", "LHipPitch, ε = 0.9, η = 0.5")
    assert len(fig.axes) == 10
    assert fig.get_suptitle() == "LHipPitch, ε = 0.9, η = 0.5"
    titles = [ax.get_title(loc="left") for ax in fig.axes]
    assert titles[0].startswith("learning, t = 0.0-")
    assert "loop 1" in titles[0] and f"loop {log.snapshots[-1].loop}" in titles[6]
    assert titles[8].startswith("reproduction after learning (F = 0)")
    assert "RMS over 10 periods" in titles[9]
    # the left column: Pteach and Q over ~3 gait periods of the loop
    teach_line, q_line = fig.axes[0].get_lines()
    x = teach_line.get_xdata()
    assert x[-1] - x[0] == pytest.approx(3 * PERIOD_S, abs=2.0 / RATE_HZ)
    np.testing.assert_allclose(teach_line.get_ydata(), log.snapshots[0].teach[:len(x), 1])


def test_learning_figure_reproduction_row_matches_the_teaching_signal(learned):
    net, log = learned
    fig = cpg_figures.build_learning_figure(net, log, "LShoulderPitch", "t")
    teach_line, q_line = fig.axes[8].get_lines()
    assert teach_line.get_xdata()[0] == pytest.approx(log.learning_s)
    np.testing.assert_allclose(teach_line.get_ydata(), log.snapshots[-1].teach[:len(teach_line.get_xdata()), 0])
    # 20 s of learning with the defaults reproduces the signal closely, starting at teach[0]
    assert np.abs(q_line.get_ydata() - teach_line.get_ydata()).max() < 0.05


def test_learning_figure_leaves_the_network_alone(learned, tmp_path):
    net, log = learned
    before = (net.time_s, net.x.copy(), net.y.copy(), net.omega.copy())
    path = cpg_figures.learning_figure(net, log, "LShoulderPitch", tmp_path / "f.png", "title")
    assert path == tmp_path / "f.png"
    assert_png(path, min_h=600)
    assert net.time_s == before[0]
    for a, b in zip((net.x, net.y, net.omega), before[1:]):
        np.testing.assert_array_equal(a, b)


def test_learning_figures_names_and_titles(learned, tmp_path):
    net, log = learned
    paths = cpg_figures.learning_figures(net, log, tmp_path / "out", "high_rates", 5, joints=CPG_JOINTS)
    assert [p.name for p in paths] == ["fig_5_1_5_LShoulderPitch_high_rates.png", "fig_5_1_6_LHipPitch_high_rates.png"]
    for p in paths:
        assert_png(p, min_h=600)


def test_learning_figure_with_fewer_snapshots(tmp_path):
    t, q = cpg_signal()
    net, log = cpg.learn(t, q, fundamental_hz=1.0 / PERIOD_S, joints=CPG_JOINTS, stop=cpg.StopRule(max_time_s=3))
    assert len(log.snapshots) == 1
    fig = cpg_figures.build_learning_figure(net, log, "LHipPitch", "one loop")
    assert len(fig.axes) == 4


def test_learning_figure_rejects_a_network_that_ran_on(learned):
    net, log = learned
    ran_on = net.copy()
    cpg.reproduce(ran_on, 1.0, 0.01)
    with pytest.raises(ValueError, match="learning ended"):
        cpg_figures.build_learning_figure(ran_on, log, "LHipPitch", "x")


def test_unknown_joint_is_named(learned, pushed, tmp_path):
    net, log = learned
    with pytest.raises(ValueError, match="'RKneePitch'"):
        cpg_figures.learning_figure(net, log, "RKneePitch", tmp_path / "a.png", "x")
    with pytest.raises(ValueError, match="'Nope'"):
        cpg_figures.learning_figures(net, log, tmp_path / "out", "low", 1, joints=("LHipPitch", "Nope"))
    assert not (tmp_path / "out").exists()  # checked before anything is drawn
    for draw in (cpg_figures.perturbation_figure, cpg_figures.phase_portrait_figure):
        with pytest.raises(ValueError, match="'LElbowRoll'"):
            draw(pushed, "LElbowRoll", tmp_path / "b.png")
    with pytest.raises(ValueError, match="'LElbowRoll'"):
        cpg_figures.perturbation_figures(pushed, "LElbowRoll", tmp_path / "out")
    assert not list(tmp_path.iterdir())


def test_perturbation_figure(pushed):
    fig = cpg_figures.build_perturbation_figure(pushed, "LShoulderPitch")
    (ax,) = fig.axes
    assert ax.get_ylabel() == "angle (rad)"
    labels = ax.get_legend_handles_labels()[1]
    assert labels == ["push 2-2.5 s", "unperturbed", "limit cycle returned to", "perturbed"]
    title = ax.get_title()
    assert f"{pushed.phase_shift[0]:+.3f} rad" in title
    assert "of the limit cycle" in title and "all 2 joints" in title


def test_phase_portrait_has_three_panels_with_the_same_limits(pushed):
    fig = cpg_figures.build_phase_portrait_figure(pushed, "LHipPitch")
    assert len(fig.axes) == 3
    assert len({ax.get_xlim() for ax in fig.axes}) == 1 and len({ax.get_ylim() for ax in fig.axes}) == 1
    assert [ax.get_title() for ax in fig.axes] == ["before the push", "during the push", "after the push"]
    lo, hi = fig.axes[0].get_xlim()
    for ax in fig.axes:
        cycle, piece = ax.get_lines()
        assert lo <= piece.get_xdata().min() and piece.get_xdata().max() <= hi
    # the pieces join up: before ends where during starts, during ends where after starts
    before, during, after = (ax.get_lines()[1].get_xdata() for ax in fig.axes)
    assert before[-1] == during[0] and during[-1] == after[0]
    assert len(before) + len(during) + len(after) == len(pushed.t) + 2


def test_perturbation_figures_write_both(pushed, tmp_path):
    paths = cpg_figures.perturbation_figures(pushed, "LShoulderPitch", tmp_path / "p")
    assert [p.name for p in paths] == list(cpg_figures.FIGURE_FILES)
    assert list(cpg_figures.FIGURE_FILES) == ["fig_3_1_6_perturbation.png", "fig_3_1_7_phase_portrait.png"]
    for p in paths:
        assert_png(p)


def test_cpg_figures_import_neither_rclpy_nor_pyplot():
    assert loaded_by_import("nao_cpg.figures.cpg", ("rclpy", "matplotlib.pyplot", "matplotlib.figure")) == []
