"""The controller timing of walk_node and cpg_node (nao_cpg.nodes.ahead, no ROS)."""
import numpy as np
import pytest

from nao_cpg.nodes.ahead import Ahead

DT = 0.01


class Counter:
    """A controller whose angle is the number of ticks it was stepped (and that reports it too)."""

    def __init__(self):
        self.n = 0

    def step(self):
        self.n += 1
        return np.array([float(self.n)])


def test_without_look_ahead_one_point_one_tick_ahead_per_state():
    c = Counter()
    ahead = Ahead(c.step, DT, 0.0, info=lambda: c.n)
    ahead.reset(5.0)
    for k in range(1, 4):
        times, angles, info = ahead.answer(5.0 + (k - 1) * DT)
        assert times == pytest.approx([DT]) and angles.tolist() == [[k]] and info == k


def test_output_follows_sim_time_not_the_states_answered():
    """A controller that missed 5 states steps on by the 5 ticks they spanned."""
    c = Counter()
    ahead = Ahead(c.step, DT, 0.0)
    ahead.reset(0.0)
    ahead.answer(0.0)
    times, angles, _ = ahead.answer(0.06)  # the states of 0.01..0.05 never reached it
    assert angles.tolist() == [[7]] and times == pytest.approx([DT])


def test_look_ahead_plans_the_coming_ticks_and_reports_the_next_one():
    c = Counter()
    ahead = Ahead(c.step, DT, 0.05, info=lambda: c.n)
    ahead.reset(1.0)
    times, angles, info = ahead.answer(1.0)
    assert times == pytest.approx(DT * np.arange(1, 7)) and angles[:, 0].tolist() == [1, 2, 3, 4, 5, 6]
    assert info == 1  # what was planned for t + dt, not for the end of the look-ahead
    times, angles, info = ahead.answer(1.0 + DT)  # the next state: one more tick planned
    assert angles[:, 0].tolist() == [2, 3, 4, 5, 6, 7] and info == 2 and c.n == 7


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="lookahead_s"):
        Ahead(Counter().step, DT, -0.1)
    with pytest.raises(ValueError, match="dt"):
        Ahead(Counter().step, 0.0, 0.1)
