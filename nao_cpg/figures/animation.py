"""An animated GIF of a recorded walk: the bag's ``joint_states`` and ``odom`` put the NAO model in
each frame's posture (no re-simulation), rendered offscreen by pybullet's TinyRenderer.

    python -m nao_cpg.figures.animation data/reference_walk --output walk.gif [--fps 10]

    from nao_cpg.figures.animation import write_gif
    write_gif("data/reference_walk", "walk.gif", fps=10, width=320, height=240)

Frames are taken every ``1/fps`` of sim time (the bags' header stamps) over the span both topics
cover; the joint angles and the torso position are interpolated linearly between the two recorded
ticks around a frame's time, the torso orientation normalised-linearly (nlerp, along the shorter
way). ``odom`` is the torso link's frame in the world (sim_node publishes ``NaoSim.torso()``, frame
``odom`` -> ``base_link``; in the URDF ``base_link`` is the root link, carrying the torso's body,
with ``torso`` fixed to it at a zero offset), so the recorded pose is applied to the root link frame as is; the only
transform is pybullet's own: its base pose is the root link's centre of mass frame, so the torso
link pose is composed with the link's inertial offset (what ``NaoSim`` does itself). A robot
recorded standing on flat ground therefore stands on the rendered ground. The ground is the sim's
terrain (flat unless given); a flat one gets a faint checkerboard of ``GRID_M`` squares so that the
walk's progress shows while the camera follows the torso.
"""
from __future__ import annotations

import argparse
import math
import tempfile
import time
from pathlib import Path
from typing import Iterator

import numpy as np
import pybullet as p

from nao_cpg import bag, model
from nao_cpg.sim.picture import CAMERA_DISTANCE_M, CAMERA_PITCH_DEG, CAMERA_TARGET_Z_M, CAMERA_YAW_DEG
from nao_cpg.sim.terrain import GROUND_RGB, KINDS as TERRAIN_KINDS, Terrain
from nao_cpg.sim.world import NaoSim

GRID_M = 0.25               # side of the ground's checker squares
CHECKER_CONTRAST = 0.07     # their brightness: the terrain's colour +- this fraction
TEXTURE_TILE_M = 2.0        # pybullet's plane shows one texture tile per 2 m x 2 m
TEXTURE_PX = 64
FOLLOW_SMOOTHING_S = 1.0    # the camera follows the torso's x/y averaged over this window (about one
                            # gait cycle): the torso's sideways sway would otherwise shake the picture


def _interp_rows(t: np.ndarray, at: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(index of the sample at or before each time in ``at``, the next one, weight of the next one)."""
    hi = np.clip(np.searchsorted(t, at, side="right"), 1, len(t) - 1) if len(t) > 1 else np.zeros(len(at), int)
    lo = np.maximum(hi - 1, 0)
    span = t[hi] - t[lo]
    w = np.where(span > 0, (at - t[lo]) / np.where(span > 0, span, 1.0), 0.0)
    return lo, hi, np.clip(w, 0.0, 1.0)


def _lerp(t: np.ndarray, values: np.ndarray, at: np.ndarray) -> np.ndarray:
    lo, hi, w = _interp_rows(t, at)
    return values[lo] * (1 - w)[:, None] + values[hi] * w[:, None]


def _nlerp(t: np.ndarray, quats: np.ndarray, at: np.ndarray) -> np.ndarray:
    lo, hi, w = _interp_rows(t, at)
    a, b = quats[lo], quats[hi]
    b = np.where((np.sum(a * b, axis=1) < 0)[:, None], -b, b)
    q = a * (1 - w)[:, None] + b * w[:, None]
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _smooth(t: np.ndarray, values: np.ndarray, window_s: float) -> np.ndarray:
    """Centred moving average over ``window_s``, per column; the window shrinks symmetrically near the
    ends (down to the end sample itself), so that a steady motion is followed without lag there too."""
    csum = np.vstack([np.zeros((1, values.shape[1])), np.cumsum(values, axis=0)])
    half = np.minimum(np.minimum(window_s / 2, t - t[0]), t[-1] - t)
    lo = np.searchsorted(t, t - half - 1e-9, side="left")
    hi = np.searchsorted(t, t + half + 1e-9, side="right")
    return (csum[hi] - csum[lo]) / (hi - lo)[:, None]


class Recording:
    """A bag's walk sampled at frame times: ``times`` (N,) [s], ``q`` (N, 26) in
    ``model.joint_names()`` order, ``xyz`` (N, 3) and ``quaternion`` (N, 4, x y z w) of the torso in
    the odom frame, ``target_xy`` (N, 2) where the following camera looks."""

    def __init__(self, bag_path, fps: float = 10.0, max_seconds: float | None = None):
        if not fps > 0:
            raise ValueError(f"fps must be > 0, got {fps}")
        path = Path(bag_path)
        try:
            js = bag.joint_states(path)
            od = bag.odometry(path)
        except bag.BagError as exc:
            raise bag.BagError(f"cannot animate {path}: it needs joint_states and odom ({exc})") from None
        names = model.joint_names()
        q = np.full((len(js.t), len(names)), np.nan)
        index = {n: k for k, n in enumerate(js.names)}
        for k, name in enumerate(names):
            if name in index:
                q[:, k] = js.position[:, index[name]]
        for j in model.joints():  # a mimic joint not recorded follows its master (RHipYawPitch)
            k = names.index(j.name)
            if j.mimic and np.isnan(q[:, k]).all() and j.mimic in index:
                q[:, k] = q[:, names.index(j.mimic)]
        missing = [n for k, n in enumerate(names) if np.isnan(q[:, k]).all()]
        if missing:
            raise bag.BagError(f"cannot animate {path}: joint_states lacks the joints {missing}")
        keep = ~np.isnan(q).any(axis=1)
        if not keep.any():
            raise bag.BagError(f"cannot animate {path}: no joint_states message has every position")
        jt, q = self._sorted(js.t[keep], q[keep])
        ok = np.isfinite(od.xyz).all(axis=1) & np.isfinite(od.quaternion).all(axis=1)
        if not ok.any():
            raise bag.BagError(f"cannot animate {path}: no odom message has a finite pose")
        ot, xyz, quat = self._sorted(od.t[ok], od.xyz[ok], od.quaternion[ok])
        t0, t1 = max(jt[0], ot[0]), min(jt[-1], ot[-1])
        if t1 < t0:
            raise bag.BagError(f"cannot animate {path}: joint_states ({jt[0]:.2f}-{jt[-1]:.2f} s) and odom "
                               f"({ot[0]:.2f}-{ot[-1]:.2f} s) do not overlap in time")
        if max_seconds is not None:
            t1 = min(t1, t0 + max_seconds)
        n = int(math.floor((t1 - t0) * fps + 1e-6)) + 1
        self.times = t0 + np.arange(n) / fps
        self.q = _lerp(jt, q, self.times)
        self.xyz = _lerp(ot, xyz, self.times)
        self.quaternion = _nlerp(ot, quat, self.times)
        self.target_xy = _lerp(ot, _smooth(ot, xyz[:, :2], FOLLOW_SMOOTHING_S), self.times)
        span = (ot >= t0 - 1e-9) & (ot <= t1 + 1e-9)
        self.path_xy = xyz[span, :2] if span.any() else xyz[:, :2]

    @staticmethod
    def _sorted(t, *arrays):
        order = np.argsort(t, kind="stable")
        return (t[order], *(a[order] for a in arrays))

    def __len__(self) -> int:
        return len(self.times)


def _grid_texture(client: int, ground: int) -> None:
    """A checkerboard of GRID_M squares on the flat ground, so that the walk's progress shows while the
    camera follows: a texture on the terrain's visual (free to render, unlike extra bodies, which
    slow TinyRenderer down many times; a checker rather than thin lines, which alias into speckle
    far away). pybullet maps a texture tile onto TEXTURE_TILE_M x TEXTURE_TILE_M of its plane."""
    from PIL import Image

    cells = int(round(TEXTURE_TILE_M / GRID_M))
    rgb = np.array(GROUND_RGB)
    light = np.round(np.clip(rgb * (1 + CHECKER_CONTRAST), 0, 1) * 255).astype(np.uint8)
    dark = np.round(rgb * (1 - CHECKER_CONTRAST) * 255).astype(np.uint8)
    odd = (np.add.outer(np.arange(cells), np.arange(cells)) % 2).astype(bool)
    tex = np.where(odd[:, :, None], dark, light).astype(np.uint8)
    with tempfile.TemporaryDirectory() as tmp:
        name = str(Path(tmp) / "checker.png")
        Image.fromarray(tex).resize((TEXTURE_PX, TEXTURE_PX), Image.Resampling.NEAREST).save(name)
        tid = p.loadTexture(name, physicsClientId=client)
    p.changeVisualShape(ground, -1, textureUniqueId=tid, rgbaColor=[1, 1, 1, 1], physicsClientId=client)


def render_frames(bag_path, fps: float = 10.0, width: int = 320, height: int = 240,
                  max_seconds: float | None = None, follow: bool = True, terrain: Terrain | None = None,
                  grid: bool = True) -> Iterator[np.ndarray]:
    """Yield the frames (height x width x 3 uint8 arrays) of the walk recorded in ``bag_path``."""
    rec = Recording(bag_path, fps, max_seconds)
    with NaoSim(terrain=terrain) as sim:
        if grid and sim.terrain.kind == "flat":
            _grid_texture(sim.client, sim.ground)
        distance = CAMERA_DISTANCE_M
        fixed = None
        if not follow:  # one camera for the whole walk: aimed at the middle of the path, pulled back by its extent
            lo, hi = rec.path_xy.min(axis=0), rec.path_xy.max(axis=0)
            fixed = (lo + hi) / 2
            distance += float(np.linalg.norm(hi - lo))
        for k in range(len(rec)):
            sim.set_posture(rec.q[k], rec.xyz[k], rec.quaternion[k])
            x, y = rec.target_xy[k] if follow else fixed
            ground = float(sim.terrain.height(float(x), float(y))) if follow else 0.0
            yield sim.render(width, height, distance=distance, yaw=CAMERA_YAW_DEG, pitch=CAMERA_PITCH_DEG,
                             target=[float(x), float(y), ground + CAMERA_TARGET_Z_M])


def write_gif(bag_path, out_path, fps: float = 10.0, width: int = 320, height: int = 240,
              max_seconds: float | None = None, follow: bool = True, terrain: Terrain | None = None) -> Path:
    """Render the walk recorded in ``bag_path`` (rosbag2 with ``joint_states`` and ``odom``) at ``fps``
    frames per second of sim time, ``width`` x ``height`` pixels, from picture.py's 3/4 front view,
    the camera following the torso in x/y (``follow``; else one camera that sees the whole path), at
    most ``max_seconds`` from the start, and write it as a looping GIF to ``out_path``; returns it.

    A bag without joint_states or odom (or no bag) is a ``bag.BagError`` (a ValueError). GIF frame
    delays are whole hundredths of a second, so the playback speed is exact for fps dividing 100;
    Pillow merges consecutive identical frames (a robot standing still before a fixed camera) into one
    longer frame, so such a GIF holds fewer frames than fps x seconds but plays as long."""
    from PIL import Image

    if not fps > 0:
        raise ValueError(f"fps must be > 0, got {fps}")
    if int(width) != width or int(height) != height or width < 1 or height < 1:
        raise ValueError(f"width and height must be positive integers, got {width} x {height}")
    if max_seconds is not None and not max_seconds >= 0:
        raise ValueError(f"max_seconds must be >= 0 or None, got {max_seconds}")
    out = Path(out_path)
    # one palette, the first frame's, for all the frames (the scene's colours hardly change): a smaller
    # file, no colour flicker; frames are kept as 8-bit palette images (a quarter of the RGB memory)
    frames = []
    for rgb in render_frames(bag_path, fps, int(width), int(height), max_seconds, follow, terrain):
        image = Image.fromarray(np.ascontiguousarray(rgb))
        frames.append(image.quantize(colors=255, method=Image.Quantize.MEDIANCUT) if not frames else
                      image.quantize(palette=frames[0], dither=Image.Dither.NONE))
    out.parent.mkdir(parents=True, exist_ok=True)
    frames[0].save(out, format="GIF", save_all=True, append_images=frames[1:],
                   duration=max(10, int(round(100.0 / fps)) * 10), loop=0, optimize=False)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("bag", help="rosbag2 folder with joint_states and odom")
    parser.add_argument("--output", default="walk.gif", help="GIF file to write (%(default)s)")
    parser.add_argument("--fps", type=float, default=10.0, help="frames per second of sim time (%(default)s)")
    parser.add_argument("--width", type=int, default=320, help="pixels (%(default)s)")
    parser.add_argument("--height", type=int, default=240, help="pixels (%(default)s)")
    parser.add_argument("--max-seconds", type=float, default=None, help="only the first seconds of the bag")
    parser.add_argument("--no-follow", action="store_true", help="a fixed camera that sees the whole path")
    parser.add_argument("--terrain", default="flat", choices=TERRAIN_KINDS,
                        help="the ground the walk was recorded on (%(default)s)")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    try:
        out = write_gif(args.bag, args.output, args.fps, args.width, args.height, args.max_seconds,
                        not args.no_follow, Terrain(args.terrain))
    except ValueError as exc:
        parser.exit(2, f"error: {exc}\n")
    print(f"{out} ({out.stat().st_size / 1e6:.2f} MB, {time.perf_counter() - start:.1f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
