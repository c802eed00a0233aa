"""The in-process episode loop (nao_cpg.episode) on a scripted stand-in for NaoSim: what each tick
sends, what is recorded, and the termination rule (fall, then ``until``, then the tick limit)."""
import math

import numpy as np
import pytest

from nao_cpg import episode


class ScriptedSim:
    """NaoSim's interface as the loop uses it: the torso walks +1 cm in x per tick, falls at tick
    ``fall_at`` (1-based), support margins from a list (NaN: no foot on the ground)."""

    control_hz = 100

    def __init__(self, fall_at: int | None = None, margins=()):
        self.ticks, self.fall_at, self.margins = 0, fall_at, list(margins)
        self.sent = []
        self.fallen = False

    @property
    def time(self) -> float:
        return self.ticks / self.control_hz

    def follow_trajectory(self, names, times_from_now, positions):
        self.sent.append((names, times_from_now, positions))

    def tick(self):
        self.ticks += 1
        self.fallen = self.fallen or (self.fall_at is not None and self.ticks >= self.fall_at)

    def torso(self):
        class Torso:
            position = np.array([0.01 * self.ticks, 0.0, 0.3])
            orientation = np.array([0.0, 0.0, 0.0, 1.0])
        return Torso()

    def support_margin(self) -> float:
        return self.margins[self.ticks - 1]


def counter(names=("A", "B")):
    steps = iter(range(1000))
    return episode.StepController(names, 0.01, lambda: [float(next(steps)), 0.5])


def test_each_tick_sends_a_one_point_trajectory_reaching_the_angles_in_one_period():
    sim = ScriptedSim()
    walked = episode.run(sim, counter(), 3, keep_commands=True)
    assert sim.sent == [(["A", "B"], [0.01], [[float(k), 0.5]]) for k in range(3)]
    assert walked.ticks == 3 and walked.terminated is None and not walked.fell
    assert walked.times == [0.01, 0.02, 0.03] and walked.commands == [[0.0, 0.5], [1.0, 0.5], [2.0, 0.5]]
    assert walked.start == (0.0, 0.0, 0.0) and walked.torso[-1] == pytest.approx((0.03, 0.0, 0.0))
    assert walked.moved.forward_m == pytest.approx(0.03) and walked.duration_s == pytest.approx(0.03)
    assert walked.torso_z == [0.3] * 3


def test_a_fall_ends_the_episode_before_until_is_asked():
    asked = []

    def until(ep):
        asked.append(ep.ticks)
        return "reached" if ep.ticks >= 2 else None

    walked = episode.run(ScriptedSim(fall_at=2), counter(), 10, until=until)
    assert walked.fell and walked.terminated == "fell" and walked.ticks == 2 and asked == [1]
    walked = episode.run(ScriptedSim(fall_at=5), counter(), 10, until=until)
    assert not walked.fell and walked.terminated == "reached" and walked.ticks == 2


def test_without_a_tick_limit_until_ends_it_and_commands_are_kept_only_when_asked():
    walked = episode.run(ScriptedSim(), counter(), None, until=lambda ep: "time" if ep.duration_s >= 0.05 else None)
    assert walked.ticks == 5 and walked.terminated == "time" and walked.commands == []


def test_before_tick_runs_before_each_step_with_the_tick_index_of_the_call():
    sim, seen = ScriptedSim(), []
    first = episode.run(sim, counter(), 2, before_tick=lambda k: seen.append((k, sim.ticks)))
    more = episode.run(sim, counter(), 2, before_tick=lambda k: seen.append((k, sim.ticks)), episode=first)
    assert seen == [(0, 0), (1, 1), (0, 2), (1, 3)]
    assert more is first and more.ticks == 4 and more.start == (0.0, 0.0, 0.0)


def test_the_support_margin_is_the_smallest_finite_one():
    walked = episode.run(ScriptedSim(margins=[math.nan, 0.02, -0.01, math.nan, 0.03]), counter(), 5,
                         support_margin=True)
    assert walked.min_support_margin_m == -0.01
    walked = episode.run(ScriptedSim(margins=[math.nan] * 3), counter(), 3, support_margin=True)
    assert walked.min_support_margin_m is None


def test_recorded_commands_replay_in_order_and_then_end():
    rows = [[0.1, 0.2], [0.3, 0.4]]
    replay = episode.RecordedCommands(("A", "B"), rows, 0.01)
    sim = ScriptedSim()
    walked = episode.run(sim, replay, replay.ticks, keep_commands=True)
    assert [positions for _, _, positions in sim.sent] == [[r] for r in rows]
    assert walked.ticks == 2 and [list(c) for c in walked.commands] == rows
