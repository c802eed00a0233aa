"""The thesis' Fig. 4.1.1-4.1.4 analogues (nao_cpg.figures.gait) from a synthetic walk bag: stand,
ramp up, walk with a known period and harmonics, ramp down, stand. Pure: no rclpy, no processes."""
from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from matplotlib.image import imread

from nao_cpg import bag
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
                bag.encode_joint_state(tk, names, qk)) for tk, qk in zip(t, q)]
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


def test_module_imports_neither_rclpy_nor_pyplot():
    code = ("import sys, nao_cpg.figures.gait; "
            "print(any(m in sys.modules for m in ('rclpy', 'matplotlib.pyplot')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"
