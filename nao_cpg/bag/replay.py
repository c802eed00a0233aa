"""Open-loop replay of a recorded bag on sim time: which joint commands to send at each sim tick.

The recording's time line starts at its first joint_states stamp ``t_rec0``; the replay's at the
first sim tick ``T0`` it is stepped with. At replay tick ``T0 + s`` the sim is given what makes it be
where the recording was at ``t_rec0 + s``:

- ``source="joint_states"`` (the measured angles, as the thesis replayed them): one point, the
  recorded positions at ``t_rec0 + s + lead_ticks * tick_s``, reached ``tick_s`` after it is applied
  (``time_from_start = tick_s``). The sim applies a command that answers tick ``s`` from the tick after
  next (it steps once between publishing the state and reading commands), hence ``lead_ticks = 2``.
  On the recording's grid the recorded sample itself is sent (not an interpolation that would carry
  the last bits of two runs' different sim times into the replay): a replay is repeatable. The
  measured angles lag the commands that made them (servo lag, sag under load), so they walk a
  little shorter than the commands do;
- ``source="joint_trajectory"`` (the recorded commands, exactly): every recorded command whose
  recorded sim time falls in ``[t_rec0 + s, t_rec0 + s + tick_s)``, unchanged, so the sim applies
  each at the same tick of the replay as it did in the recording.

With ``loop`` the replay starts over after ``period_s`` (the recording's length + one tick).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .arrays import Command, commands, joint_states
from .store import BagError

SOURCES = ("joint_states", "joint_trajectory")


@dataclass
class Step:
    """What to send at one tick: commands (a list of ``Command``; for source joint_states a single
    one-point command), and whether the replay has ended (nothing more will come)."""
    commands: list[Command]
    finished: bool


class Replay:
    def __init__(self, bag: str | Path, source: str = "joint_states", loop: bool = False,
                 tick_s: float | None = None, lead_ticks: float = 2):
        if source not in SOURCES:
            raise BagError(f"source must be one of {', '.join(SOURCES)}, got {source!r}")
        self.bag, self.source, self.loop, self.lead_ticks = Path(bag), source, bool(loop), float(lead_ticks)
        if source == "joint_states":
            self.states = joint_states(bag)
            if len(self.states.t) < 2:
                raise BagError(f"bag {bag}: {len(self.states.t)} joint_states message(s), too few to replay")
            if not np.all(np.isfinite(self.states.position)):
                raise BagError(f"bag {bag}: joint_states without positions for every joint")
            self.t_rec0 = float(self.states.t[0])
            end = float(self.states.t[-1])
            self.commands: list[Command] = []
        else:
            try:
                self.states = joint_states(bag)
            except BagError:
                self.states = None
            self.commands = sorted(commands(bag, states=self.states), key=lambda c: c.t)
            self.t_rec0 = float(self.states.t[0]) if self.states is not None else self.commands[0].t
            end = max(self.commands[-1].t, float(self.states.t[-1]) if self.states is not None else -np.inf)
        if tick_s is None:
            have = self.states is not None and len(self.states.t) > 1
            tick_s = float(np.median(np.diff(self.states.t))) if have else 0.01
        if not tick_s > 0:
            raise BagError(f"bag {bag}: cannot tell the control tick from its joint_states stamps")
        self.tick_s = float(tick_s)
        self.duration_s = end - self.t_rec0
        self.period_s = self.duration_s + self.tick_s
        self.offsets = np.array([c.t - self.t_rec0 for c in self.commands])
        self.t0: float | None = None
        self._next = 0

    @property
    def names(self) -> tuple[str, ...]:
        return self.states.names if self.source == "joint_states" else ()

    def start(self) -> None:
        """Begin again: the next ``step()`` is the replay's first tick."""
        self.t0, self._next = None, 0

    def send_offset(self, k: int) -> float:
        """The replay time (from T0) at which recorded command ``k`` is sent (source joint_trajectory);
        a command recorded before the recording's first joint_states goes at the first tick."""
        return max(np.floor(self.offsets[k] / self.tick_s + 1e-6), 0.0) * self.tick_s

    def _recorded_at(self, at: float) -> np.ndarray:
        """The recorded angles at ``at``: the sample stamped there (within 1 us: the sim times of two
        runs differ in their last bits, and interpolating would carry those bits into the replay),
        else interpolated between the two around it."""
        t = self.states.t
        k = int(np.clip(np.searchsorted(t, at), 1, len(t) - 1))
        nearest = k if abs(t[k] - at) <= abs(t[k - 1] - at) else k - 1
        if abs(t[nearest] - at) < 1e-6:
            return self.states.position[nearest].copy()
        w = (at - t[k - 1]) / (t[k] - t[k - 1])
        return (1.0 - w) * self.states.position[k - 1] + w * self.states.position[k]

    def step(self, t_sim: float) -> Step:
        """The commands for the sim tick at ``t_sim`` (ticks must come in increasing order)."""
        if self.t0 is None:
            self.t0 = float(t_sim)
        s = float(t_sim) - self.t0
        if self.loop and s >= self.period_s - 1e-9:
            laps = np.floor((s + 1e-9) / self.period_s)
            self.t0 += laps * self.period_s
            s = float(t_sim) - self.t0
            self._next = 0
        if self.source == "joint_states":
            if s > self.duration_s + 1e-9:
                return Step([], True)
            q = self._recorded_at(min(self.t_rec0 + s + self.lead_ticks * self.tick_s, float(self.states.t[-1])))
            cmd = Command(t_sim, self.states.names, [(self.tick_s, q, np.zeros(0), np.zeros(0), np.zeros(0))],
                          0.0, 0.0)
            return Step([cmd], not self.loop and s >= self.duration_s - 1e-9)
        out = []
        while self._next < len(self.commands) and self.offsets[self._next] < s + self.tick_s - 1e-6:
            out.append(self.commands[self._next])
            self._next += 1
        done = self._next >= len(self.commands) and s >= self.duration_s - 1e-9
        return Step(out, done and not self.loop)
