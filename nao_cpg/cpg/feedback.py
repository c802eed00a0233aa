"""Sensory feedback of the CPG walker, each part switchable with its gains (no ROS import).

``HeadingHold``: the torso's yaw (IMU orientation) held on a reference that turns at the commanded
rate, through the walker's ``turn`` input: a PI controller, turn = kp·e + ki·∫e with e the heading
error. A walk asked to go straight keeps its heading instead of drifting with the gait's small
left/right asymmetries, and a turn asked for is tracked rather than taken from the calibration
alone. (Heading control through a steering input of the CPG, as in Ijspeert's review, "Central
pattern generators for locomotion control in animals and robots", Neural Networks 21, 2008, §4:
the CPG's modulation inputs as the place where feedback and descending commands meet.)
"""
from __future__ import annotations

import itertools
import math
from collections import deque

from nao_cpg.geometry import wrap_angle

from ..fields import Bounds, check, is_number


#: the oldest senses the heading hold accounts for (ticks; cpg_node's look-ahead is at most 5 s)
MAX_AGE_TICKS = 512


class HeadingHold:
    """turn correction from the measured yaw; ``kp`` (per rad of error), ``ki`` (per rad·s), the
    correction clipped to ±``limit`` (the integral held where it would push past it). The error is
    averaged over the last ``window`` ticks (a gait cycle: the torso's yaw sways with every step, and
    a hold that followed the sway would steer against each step). A change of the commanded rate
    rebases the reference on the body's heading: each command counts from where the body is when it
    comes, as NAOqi's move does, so what lagged behind a turn is not made up after it."""

    def __init__(self, kp: float = 1.0, ki: float = 0.2, limit: float = 0.1, window: int = 1):
        self.kp, self.ki, self.limit = (Bounds(0.0).checked(f"heading {name}", v)
                                        for name, v in (("kp", kp), ("ki", ki), ("limit", limit)))
        self.window = Bounds(1, integer=True).checked("heading window", window)
        self.reference: float | None = None
        self.integral = 0.0
        self.errors: deque[float] = deque(maxlen=window)
        self.yaws: deque[float] = deque(maxlen=2 * window)  # unwrapped: continuous across ±pi
        self.steps: deque[float] = deque(maxlen=MAX_AGE_TICKS)  # the reference's last steps (rad)
        self.wz: float | None = None

    def reset(self, yaw: float) -> None:
        self.reference, self.integral = float(yaw), 0.0
        self.errors.clear()
        self.yaws.clear()
        self.steps.clear()

    def _lead(self, age: int) -> float:
        """How far the reference turned over the last ``age`` ticks."""
        return sum(itertools.islice(reversed(self.steps), age)) if age > 0 else 0.0

    def _trend(self) -> tuple[float, float]:
        """(heading, rate): the body's heading now (unwrapped, rad) and its turn (rad per tick). The
        yaw averaged over the last window (the sway averaged out) moved on by half a window at the
        rate between the last two windows' averages (none before there are two)."""
        yaws, w = list(self.yaws), self.window
        last = sum(yaws[-w:]) / len(yaws[-w:])
        rate = (last - sum(yaws[:w]) / w) / w if len(yaws) == 2 * w else 0.0
        return last + 0.5 * w * rate, rate

    def _rebase(self, age: int) -> None:
        """The reference on the body's heading; the window keeps the sway about the trend (its ticks'
        yaws moved on to now at the trend's rate), so the averaged error starts from zero."""
        heading, rate = self._trend()
        recent = list(self.yaws)[-self.window:]
        n = len(recent)
        self.errors = deque((heading - y - rate * (n - 0.5 - i) for i, y in enumerate(recent)), maxlen=self.window)
        self.reference, self.integral = wrap_angle(heading + self._lead(age)), 0.0

    def update(self, yaw: float, wz: float, dt: float, rate: float | None = None, age: int = 0) -> float:
        """The turn correction after ``dt`` more seconds of the commanded rate ``wz`` (rad/s), the torso
        at ``yaw`` (rad) ``age`` ticks ago (a controller that runs ahead of the sim senses the past: the
        yaw is held against the reference of then). ``rate``: what the reference turns at meanwhile,
        if not ``wz`` (the walker's: ``wz`` ramped in and out as its turn input is)."""
        age = min(int(age), MAX_AGE_TICKS - 1)
        if self.reference is None:
            self.reset(yaw)
        elif wz != self.wz and self.yaws:
            self._rebase(age)
        self.wz = wz
        self.yaws.append(yaw if not self.yaws else self.yaws[-1] + wrap_angle(yaw - self.yaws[-1]))
        step = (wz if rate is None else rate) * dt
        self.reference = wrap_angle(self.reference + step)
        self.steps.append(step)
        self.errors.append(wrap_angle(self.reference - self._lead(age) - yaw))
        error = sum(self.errors) / len(self.errors)
        integral = self.integral + error * dt
        out = self.kp * error + self.ki * integral
        if abs(out) <= self.limit or abs(self.kp * error + self.ki * self.integral) > abs(out):
            self.integral = integral  # no wind-up: the integral only grows while the output is not saturated
        return max(-self.limit, min(self.limit, self.kp * error + self.ki * self.integral))


class PhaseReset:
    """Foot contact entrains the rhythm (phase resetting, Aoi & Tsuchiya, "Locomotion control of a
    biped robot using nonlinear oscillators", Autonomous Robots 19, 2005): at each touchdown of a
    foot (its four FSRs' sum rising through ``touchdown_n``; lifted again below ``liftoff_n``) the body
    phase Θ moves by ``gain`` × its error against the phase at which that foot lands in the steady
    gait, so the rhythm follows the body when a step lands early or late. The steady phases are
    learned from the walker's own first ``learn_contacts`` touchdowns per foot once the gait is
    ramped in (their circular mean)."""

    def __init__(self, gain: float, touchdown_n: float = 15.0, liftoff_n: float = 5.0, learn_contacts: int = 4):
        check(is_number(gain) and 0 < gain <= 1, f"phase reset gain must be in (0, 1], got {gain!r}")
        check(0 <= liftoff_n < touchdown_n, f"need 0 <= liftoff_n < touchdown_n, got {liftoff_n}, {touchdown_n}")
        self.gain, self.touchdown_n, self.liftoff_n = float(gain), float(touchdown_n), float(liftoff_n)
        self.learn_contacts = int(learn_contacts)
        self.loaded = [True, True]  # the walk starts standing on both feet
        self.samples: list[list[float]] = [[], []]
        self.reference: list[float | None] = [None, None]
        self.resets = 0

    def update(self, net, fsr, steady: bool = True) -> None:
        """One tick: ``fsr`` (8,) the foot forces (N, left foot first); ``steady``: the gait is ramped
        in (touchdown phases may be learned)."""
        phase = net.body_phase
        for side in (0, 1):
            load = float(sum(fsr[4 * side:4 * side + 4]))
            if self.loaded[side]:
                self.loaded[side] = load >= self.liftoff_n
                continue
            if load < self.touchdown_n:
                continue
            self.loaded[side] = True
            if phase is None:
                continue
            if self.reference[side] is None:
                if steady:
                    self.samples[side].append(phase)
                    if len(self.samples[side]) == self.learn_contacts:
                        s = self.samples[side]
                        self.reference[side] = math.atan2(sum(math.sin(a) for a in s), sum(math.cos(a) for a in s))
                continue
            net.shift_body(self.gain * wrap_angle(self.reference[side] - phase))
            self.resets += 1


class NominalGyro:
    """The torso's angular velocity the steady gait has at each phase of its cycle, learned as it
    walks: ``bins`` phase bins, each an exponential mean over ``cycles`` gait cycles of
    ``ticks_per_cycle`` ticks. ``deviation(phase, gyro)`` is what a push or the ground adds to the
    gait's own sway (None until every bin has been visited ``warm`` times): what a balance reflex
    should act on, not the sway itself."""

    def __init__(self, ticks_per_cycle: int, bins: int = 24, cycles: float = 4.0, warm: int = 2):
        check(isinstance(bins, int) and bins >= 4, f"nominal gyro bins must be a whole number >= 4, got {bins!r}")
        check(is_number(cycles) and cycles >= 1, f"nominal gyro cycles must be >= 1, got {cycles!r}")
        check(ticks_per_cycle >= bins, f"nominal gyro: {ticks_per_cycle} ticks a cycle for {bins} bins")
        self.bins, self.warm = bins, int(warm)
        self.rate = min(1.0, bins / (float(cycles) * ticks_per_cycle))  # per tick spent in a bin
        self.mean = [[0.0, 0.0, 0.0] for _ in range(bins)]
        self.visits = [0] * bins
        self._last_bin: int | None = None

    def _bin(self, phase: float) -> int:
        return int((phase % (2 * math.pi)) / (2 * math.pi) * self.bins) % self.bins

    def deviation(self, phase: float, gyro) -> list[float] | None:
        """The gyro's deviation from the nominal at ``phase`` (rad), then the nominal updated with it."""
        b = self._bin(phase)
        mean = self.mean[b]
        out = [float(g) - m for g, m in zip(gyro, mean)] if min(self.visits) >= self.warm else None
        if b != self._last_bin:
            self.visits[b] += 1
            self._last_bin = b
        rate = 1.0 if self.visits[b] == 1 and out is None and mean == [0.0, 0.0, 0.0] else self.rate
        for k in range(3):
            mean[k] += rate * (float(gyro[k]) - mean[k])
        return out
