"""From a velocity command (cmd_vel's vx, wz) to the CPG walker's inputs, through a calibration the
walker measured on itself (``nao_cpg.stages.calibrate``); no ROS import.

The calibration holds, for a grid of sagittal swing amplitudes, the steady forward speed the walker
reached straight ahead and its turn rate per unit of the ``turn`` input, turning left and turning
right (a learned gait is not quite symmetric). ``drive(vx, wz)`` inverts it:
the amplitude whose speed is vx (interpolated, clipped to the speeds measured), then the turn input
that gives wz at that amplitude. vx = wz = 0 asks the walker to stop: the swing fades out (over a
cycle, through ``DriveFilter``) and the robot stands in the gait's mean posture, the oscillators
still running, ready to walk off again.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .drive import RANGES, Drive
from ..fields import check, is_number

STOP = Drive(sagittal=0.0, lateral=0.0, arms=0.0)


@dataclass(frozen=True)
class Calibration:
    """``sagittal`` (K,) amplitudes walked, increasing; ``vx`` (K,) the steady forward speed at each
    (m/s, increasing); ``turn_gain`` (K,) the turn rate per unit of ``turn`` at each (rad/s), measured
    turning left with the input ``turn``, the largest the map asks for, and ``turn_gain_right`` the
    same turning right (None: as left); ``seconds`` how long each walk was, ``cadence`` the cadence
    they walked at."""

    sagittal: tuple[float, ...]
    vx: tuple[float, ...]
    turn_gain: tuple[float, ...]
    turn: float
    seconds: float
    cadence: float = 1.0
    turn_gain_right: tuple[float, ...] | None = None

    def __post_init__(self):
        if self.turn_gain_right is None:
            object.__setattr__(self, "turn_gain_right", self.turn_gain)
        for name in ("sagittal", "vx", "turn_gain", "turn_gain_right"):
            values = tuple(float(v) for v in getattr(self, name))
            check(len(values) >= 2 and all(math.isfinite(v) for v in values),
                  f"calibration {name} must be at least 2 finite numbers, got {getattr(self, name)!r}")
            object.__setattr__(self, name, values)
        check(len(self.sagittal) == len(self.vx) == len(self.turn_gain) == len(self.turn_gain_right),
              "calibration sagittal, vx, turn_gain and turn_gain_right must have one value each per amplitude")
        check(all(b > a for a, b in zip(self.sagittal, self.sagittal[1:])), "calibration sagittal must increase")
        check(all(b > a for a, b in zip(self.vx, self.vx[1:])),
              f"calibration vx must increase with the amplitude, got {self.vx}")
        for name in ("turn_gain", "turn_gain_right"):
            check(all(g > 0 for g in getattr(self, name)), f"calibration {name} must be > 0, got {getattr(self, name)}")
        check(is_number(self.turn) and 0 < self.turn <= RANGES["turn"][1],
              f"calibration turn must be in (0, {RANGES['turn'][1]:g}], got {self.turn!r}")

    @property
    def vx_range(self) -> tuple[float, float]:
        return self.vx[0], self.vx[-1]

    def wz_max(self, vx: float) -> float:
        """The largest |wz| (rad/s) the map gives either way while walking at ``vx`` (what was measured)."""
        s = float(np.interp(vx, self.vx, self.sagittal))
        return min(float(np.interp(s, self.sagittal, g)) for g in (self.turn_gain, self.turn_gain_right)) * self.turn

    def drive(self, vx: float, wz: float) -> Drive:
        """The inputs for forward speed ``vx`` (m/s) and turn rate ``wz`` (rad/s, > 0 left); both are
        clipped to what was measured (the turn input to ±``turn``). 0, 0 is ``STOP``."""
        check(is_number(vx) and math.isfinite(vx) and is_number(wz) and math.isfinite(wz),
              f"vx and wz must be finite numbers, got {vx!r}, {wz!r}")
        if vx == 0.0 and wz == 0.0:
            return STOP
        s = float(np.interp(vx, self.vx, self.sagittal))
        gain = float(np.interp(s, self.sagittal, self.turn_gain if wz >= 0 else self.turn_gain_right))
        return Drive(sagittal=s, cadence=self.cadence, turn=min(max(wz / gain, -self.turn), self.turn))

    def as_dict(self) -> dict:
        return {"sagittal": list(self.sagittal), "vx": list(self.vx), "turn_gain": list(self.turn_gain),
                "turn_gain_right": list(self.turn_gain_right), "turn": self.turn, "seconds": self.seconds,
                "cadence": self.cadence}

    @classmethod
    def from_dict(cls, doc) -> "Calibration":
        check(isinstance(doc, dict), f"a calibration must be a mapping, got {type(doc).__name__}")
        keys = {"sagittal", "vx", "turn_gain", "turn_gain_right", "turn", "seconds", "cadence"}
        check(set(doc) <= keys and keys - {"cadence", "turn_gain_right"} <= set(doc),
              f"a calibration has {sorted(keys)}, got {sorted(doc)}")
        return cls(**doc)


def fit(sagittal, vx_straight, wz_left, wz_right, turn: float, seconds: float, cadence: float = 1.0) -> Calibration:
    """The calibration from walks at each amplitude of ``sagittal``: straight (``vx_straight``, m/s)
    and with the input ``turn`` and ``-turn`` (``wz_left``, ``wz_right``: the turn rates less the
    straight walk's, rad/s). Amplitudes at which the speed does not grow any more (the walker
    saturates or staggers) are left out from the first such one on."""
    s, v, w, wr = (np.asarray(a, float) for a in (sagittal, vx_straight, wz_left, wz_right))
    order = np.argsort(s)
    s, v, w, wr = s[order], v[order], w[order], wr[order]
    keep = [0]
    for k in range(1, len(s)):
        if v[k] <= v[keep[-1]]:
            break
        keep.append(k)
    gain, right = (tuple(np.maximum(np.abs(g[keep]) / abs(turn), 1e-6)) for g in (w, wr))
    return Calibration(tuple(s[keep]), tuple(v[keep]), gain, abs(float(turn)), float(seconds), float(cadence), right)
