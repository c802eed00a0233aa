"""The walk animation (nao_cpg.figures.animation): a GIF of the shipped reference walk rendered from
its joint_states and odom (no re-simulation) decodes, has fps x seconds frames of the asked size,
moves, keeps the robot in view and on the ground; a bag without the topics is a ValueError. No rclpy."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from nao_cpg import bag, cdr, model
from nao_cpg.figures import animation
from nao_cpg.sim.world import NaoSim

REFERENCE_WALK = Path(__file__).resolve().parents[1] / "data" / "reference_walk"
NAMES = model.joint_names()


def frames(path: Path) -> list[np.ndarray]:
    out = []
    with Image.open(path) as im:
        assert im.format == "GIF"
        for k in range(im.n_frames):
            im.seek(k)
            out.append(np.asarray(im.convert("RGB")).astype(int))
    return out


def robot_mask(rgb: np.ndarray) -> np.ndarray:
    """Pixels that are neither sky (white) nor ground (beige: R >= G >= B, R - B > 12)."""
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    ground = (r >= g) & (g >= b) & (r - b > 12)
    sky = rgb.min(axis=-1) >= 235
    return ~ground & ~sky


@pytest.fixture(scope="module")
def reference_gif(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("anim") / "sub" / "walk.gif"
    assert animation.write_gif(REFERENCE_WALK, out, fps=10.0, width=160, height=120, max_seconds=3.0) == out
    return out


def test_gif_frames_size_and_timing(reference_gif):
    imgs = frames(reference_gif)
    assert abs(len(imgs) - 10 * 3) <= 1
    assert all(f.shape == (120, 160, 3) for f in imgs)
    with Image.open(reference_gif) as im:
        assert im.info["duration"] == 100 and im.info["loop"] == 0


def test_robot_moves_and_stays_in_view(reference_gif):
    imgs = frames(reference_gif)
    changed = (np.abs(imgs[-1] - imgs[0]).sum(axis=-1) > 30).mean()
    assert changed > 0.05, f"only {changed:.1%} of the pixels differ between the first and the last frame"
    masks = [robot_mask(f) for f in imgs]
    assert (masks[0] ^ masks[-1]).mean() > 0.01, "the robot's silhouette does not change"
    h, w = masks[0].shape
    for k, m in enumerate(masks):
        middle = m[h // 10:, w // 3:2 * w // 3].mean()
        assert middle > 0.15, f"frame {k}: the robot covers only {middle:.1%} of the middle of the picture"
        cols = np.nonzero(m.any(axis=0))[0]
        assert w / 4 < cols.mean() < 3 * w / 4, f"frame {k}: the robot is not centred"


def test_recorded_robot_stands_on_the_ground():
    rec = animation.Recording(REFERENCE_WALK, fps=20.0, max_seconds=4.0)
    with NaoSim() as sim:
        lowest = []
        for k in range(len(rec)):
            sim.set_posture(rec.q[k], rec.xyz[k], rec.quaternion[k])
            lowest.append(sim.lowest_sole_z())
    # the recorded soles touch the ground, sinking no more than the sim's contact softness
    assert -0.01 < min(lowest) and max(lowest) < 0.005, (min(lowest), max(lowest))


def standing_bag(path: Path, x_end: float, seconds: float = 2.0, drop=("RHipYawPitch",), odom: bool = True):
    """StandInit held while the torso pose slides from x = 0 to x_end (a synthetic bag)."""
    with NaoSim() as sim:
        torso = sim.torso()
        z, quat = float(torso.position[2]), torso.orientation.tolist()
    stand = model.posture("StandInit")
    names = [n for n in NAMES if n not in drop]
    recs = []
    for k in range(int(seconds * 100) + 1):
        t = 3.0 + k * 0.01
        stamp = int(t * 1e9)
        recs.append(("/joint_states", "sensor_msgs/msg/JointState", stamp,
                     cdr.joint_state(t, names, [stand[n] for n in names])))
        if odom:
            recs.append(("/odom", "nav_msgs/msg/Odometry", stamp,
                         cdr.odometry(t, [x_end * k / (seconds * 100), 0.0, z], quat)))
    return bag.write_bag(path, recs)


def test_camera_follows_over_metres_and_mimic_joint(tmp_path):
    path = standing_bag(tmp_path / "slide", x_end=5.0)
    rec = animation.Recording(path, fps=5.0)
    assert len(rec) == 11 and rec.times[0] == pytest.approx(3.0)
    k = NAMES.index("RHipYawPitch")
    assert np.allclose(rec.q[:, k], rec.q[:, NAMES.index("LHipYawPitch")])
    out = animation.write_gif(path, tmp_path / "slide.gif", fps=5.0, width=120, height=90)
    last = robot_mask(frames(out)[-1])
    assert last[:, 40:80].mean() > 0.15, "the camera lost the robot 5 m away"


def test_missing_topics_raise_value_error(tmp_path):
    only_joints = standing_bag(tmp_path / "joints_only", x_end=0.0, seconds=0.1, odom=False)
    with pytest.raises(ValueError, match="odom"):
        animation.write_gif(only_joints, tmp_path / "a.gif")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="joint_states and odom"):
        animation.write_gif(tmp_path / "empty", tmp_path / "b.gif")
    assert not (tmp_path / "a.gif").exists() and not (tmp_path / "b.gif").exists()
    with pytest.raises(ValueError, match="fps"):
        animation.write_gif(REFERENCE_WALK, tmp_path / "c.gif", fps=0)


def test_main_writes_the_gif(tmp_path, capsys):
    out = tmp_path / "cli.gif"
    assert animation.main([str(REFERENCE_WALK), "--output", str(out), "--fps", "5", "--max-seconds", "1",
                           "--width", "80", "--height", "60"]) == 0
    assert str(out) in capsys.readouterr().out
    assert len(frames(out)) == 6
    with pytest.raises(SystemExit) as exc:
        animation.main([str(tmp_path / "nothing"), "--output", str(tmp_path / "x.gif")])
    assert exc.value.code == 2
