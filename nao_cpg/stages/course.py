"""A scripted course for the steered CPG walker (``nao-cpg walk --vx --wz`` or ``--course``): legs of
(vx, wz, seconds) sent to cpg_node as cmd_vel, each at an exact tick. The sim pauses itself at the
end of each leg (sim_node's ``pause_at_s``), the next command is sent and has reached cpg_node
before the physics runs on, so the same course walks the same bag. What each leg walked is read
back from the bag's odometry; ``path_figure`` draws the torso's x–y path (no ROS import here).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from nao_cpg.cpg.walker import STEERED
from nao_cpg.stages import InputError

#: cpg_node's parameters for the steered walker (``nao_cpg.cpg.walker.STEERED``) beside a lockstep sim:
#: no look-ahead, so its feedback acts on the state it answers as in-process (with cpg_node's default
#: 0.3 s the ankle reflex acts on senses that old, and a course walked so fell: docs/cpg.md)
STEERED_PARAMS = {"body_tau": STEERED.body_tau, "heading_kp": STEERED.heading_kp,
                  "balance_pitch": STEERED.balance_pitch, "lookahead_s": 0.0}


@dataclass(frozen=True)
class Leg:
    vx: float  # m/s
    wz: float  # rad/s, > 0 left
    seconds: float  # sim s

    def __post_init__(self):
        for name in ("vx", "wz", "seconds"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise InputError(f"course leg {name} must be a finite number, got {v!r}")
        if self.seconds <= 0:
            raise InputError(f"course leg seconds must be > 0, got {self.seconds}")


def parse_course(specs: Sequence[str]) -> list[Leg]:
    """``["vx,wz,seconds", ...]`` (e.g. ``0.08,0,10 0.08,0.3,5.2``) as legs; InputError naming the bad one."""
    legs = []
    for spec in specs:
        parts = spec.split(",")
        try:
            if len(parts) != 3:
                raise ValueError
            legs.append(Leg(*(float(p) for p in parts)))
        except ValueError:
            raise InputError(f"course leg {spec!r}: give vx,wz,seconds (m/s, rad/s, s), e.g. 0.08,0.3,5") from None
    if not legs:
        raise InputError("a course needs at least one leg")
    return legs


def boundaries(legs: Sequence[Leg]) -> list[float]:
    """The sim seconds after the start at which each leg ends."""
    return [float(v) for v in np.cumsum([leg.seconds for leg in legs])]


def leg_results(t: np.ndarray, pose: np.ndarray, legs: Sequence[Leg]) -> list[dict]:
    """Per leg, from the ticks (``t`` s, ``pose`` (n, 3) x, y, yaw) of the walk: the straight-line
    distance its torso covered, that over the leg's time, and the yaw turned (first to last tick)."""
    t = t - t[0]
    yaw = np.unwrap(pose[:, 2])
    out, begin = [], 0.0
    for leg, end in zip(legs, boundaries(legs)):
        k = np.flatnonzero((t >= begin - 1e-6) & (t <= end + 1e-6))
        if k.size < 2:
            break
        a, b = k[0], k[-1]
        span, metres = float(t[b] - t[a]), math.hypot(*(float(v) for v in pose[b, :2] - pose[a, :2]))
        turned = float(yaw[b] - yaw[a])
        out.append({"vx": leg.vx, "wz": leg.wz, "seconds": leg.seconds, "distance_m": metres,
                    "speed_m_s": metres / span, "turned_deg": math.degrees(turned), "turn_rate": turned / span})
        begin = end
    return out


def path_figure(t: np.ndarray, pose: np.ndarray, legs: Sequence[Leg], path: Path, title: str) -> Path:
    """The torso's x–y path, each leg in its own colour, labelled with its command."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = t - t[0]
    fig, ax = plt.subplots(figsize=(6, 6))
    begin = 0.0
    for k, (leg, end) in enumerate(zip(legs, boundaries(legs))):
        m = (t >= begin - 1e-6) & (t <= end + 1e-6)
        ax.plot(pose[m, 0], pose[m, 1], lw=2, color=f"C{k % 10}",
                label=f"{leg.seconds:g} s at vx {leg.vx:g} m/s, wz {leg.wz:+g} rad/s")
        begin = end
    ax.plot(*pose[0, :2], "ko", label="start")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return path
