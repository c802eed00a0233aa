"""A picture of the simulated NAO standing, rendered offscreen with pybullet's TinyRenderer (no display).

    python -m nao_cpg.sim.picture --output docs/nao_standing.png
"""
from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib.image

from nao_cpg.sim.terrain import KINDS as TERRAIN_KINDS, Terrain
from nao_cpg.sim.world import NaoSim

# 3/4 front view of a robot that stands at the origin facing +x: camera in front and to its left,
# a little above the head, looking at the middle of the robot.
CAMERA_DISTANCE_M = 0.95
CAMERA_YAW_DEG = 130.0
CAMERA_PITCH_DEG = -15.0
CAMERA_TARGET_Z_M = 0.25


def write_picture(path, posture: str = "StandInit", settle_s: float = 2.0, width: int = 800,
                  height: int = 600, terrain: Terrain | None = None) -> Path:
    """Stand the robot in ``posture``, let it settle for ``settle_s`` of sim time, render it from a 3/4
    front view and write the picture to ``path`` (PNG); returns the path."""
    path = Path(path)
    with NaoSim(initial_posture=posture, terrain=terrain) as sim:
        sim.run(settle_s)
        x, y = sim.torso().position[:2]
        rgb = sim.render(width, height, distance=CAMERA_DISTANCE_M, yaw=CAMERA_YAW_DEG,
                         pitch=CAMERA_PITCH_DEG, target=[x, y, CAMERA_TARGET_Z_M])
    path.parent.mkdir(parents=True, exist_ok=True)
    matplotlib.image.imsave(path, rgb, format="png")
    return path


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", default="docs/nao_standing.png", help="PNG file to write (%(default)s)")
    parser.add_argument("--posture", default="StandInit", help="StandInit, StandZero or Crouch (%(default)s)")
    parser.add_argument("--settle-s", type=float, default=2.0, help="sim time to settle before the shot (%(default)s)")
    parser.add_argument("--terrain", default="flat", choices=TERRAIN_KINDS, help="ground (%(default)s)")
    parser.add_argument("--width", type=int, default=800, help="pixels (%(default)s)")
    parser.add_argument("--height", type=int, default=600, help="pixels (%(default)s)")
    args = parser.parse_args(argv)
    out = write_picture(args.output, args.posture, args.settle_s, args.width, args.height, Terrain(args.terrain))
    print(out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
