"""sim_node in lockstep (docs/contract.md, "sim_node"): one sim_node under /lockstep, started
paused, shared by the tests (each unpauses it and pauses it again at its end), driven by a
controller in this process that answers each state with a command."""
from __future__ import annotations

import math
import time

import numpy as np
import pytest
import rclpy.time
from sensor_msgs.msg import JointState

from simnode import NAMES, STAND, START_TIMEOUT, TICK, Sim, set_angles, t_of

pytestmark = pytest.mark.graph


class SineController:
    """Answers every joint_states with a setAngles command for LShoulderPitch computed from the state's
    stamp (the tick since the first state it answers), copying the stamp into the command's header."""

    def __init__(self, sim: Sim):
        self.sim, self.delay_s = sim, 0.0
        self.pub = sim.publisher()
        self.active, self.after, self.t0, self.n = False, math.inf, None, 0
        self.stamps, self.positions, self.answers = [], [], 0
        sim.ros.subscribe(JointState, sim.name("joint_states"), self.on_state)

    @staticmethod
    def command(t: float) -> float:
        return 1.4 - 0.8 * math.sin(2 * math.pi * 0.7 * t) + 0.2 * math.sin(2 * math.pi * 2.3 * t)

    def on_state(self, msg: JointState) -> None:
        t = t_of(msg)
        if not self.active or t <= self.after:
            return
        if self.t0 is None:
            self.t0 = t
        if len(self.stamps) < self.n:
            self.stamps.append(t)
            self.positions.append(list(msg.position))
        if self.delay_s:
            time.sleep(self.delay_s)
        tick = round((t - self.t0) / TICK)  # the tick index, exact: t - t0 itself rounds differently per run
        self.pub.publish(set_angles(["LShoulderPitch"], [self.command(tick * TICK)], stamp=msg.header.stamp))
        self.answers += 1

    @property
    def done(self) -> bool:
        return len(self.stamps) >= self.n


@pytest.fixture(scope="module")
def lockstep_sim_proc(module_graph):
    return module_graph.start("sim_node", params={"real_time_factor": 0.0, "lockstep": True, "lockstep_timeout_s": 2.0,
                                                  "start_paused": True},
                              namespace="/lockstep", log="lockstep")


@pytest.fixture
def lockstep_sim(lockstep_sim_proc, module_graph, ros):
    """A lockstep sim_node (lockstep_timeout_s 2.0) shared by the lockstep tests, running."""
    sim = Sim(ros, "/lockstep", lockstep_sim_proc, module_graph, log="lockstep")
    sim.trigger("unpause_physics", timeout=START_TIMEOUT)  # the last test's run ended paused
    sim.wait_first()
    yield sim
    sim.alive()
    sim.trigger("pause_physics")  # between tests: without a controller it would run flat out, a core's worth


@pytest.fixture
def controller(lockstep_sim, ros):
    """A SineController on the lockstep sim, its publisher matched both ways."""
    ctl = SineController(lockstep_sim)
    assert ros.wait_for_subscriber(ctl.pub), "sim_node's joint_trajectory subscription not matched"
    assert ros.spin_until(lambda: ros.node.count_publishers("/lockstep/joint_trajectory") > 0, 10.0)
    ros.spin_for(0.3)  # the sim sees our publisher a moment after we see its subscription
    return ctl


def _lockstep_run(sim: Sim, ctl, n_ticks: int, timeout: float = 60.0):
    """Paused: reset; then unpause and let ``ctl`` answer ``n_ticks`` states; pause again."""
    ros = sim.ros
    ctl.active = False
    sim.pause()
    sim.trigger("reset_simulation")
    ctl.after = sim.now if sim.js.last is not None else -math.inf
    ctl.t0, ctl.stamps, ctl.positions, ctl.answers, ctl.n = None, [], [], 0, n_ticks
    ctl.active = True
    wall0 = time.monotonic()
    sim.trigger("unpause_physics")
    assert ros.spin_until(lambda: ctl.done, timeout), f"lockstep run stalled after {len(ctl.stamps)} ticks"
    wall = time.monotonic() - wall0
    sim.pause()  # the controller keeps answering until the pause is in
    ctl.active = False
    # each state after the first is published only once the previous one is answered
    published = sum(1 for mm in sim.js.msgs if t_of(mm) > ctl.after)
    assert ctl.answers <= published <= ctl.answers + 1, \
        f"{published} states published for {ctl.answers} answers: the sim did not wait for each answer"
    return np.array(ctl.stamps), np.array(ctl.positions), wall


def test_lockstep_one_tick_per_answer_and_the_same_commands_give_the_same_run(lockstep_sim, controller, ros):
    n = 300
    runs = [_lockstep_run(lockstep_sim, controller, n) for _ in range(2)]
    for stamps, _, _ in runs:
        steps = np.diff(stamps)
        assert np.allclose(steps, TICK, atol=1e-6), f"sim stepped {sorted(set(np.round(steps, 4)))} s between answers"
    (s1, q1, w1), (s2, q2, w2) = runs
    k = NAMES.index("LShoulderPitch")
    assert np.ptp(q1[:, k]) > 0.5, "the controller's commands did not move LShoulderPitch"
    diff = np.abs(q1 - q2).max()
    print(f"lockstep: {n} ticks in {w1:.2f} / {w2:.2f} s wall ({n / w1:.0f} / {n / w2:.0f} ticks/s); "
          f"max |q_run1 - q_run2| = {diff:.3g} rad")
    per_tick = np.abs(q1 - q2).max(axis=1)
    first = int(np.argmax(per_tick > 0))
    assert diff == 0.0, (f"two lockstep runs from reset_simulation with the same commands differ by {diff:.3g} rad "
                         f"(from tick {first}, joint {NAMES[int(np.argmax(np.abs(q1 - q2)[first]))]})")


def test_lockstep_waits_for_a_slow_controller(lockstep_sim, controller):
    controller.delay_s = 0.03  # 30 ms per answer: the sim waits for each one, it does not run ahead
    stamps, _, _ = _lockstep_run(lockstep_sim, controller, 20)
    assert np.allclose(np.diff(stamps), TICK, atol=1e-6)


def test_lockstep_steps_on_after_the_timeout_when_nobody_answers(lockstep_sim, controller, ros, params):
    sim = lockstep_sim
    _lockstep_run(sim, controller, 5)  # then the controller stops answering
    sim.trigger("unpause_physics")
    ros.spin_for(0.3)
    before = sim.js.count
    ros.spin_for(1.0)  # < lockstep_timeout_s 2.0: at most the one pending tick
    assert sim.js.count - before <= 1, f"sim stepped {sim.js.count - before} ticks with nobody answering"
    assert params.set("lockstep_timeout_s", 0.2, "/lockstep/sim_node").successful
    count = sim.js.count  # the wait in progress still uses the old 2.0 s
    assert ros.spin_until(lambda: sim.js.count > count, 5.0), "the sim never stepped on without answers"
    before, t_before = sim.js.count, sim.now
    ros.spin_for(2.0)
    ticks = sim.js.count - before
    assert 4 <= ticks <= 14, f"{ticks} ticks in 2 s wall with lockstep_timeout_s 0.2 (expected ~10)"
    assert math.isclose(sim.now - t_before, ticks * TICK, abs_tol=1e-6)
    assert sim.wait_log("lockstep: no command"), "no warning that the lockstep wait timed out"


def test_lockstep_drops_an_answer_to_a_state_from_before_the_reset(lockstep_sim, controller, ros, params):
    sim = lockstep_sim
    stamps, _, _ = _lockstep_run(sim, controller, 10)
    assert params.set("lockstep_timeout_s", 0.2, "/lockstep/sim_node").successful  # steps on without answers
    sim.trigger("unpause_physics")
    sim.trigger("reset_simulation")
    ros.spin_for(0.3)
    controller.pub.publish(set_angles(["LShoulderPitch"], [0.0], stamp=rclpy.time.Time(seconds=stamps[5]).to_msg()))
    assert sim.wait_log("dropped"), "no log line about the dropped pre-reset command"
    n = sim.js.count
    assert ros.spin_until(lambda: sim.js.count >= n + 5, 10.0)
    assert abs(sim.positions()["LShoulderPitch"] - STAND["LShoulderPitch"]) < 0.02, "a pre-reset command moved the arm"
    controller.pub.publish(set_angles(["LShoulderPitch"], [0.0], stamp=sim.js.last.header.stamp))
    assert ros.spin_until(lambda: sim.positions()["LShoulderPitch"] < STAND["LShoulderPitch"] - 0.04, 10.0), \
        "a current command was not applied"


def test_lockstep_without_a_controller_free_runs(lockstep_sim, ros):
    sim = lockstep_sim
    assert ros.spin_until(lambda: ros.node.count_publishers("/lockstep/joint_trajectory") == 0, 10.0)
    ros.spin_for(0.5)  # the sim sees the last controller leave a moment after we do
    t_before, w_before = sim.now, time.monotonic()
    ros.spin_for(1.0)
    # flat out it runs several times real time (0.98 x on a loaded machine); stalled, a tick per 2 s timeout
    assert (sim.now - t_before) / (time.monotonic() - w_before) > 0.2, "lockstep sim without a controller stalls"
