"""From a velocity command (cmd_vel's vx, wz) to the CPG walker's inputs, through a calibration the
walker measured on itself (``nao_cpg.stages.calibrate``); no ROS import.

The calibration holds a line through the walker's input space, as ``keys`` (``Drive``s, turn 0), in
the order they walk faster: the steady forward speed the walker reached straight ahead at each, and
its turn rate per unit of the ``turn`` input there, turning left and turning right (a learned gait is
not quite symmetric). Between two keys every input is interpolated linearly. The default line
(``nao_cpg.stages.calibrate.KEYS``) shortens the learned gait's swing below its speed and, above it,
goes towards a faster gait: a higher cadence, a longer swing, a softer balance reflex (docs/cpg.md).
``drive(vx, wz)`` inverts it: the point of the line whose speed is vx (clipped to the speeds
measured), then the turn input that gives wz there. vx = wz = 0 asks the walker to stop: the swing
fades out (over a cycle, through ``DriveFilter``) and the robot stands in the gait's mean posture, the
oscillators still running, ready to walk off again.
"""
from __future__ import annotations

import math
from dataclasses import astuple, dataclass, fields, replace

import numpy as np

from ..fields import check, is_number
from .drive import RANGES, Drive

STOP = Drive(sagittal=0.0, lateral=0.0, arms=0.0)
#: the inputs a key holds (all but the turn, which the map sets from wz)
KEY_INPUTS = tuple(f.name for f in fields(Drive) if f.name != "turn")


@dataclass(frozen=True)
class Calibration:
    """``keys`` (K,) the inputs walked (``Drive``s with turn 0), in order of ``vx`` (K,), the steady
    forward speed at each (m/s, increasing); ``turn_gain`` (K,) the turn rate per unit of ``turn`` at
    each (rad/s), measured turning left with the input ``turn``, the largest the map asks for, and
    ``turn_gain_right`` the same turning right (None: as left); ``turn`` (K,) the turn input walked at
    each key, the largest the map asks for there (a number: the same at every key); ``seconds`` how
    long each walk was."""

    keys: tuple[Drive, ...]
    vx: tuple[float, ...]
    turn_gain: tuple[float, ...]
    turn: tuple[float, ...]
    seconds: float
    turn_gain_right: tuple[float, ...] | None = None

    def __post_init__(self):
        if self.turn_gain_right is None:
            object.__setattr__(self, "turn_gain_right", self.turn_gain)
        if is_number(self.turn):
            object.__setattr__(self, "turn", (self.turn,) * len(self.turn_gain))
        keys = tuple(self.keys)
        check(all(isinstance(k, Drive) and k.turn == 0.0 for k in keys),
              f"calibration keys must be Drives with turn 0, got {self.keys!r}")
        object.__setattr__(self, "keys", keys)
        for name in ("vx", "turn_gain", "turn_gain_right", "turn"):
            values = tuple(float(v) for v in getattr(self, name))
            check(len(values) >= 2 and all(math.isfinite(v) for v in values),
                  f"calibration {name} must be at least 2 finite numbers, got {getattr(self, name)!r}")
            object.__setattr__(self, name, values)
        check(len(self.keys) == len(self.vx) == len(self.turn_gain) == len(self.turn_gain_right) == len(self.turn),
              "calibration keys, vx, turn_gain, turn_gain_right and turn must have one value each per key")
        check(all(b > a for a, b in zip(self.vx, self.vx[1:])),
              f"calibration vx must increase along the keys, got {self.vx}")
        for name in ("turn_gain", "turn_gain_right"):
            check(all(g > 0 for g in getattr(self, name)), f"calibration {name} must be > 0, got {getattr(self, name)}")
        check(all(0 < t <= RANGES["turn"][1] for t in self.turn),
              f"calibration turn must be in (0, {RANGES['turn'][1]:g}], got {self.turn!r}")

    @property
    def vx_range(self) -> tuple[float, float]:
        return self.vx[0], self.vx[-1]

    def _at(self, vx: float) -> float:
        """Where on the line (0 .. K-1, fractional) the walker walks ``vx`` (clipped to the keys')."""
        return float(np.interp(vx, self.vx, np.arange(len(self.vx))))

    def _gain(self, u: float, left: bool) -> float:
        return float(np.interp(u, np.arange(len(self.vx)), self.turn_gain if left else self.turn_gain_right))

    def _turn(self, u: float) -> float:
        return float(np.interp(u, np.arange(len(self.vx)), self.turn))

    def inputs(self, vx: float) -> Drive:
        """The inputs (turn 0) at which the walker walks ``vx`` straight ahead (clipped to the keys')."""
        u = self._at(vx)
        k = min(int(u), len(self.keys) - 2)
        a, b = np.array(astuple(self.keys[k])), np.array(astuple(self.keys[k + 1]))
        return Drive(*((1 - (u - k)) * a + (u - k) * b))

    def wz_max(self, vx: float) -> float:
        """The largest |wz| (rad/s) the map gives either way while walking at ``vx`` (what was measured)."""
        u = self._at(vx)
        return min(self._gain(u, True), self._gain(u, False)) * self._turn(u)

    def drive(self, vx: float, wz: float) -> Drive:
        """The inputs for forward speed ``vx`` (m/s) and turn rate ``wz`` (rad/s, > 0 left); both are
        clipped to what was measured (the turn input to ±``turn`` there). 0, 0 is ``STOP``."""
        check(is_number(vx) and math.isfinite(vx) and is_number(wz) and math.isfinite(wz),
              f"vx and wz must be finite numbers, got {vx!r}, {wz!r}")
        if vx == 0.0 and wz == 0.0:
            return STOP
        u = self._at(vx)
        gain, most = self._gain(u, wz >= 0), self._turn(u)
        return replace(self.inputs(vx), turn=min(max(wz / gain, -most), most))

    def as_dict(self) -> dict:
        return {"keys": [{n: getattr(k, n) for n in KEY_INPUTS} for k in self.keys], "vx": list(self.vx),
                "turn_gain": list(self.turn_gain), "turn_gain_right": list(self.turn_gain_right),
                "turn": list(self.turn), "seconds": self.seconds}

    @classmethod
    def from_dict(cls, doc) -> "Calibration":
        """From ``as_dict``'s mapping; also from the earlier form, a ``sagittal`` list at one ``cadence``."""
        check(isinstance(doc, dict), f"a calibration must be a mapping, got {type(doc).__name__}")
        doc = dict(doc)
        if "sagittal" in doc and "keys" not in doc:
            cadence = doc.pop("cadence", 1.0)
            doc["keys"] = [{"sagittal": s, "cadence": cadence} for s in doc.pop("sagittal")]
        keys = {"keys", "vx", "turn_gain", "turn_gain_right", "turn", "seconds"}
        check(set(doc) <= keys and keys - {"turn_gain_right"} <= set(doc),
              f"a calibration has {sorted(keys)}, got {sorted(doc)}")
        check(isinstance(doc["keys"], list) and all(isinstance(k, dict) and set(k) <= set(KEY_INPUTS)
                                                    for k in doc["keys"]),
              f"calibration keys must be a list of mappings of {', '.join(KEY_INPUTS)}, got {doc['keys']!r}")
        return cls(**dict(doc, keys=tuple(Drive(**k) for k in doc["keys"])))


def fit(keys, vx_straight, wz_left, wz_right, turn, seconds: float) -> Calibration:
    """The calibration from walks at each of ``keys`` (``Drive``s, in the line's order): straight
    (``vx_straight``, m/s; NaN where the walker fell) and with the input ``turn`` (K,) and ``-turn``
    (``wz_left``, ``wz_right``: the turn rates less the straight walk's, rad/s). The line ends before
    the first key at which the walker fell or did not walk faster than at the one before (it
    saturates or staggers)."""
    v, w, wr, turn = (np.asarray(a, float) for a in (vx_straight, wz_left, wz_right, turn))
    check(len(keys) == len(v) == len(w) == len(wr) == len(turn) and bool(np.isfinite([v[0], w[0], wr[0]]).all()),
          "fit needs a walk straight and either way at every key, the first of them standing")
    keep = [0]
    for k in range(1, len(keys)):
        if not (np.isfinite(w[k]) and np.isfinite(wr[k]) and v[k] > v[keep[-1]]):
            break
        keep.append(k)
    check(len(keep) >= 2, f"the walker fell or walked no faster at the line's second key "
                          f"(straight: {', '.join(f'{x:.3f}' for x in v[:2])} m/s)")
    gain, right = (tuple(np.maximum(np.abs(g[keep]) / np.abs(turn[keep]), 1e-6)) for g in (w, wr))
    return Calibration(tuple(keys[k] for k in keep), tuple(v[keep]), gain, tuple(np.abs(turn[keep])), float(seconds),
                       right)
